"""A clinician's first session, in pairs: create it, answer by mouse and by keyboard,
undo, then look at the best policy, what was learned and the history."""

import json
import re
from pathlib import Path

import pytest

pytest.importorskip("playwright.sync_api", reason="browser tests need Playwright for Python")

from playwright.sync_api import expect

from app_driver import (
    busy_states,
    create_session,
    open_view,
    screenshot,
    shown_ids,
    stat,
    wait_for_query,
    watch_busy,
)
from prefpolicy.api.frontend import plotlyjs_version


def test_a_clinician_teaches_a_policy_in_pairs(page, live_server):
    page.goto("/")
    expect(page.get_by_role("heading", name="Sessions", level=1)).to_be_visible()
    assert page.evaluate("window.Plotly.version") == plotlyjs_version()  # the vendored one
    screenshot(page, "sessions")

    sid = create_session(page, "Ward 3, patient 12", tumor0="1.3", seed=12)
    http = live_server.client()

    def api(path):
        return http.get(f"/api/sessions/{sid}{path}").json()

    expect(page.locator(".session-title")).to_have_text("Ward 3, patient 12")
    expect(page.locator(".session-bar")).to_contain_text("seed 12")
    # The expert is not told which treatment is new: neutral labels, no roles.
    view = page.locator(".query-view")
    expect(view.locator("figure.chart-card")).to_have_count(2)
    expect(view).not_to_contain_text("new policy")
    expect(view).not_to_contain_text("best")
    page.evaluate("window.sameDocument = true")
    watch_busy(page)

    # A consistent clinician: of two treatments the newer is better, or they can't decide.
    # Where the newer one is on screen follows the session's random id, so the control
    # pressed does; what is learned does not (answers that contradict each other, as
    # random sides could give, leave J_t nothing to learn).
    answers = []  # what the screen said, checked against the server's log below
    for k, verdict in enumerate(["newer", "newer", "newer", "tie", "newer"]):
        a, b = shown_ids(page)
        button = "Can't decide" if verdict == "tie" else "A is better" if a > b else "B is better"
        page.get_by_role("button", name=button, exact=True).click()
        wait_for_query(page, k + 1)
        answers.append([[a, b]] if verdict == "tie" else [[max(a, b)], [min(a, b)]])
    states = busy_states(page)
    assert len(states) == 5 and all(s["disabled"] and s["spinner"] for s in states), states
    assert all("Retraining" in s["text"] for s in states)

    a, b = shown_ids(page)
    page.keyboard.press("ArrowLeft" if a > b else "ArrowRight")
    wait_for_query(page, 6)
    answers.append([[max(a, b)], [min(a, b)]])
    before_last = (6, shown_ids(page))
    a, b = before_last[1]
    page.keyboard.press("1" if a > b else "2")
    wait_for_query(page, 7)
    answers.append([[max(a, b)], [min(a, b)]])
    assert [e["ranking"] for e in api("/history")["entries"]] == answers
    assert (stat(page, "answers"), stat(page, "comparisons")) == (7, 7)
    open_query = api("/query")
    # Every treatment seen so far, the two on the screen included.
    assert stat(page, "treatments-shown") == max(
        open_query["n_calls"], *(p["id"] + 1 for p in open_query["policies"]))
    assert page.evaluate("window.sameDocument")  # no page reload along the way

    page.get_by_role("button", name="Undo last answer").click()
    wait_for_query(page, before_last[0] + 2)  # query 6 reopened, under a new id
    assert shown_ids(page) == before_last[1]  # the previous query, shown again
    expect(page.locator("#status")).to_contain_text("undone")
    assert stat(page, "answers") == 6
    page.keyboard.press("=")  # now declared a tie
    wait_for_query(page, before_last[0] + 3)
    answers[-1] = [sorted(before_last[1])]
    assert [sorted(level) for level in api("/history")["entries"][-1]["ranking"]] == \
        answers[-1]
    screenshot(page, "query-pair", docs="screenshot-query.png")

    open_view(page, "Best policy")
    best = page.locator(".best-view")
    expect(best.get_by_role("heading", name="The recommendation")).to_be_visible()
    expect(best.locator(".js-plotly-plot")).to_have_count(3)
    expect(best.locator("svg text", has_text="tumor size M")).to_be_visible()
    recommended = api("/best")
    expect(best).to_contain_text(f"treatment #{recommended['id']}")
    expect(best.locator("[data-recommendation]")).to_contain_text(recommended["outcome"]["summary"])
    expect(best.locator("[data-comparison]")).to_contain_text(
        f"Peak {recommended['outcome']['score']:.2f} vs 2.74 for constant 0.5")
    screenshot(page, "best-policy", docs="screenshot-best.png")

    open_view(page, "What it learned")
    learned = page.locator(".learned-view")
    expect(learned.locator("[data-regions]")).to_contain_text("a dose of")
    expect(learned.locator(".js-plotly-plot")).to_have_count(0)  # the heatmaps on demand
    learned.get_by_text("Show every weight as heatmaps").click()
    expect(learned.locator(".js-plotly-plot")).to_have_count(1)
    layout = api("/utility")["layout"]
    for label in layout["labels"]["dose"][:1] + layout["labels"]["dose"][-1:]:
        expect(learned.locator("svg text", has_text=f"dose {label}")).to_have_count(1)
    last_tumor_bin = layout["labels"]["tumor"][-1]
    expect(learned.locator("svg text", has_text=last_tumor_bin).first).to_be_visible()
    screenshot(page, "learned")

    open_view(page, "History & replay")
    history = page.locator(".history-view")
    items = history.locator(".timeline-item")
    expect(items).to_have_count(7)
    items.first.click()
    expect(history.locator(".entry-position")).to_have_text("Answer 1 of 7")
    expect(history.locator(".entry .js-plotly-plot")).to_have_count(2)
    # Here the roles may be shown: one was the new policy, one the best so far.
    expect(history.locator(".entry")).to_contain_text("the new treatment")
    page.keyboard.press("ArrowDown")
    expect(history.locator(".entry-position")).to_have_text("Answer 2 of 7")
    history.get_by_text("The learner's state after it").click()
    expect(history.locator(".fact", has_text="how far it searches from the best")).to_be_visible()
    expect(history.locator(".fact", has_text="how much it favours the unknown")).to_be_visible()
    # The technical names stay, in a tooltip.
    assert history.locator("dt", has_text="how far it searches").get_attribute("title").startswith("σ")
    history.get_by_role("button", name="Check replay").click()
    # Seven answers of a new session's search are more than a request's second of work:
    # the replay runs as a job, which the page follows to its end.
    expect(history.locator('[data-replay="identical"]')).to_contain_text(
        "The log reproduces the session", timeout=90_000)
    screenshot(page, "history", docs="screenshot-history.png")

    with page.expect_download() as download:
        page.get_by_role("button", name="Export JSON").click()
    assert download.value.suggested_filename == f"prefpolicy-{sid}.json"
    doc = json.loads(Path(download.value.path()).read_text())
    assert doc["format"] == "prefpolicy-session" and len(doc["answers"]) == 7
    assert [a["ranking"] for a in doc["answers"]][:6] == answers[:6]
    with page.expect_download() as download:
        page.get_by_role("button", name="Export CSV").click()
    lines = Path(download.value.path()).read_text().splitlines()
    assert lines[0].startswith("seq,query_id,better_id,worse_id,tie,answered_at,better_peak_tumor")
    assert len(lines) == 8
    expect(page.locator("#status")).to_contain_text(re.compile(r"Exported prefpolicy-.*\.csv"))
