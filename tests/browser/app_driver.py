"""Steps a user takes in the browser app, shared by the browser tests."""

from __future__ import annotations

import os
import re
import shutil
from pathlib import Path
from urllib.parse import unquote

from playwright.sync_api import Page, expect

ROOT = Path(__file__).resolve().parents[2]
ARTIFACTS = ROOT / "test-artifacts"
DOCS = ROOT / "docs"

NOISE_LABELS = {"stochastic": "Rationality β", "mistake": "Mistake probability ε",
                "equal": "Tie threshold δ"}


def screenshot(page: Page, name: str, *, docs: str | None = None) -> Path:
    """Save test-artifacts/NAME.png; with ``docs``, also refresh docs/DOCS for the README.

    The README's copies change only when asked (PREFPOLICY_DOCS_SCREENSHOTS=1), so
    that a test run leaves the working tree as it found it.
    """
    ARTIFACTS.mkdir(exist_ok=True)
    path = ARTIFACTS / f"{name}.png"
    page.mouse.move(0, 0)  # no hover label over a chart
    page.evaluate("window.scrollTo(0, 0)")
    page.wait_for_timeout(300)  # plotly's transitions, the fade-in of a new query
    page.screenshot(path=str(path), full_page=True, animations="disabled")
    if docs and os.environ.get("PREFPOLICY_DOCS_SCREENSHOTS") == "1":
        shutil.copyfile(path, DOCS / docs)
    return path


def create_session(page: Page, name: str, *, mode: str = "pair", method: str | None = None,
                   noise: tuple[str, float] | None = None, tumor0: str | None = None,
                   seed: int | None = None, start_dose: float | None = None) -> str:
    """Fill in the creation form as a new user would; returns the new session's id."""
    page.goto("/#/new")
    form = page.locator("form.new-session")
    expect(form.get_by_label("Name", exact=True)).to_be_focused()
    form.get_by_label("Name", exact=True).fill(name)
    if tumor0 is not None:
        form.get_by_label("Initial tumor size M₀").fill(tumor0)
    if method is not None:
        form.get_by_label("Method", exact=True).select_option(method)
    form.get_by_label("Query mode", exact=True).select_option(mode)
    if noise is not None:
        kind, value = noise
        form.get_by_label("Emulated — a simulated expert answers").check()
        form.get_by_label("Emulated expert").select_option(kind)
        if kind in NOISE_LABELS:
            form.get_by_label(NOISE_LABELS[kind]).fill(str(value))
    if start_dose is not None:
        form.get_by_label("Start from").select_option("constant")
        form.get_by_label("Dose given every month").fill(str(start_dose))
    if seed is not None:
        form.get_by_text("Advanced settings").click()
        form.get_by_label("Seed").fill(str(seed))
    form.get_by_role("button", name="Create session").click()
    expect(page).to_have_url(re.compile(r"#/sessions/[^/]+/query$"))
    wait_for_query(page, 0)
    return unquote(page.url.split("#/sessions/")[1].split("/")[0])


def wait_for_query(page: Page, query_id: int) -> None:
    """The query view shows query ``query_id`` with every chart drawn."""
    view = page.locator(".query-view")
    expect(view).to_have_attribute("data-query-id", str(query_id))
    expect(view).to_have_attribute("aria-busy", "false")
    figures = view.locator("figure.chart-card")
    expect(figures.first).to_be_visible()
    expect(view.locator("figure.chart-card .main-svg").first).to_be_visible()
    expect(view.locator(".js-plotly-plot")).to_have_count(figures.count())


def shown_ids(page: Page) -> list[int]:
    """Policy ids of the charts in screen order (A, B, …)."""
    return [int(x) for x in page.locator(".query-view figure.chart-card").evaluate_all(
        "els => els.map(el => el.dataset.policyId)")]


def card_ids(page: Page) -> list[int]:
    """Policy ids of the ranking cards, best first."""
    return [int(x) for x in page.locator(".rank-card").evaluate_all(
        "els => els.map(el => el.dataset.id)")]


def stat(page: Page, name: str) -> int:
    return int(page.locator(f'.stat[data-stat="{name}"]').get_attribute("data-value"))


def open_view(page: Page, name: str) -> None:
    page.get_by_role("navigation", name="Views").get_by_role("link", name=name).click()


def watch_busy(page: Page) -> None:
    """Record every busy state the query view enters (controls disabled, spinner shown)."""
    page.evaluate("""() => {
      window.busyStates = [];
      new MutationObserver(() => {
        const view = document.querySelector('.query-view');
        if (view && view.getAttribute('aria-busy') === 'true') {
          window.busyStates.push({
            disabled: view.querySelector('fieldset').disabled,
            spinner: !view.querySelector('.busy-indicator').hidden,
            text: view.querySelector('.busy-indicator').innerText,
          });
        }
      }).observe(document.body, {attributes: true, subtree: true, attributeFilter: ['aria-busy']});
    }""")


def busy_states(page: Page) -> list[dict]:
    return page.evaluate("window.busyStates")


def drag_card(page: Page, source: int, target: int) -> None:
    """Drag card ``source`` with the mouse onto the upper part of card ``target``."""
    cards = page.locator(".rank-card")
    start = cards.nth(source).locator(".rank-caption").bounding_box()
    end = cards.nth(target).bounding_box()
    page.mouse.move(start["x"] + 10, start["y"] + start["height"] / 2)
    page.mouse.down()
    y = end["y"] + 4 if target < source else end["y"] + end["height"] - 4
    page.mouse.move(start["x"] + 12, y, steps=12)
    page.mouse.up()


def sign_in(page: Page, name: str, password: str, *, press_enter: bool = False) -> None:
    """Fill in the sign-in form (shown while signed out) and send it."""
    form = page.locator("form.signin-form")
    form.get_by_label("User name").fill(name)
    form.get_by_label("Password").fill(password)
    if press_enter:
        form.get_by_label("Password").press("Enter")
    else:
        form.get_by_role("button", name="Sign in").click()


def place_all(page: Page) -> None:
    """Place every ranking card from the pool, in screen order; Submit waits until the last."""
    submit = page.get_by_role("button", name="Submit ranking")
    buttons = page.locator(".rank-pool .btn-place")
    while buttons.count():
        expect(submit).to_be_disabled()
        buttons.first.click()
    expect(submit).to_be_enabled()


def trace_names(locator) -> list[str]:
    """The names of the traces of a plotly chart."""
    return locator.evaluate("el => el.data.map((t) => t.name)")


def new_session(live_server, answers: int = 0, name: str = "Ward 7", **body) -> tuple[str, object]:
    """A session created over the API (seed 4, the fast settings), with ``answers``
    given by its emulated expert; its id and an API client signed in as its user."""
    from factories import FAST

    http = live_server.client()
    response = http.post("/api/sessions", json={"name": name, "seed": 4, "settings": FAST,
                                                **body})
    assert response.status_code == 201, response.text
    sid = response.json()["id"]
    if answers:
        assert http.post(f"/api/sessions/{sid}/auto", json={"n": answers}).status_code == 200
    return sid, http
