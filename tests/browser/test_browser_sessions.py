"""Sessions: an emulated expert answering, export and import, delete; and what the user
sees when the server refuses something."""

import json
import re
from pathlib import Path

import pytest

pytest.importorskip("playwright.sync_api", reason="browser tests need Playwright for Python")

from playwright.sync_api import expect

from app_driver import (
    card_ids,
    create_session,
    open_view,
    place_all,
    screenshot,
    stat,
    wait_for_query,
)
from factories import FAST


def test_a_new_session_learns_with_ppl_ei_from_a_constant_dose(page, live_server):
    create_session(page, "From the standard dose", start_dose=0.3)
    bar = page.locator(".session-bar")
    expect(bar).to_contain_text("PPL-EI")
    expect(bar).to_contain_text("start: constant dose 0.3")
    # The first treatment shown beside the new one is the constant dose itself.
    doses = page.evaluate("""() => [...document.querySelectorAll('.query-view .js-plotly-plot')]
        .map(el => el.data.find(t => t.type === 'bar').y)""")
    assert any(all(abs(d - 0.3) < 1e-9 for d in ys) for ys in doses)


def test_an_emulated_expert_answers_and_the_session_travels(page, live_server):
    sid = create_session(page, "Emulated ES, mistakes", method="es", noise=("mistake", 0.2))
    expect(page.locator(".session-bar")).to_contain_text("emulated mistake (ε = 0.2)")
    page.get_by_label("Queries to answer").fill("12")
    page.get_by_role("button", name="Let it answer").click()
    wait_for_query(page, 12)
    assert stat(page, "answers") == 12
    expect(page.locator("#status")).to_contain_text("answered 12 queries")
    screenshot(page, "query-emulated")

    open_view(page, "What it learned")
    expect(page.locator("[data-no-weights]")).to_contain_text("learns no utility")

    open_view(page, "History & replay")
    history = page.locator(".history-view")
    expect(history.locator(".timeline-item")).to_have_count(12)
    expect(history.locator(".scores .js-plotly-plot")).to_be_visible()
    expect(history.locator(".scores svg text.xtitle")).to_have_text("answers")
    expect(history.locator(".entry")).to_contain_text(
        "answered by the emulated expert (mistake (ε = 0.2))")
    history.get_by_role("button", name="Check replay").click()
    expect(history.locator('[data-replay="identical"]')).to_contain_text("12 answers")
    screenshot(page, "history-emulated")

    with page.expect_download() as download:
        page.get_by_role("button", name="Export JSON").click()
    exported = Path(download.value.path())
    assert len(json.loads(exported.read_text())["answers"]) == 12

    open_view(page, "Sessions")
    with page.expect_file_chooser() as chooser:
        page.get_by_text("Import JSON…").click()
    chooser.value.set_files(str(exported))
    expect(page).to_have_url(re.compile(rf"#/sessions/(?!{sid})[^/]+/history$"))
    expect(page.locator("#status")).to_contain_text("its log reproduces it (12 answers)")
    expect(page.locator(".timeline-item")).to_have_count(12)
    copy = page.url.split("#/sessions/")[1].split("/")[0]

    open_view(page, "Sessions")
    row = page.locator(f'tr[data-session-id="{copy}"]')
    expect(row).to_contain_text("Emulated ES, mistakes (copy)")
    newest = page.locator("tbody tr").first
    expect(newest).to_have_attribute("data-session-id", copy)
    screenshot(page, "sessions-list")
    row.get_by_role("button", name="Delete").click()
    row.get_by_role("button", name="Delete for good").click()
    expect(page.locator("#status")).to_contain_text("Deleted “Emulated ES, mistakes (copy)”")
    expect(row).to_have_count(0)
    expect(page.locator(f'tr[data-session-id="{sid}"]')).to_be_visible()
    assert live_server.client().get(f"/api/sessions/{copy}").status_code == 404


def test_a_refused_request_says_why_and_loses_nothing(page, live_server):
    http = live_server.client()
    sid = http.post("/api/sessions", json={"name": "Two tabs", "query_mode": "ranking",
                                           "seed": 2, "settings": FAST}).json()["id"]
    query = http.get(f"/api/sessions/{sid}/query").json()
    http.post(f"/api/sessions/{sid}/answers",
              json={"query_id": 0, "ranking": [p["id"] for p in query["policies"]]})

    page.goto(f"/#/sessions/{sid}/query")
    wait_for_query(page, 1)
    place_all(page)
    cards = page.locator(".rank-card")
    cards.nth(2).focus()
    page.keyboard.press("ArrowUp")
    mine = card_ids(page)
    # Meanwhile the same query is answered otherwise, in another tab.
    assert http.post(f"/api/sessions/{sid}/answers",
                     json={"query_id": 1, "ranking": mine[::-1]}).status_code == 200
    page.watch.allow(r"status of 409")  # the browser logs the refused request itself
    page.get_by_role("button", name="Submit ranking").click()
    alert = page.get_by_role("alert")
    expect(alert).to_contain_text("Your answer was not recorded")
    expect(alert).to_contain_text("query 1 was already answered")  # the API's own detail
    assert card_ids(page) == mine  # the user's ordering is as it was
    expect(page.locator(".query-view")).to_have_attribute("data-query-id", "1")
    screenshot(page, "error")
    alert.get_by_role("button", name="Show the open query").click()
    wait_for_query(page, 2)
    expect(page.locator("#alerts")).to_be_empty()

    # A refused form keeps what was typed.
    page.watch.allow(r"status of 422")
    page.goto("/#/new")
    form = page.locator("form.new-session")
    form.get_by_label("Name", exact=True).fill("   ")
    form.get_by_label("Initial toxicity W₀").fill("0.4")
    form.get_by_role("button", name="Create session").click()
    expect(alert).to_contain_text("name: String should have at least 1 character")
    expect(form.get_by_label("Initial toxicity W₀")).to_have_value("0.4")
    expect(page).to_have_url(re.compile(r"#/new$"))


def test_a_long_import_and_its_replay_run_as_jobs_and_the_app_waits_for_them(
        page, live_server, tmp_path):
    # The test server's job worker runs them, as a server's job process does.
    answers = 70  # past a second of work to import and to replay
    with live_server.client() as http:
        sid = http.post("/api/sessions", json={"name": "Long", "seed": 4,
                                               "settings": FAST}).json()["id"]
        assert http.post(f"/api/sessions/{sid}/auto", json={"n": answers}).status_code == 200
        exported = tmp_path / "long.json"
        exported.write_bytes(http.get(f"/api/sessions/{sid}/export").content)
    before = len(live_server.jobs_run)
    page.goto(f"{live_server.url}/#/sessions")
    with page.expect_file_chooser() as chooser:
        page.get_by_text("Import JSON…").click()
    chooser.value.set_files(str(exported))
    expect(page.locator("#status")).to_contain_text(
        f"its log reproduces it ({answers} answers)", timeout=120_000)
    expect(page).to_have_url(re.compile(rf"#/sessions/(?!{sid})[^/]+/history$"))
    history = page.locator(".history-view")
    history.get_by_role("button", name="Check replay").click()
    expect(history.locator('[data-replay="identical"]')).to_contain_text(
        f"{answers} answers", timeout=120_000)
    assert len(live_server.jobs_run) - before == 2  # the import and the replay, each a job
