"""What a clinician needs to trust a recommendation, in the browser, at 1400 and 800 px:
a survival figure that tells treatments apart, the reference treatment, progress and a
done state, the recommendation in words, rankings from a pool, ties that say what they
do, notes, and a page a keyboard and a narrow window can use."""

import json
import re
from pathlib import Path

import pytest

pytest.importorskip("playwright.sync_api", reason="browser tests need Playwright for Python")

from playwright.sync_api import expect

from app_driver import (
    card_ids,
    new_session,
    open_view,
    place_all,
    screenshot,
    trace_names,
    wait_for_query,
)


def test_survival_at_the_sessions_month_tells_treatments_apart(wide, live_server):
    sid, http = new_session(live_server, answers=5, query_mode="ranking")
    wide.goto(f"/#/sessions/{sid}/query")
    wait_for_query(wide, 5)
    query = http.get(f"/api/sessions/{sid}/query").json()
    outcomes = {p["id"]: p["outcome"] for p in query["policies"]}
    figures = wide.locator(".query-view figure.chart-card")
    expect(figures).to_have_count(4)
    for k in range(4):
        fig = figures.nth(k)
        out = outcomes[int(fig.get_attribute("data-policy-id"))]
        expect(fig.locator("figcaption")).to_contain_text(
            f"survival at month 6 {out['survival']:.2f} · {out['rmst']:.1f} months alive")
    assert len({f"{o['survival']:.2f}" for o in outcomes.values()}) > 1
    # The month is marked on every survival panel.
    assert "survival at month 6" in trace_names(figures.first.locator(".js-plotly-plot"))


def test_the_reference_is_on_every_chart_and_beside_the_recommendation(wide, live_server):
    sid, http = new_session(live_server, answers=3)
    wide.goto(f"/#/sessions/{sid}/query")
    wait_for_query(wide, 3)
    expect(wide.locator(".chart-legend")).to_contain_text("reference: constant 0.5 (thin grey)")
    expect(wide.locator("[data-reference]")).to_contain_text("peak tumor 2.74")
    plots = wide.locator(".query-view .js-plotly-plot")
    for k in range(plots.count()):
        assert {"reference tumor", "reference toxicity", "reference survival"} <= set(
            trace_names(plots.nth(k)))
    open_view(wide, "Best policy")
    best = http.get(f"/api/sessions/{sid}/best").json()
    expect(wide.locator("[data-comparison]")).to_have_text(
        best["comparison"][0].upper() + best["comparison"][1:] + ".")
    assert "vs 2.74 for constant 0.5" in best["comparison"]
    assert "reference tumor" in trace_names(wide.locator(".best-view .js-plotly-plot").first)


def test_a_human_sessions_progress_is_shown_and_charted(wide, live_server):
    sid, http = new_session(live_server)
    wide.goto(f"/#/sessions/{sid}/query")
    wait_for_query(wide, 0)
    expect(wide.locator('.stat[data-stat="answers"]')).to_have_text("Answer 1 of 30 planned")
    # The first query shows the first treatment and a new one: two, not "1 shown".
    expect(wide.locator('.stat[data-stat="treatments-shown"]')).to_have_text("2 treatments shown")
    for k in range(5):
        wide.get_by_role("button", name="A is better", exact=True).click()
        wait_for_query(wide, k + 1)
    expect(wide.locator('.stat[data-stat="answers"]')).to_have_text("Answer 6 of 30 planned")
    open_view(wide, "Best policy")
    chart = wide.locator(".best-view figure.wide .js-plotly-plot")
    expect(chart).to_be_visible()
    xs = chart.evaluate("el => el.data[0].x")
    assert xs == [1, 2, 3, 4, 5]
    history = http.get(f"/api/sessions/{sid}/history").json()["entries"]
    ys = chart.evaluate("el => el.data[0].y")
    assert ys == [e["best_outcome"]["peak_tumor"] for e in history]
    if wide.width == 1400:
        screenshot(wide, "best-progress")


def test_a_session_that_finds_nothing_better_says_so_and_ends_when_planned(wide, live_server):
    sid, http = new_session(live_server, answers=6, planned_answers=6, method="es",
                            query_mode="ranking")
    progress = http.get(f"/api/sessions/{sid}/query").json()["progress"]
    wide.goto(f"/#/sessions/{sid}/query")
    wait_for_query(wide, 6)
    expect(wide.locator("[data-done]")).to_contain_text("The 6 planned answers are given.")
    expect(wide.locator('.stat[data-stat="answers"]')).to_have_text(
        "Answer 7: 1 beyond the 6 planned")
    if progress["stale"]:
        expect(wide.locator("[data-stale]")).to_have_text(
            f"No better treatment found in the last {progress['answers_since_better']} answers.")
    else:
        expect(wide.locator("[data-stale]")).to_have_count(0)
    wide.locator("[data-done]").get_by_role("link", name="See the recommendation").click()
    expect(wide.locator(".best-view [data-done]")).to_contain_text("Done: the 6 planned answers")


def test_the_recommendation_and_what_was_learned_in_words(wide, live_server):
    empty, _ = new_session(live_server, method="ppl")
    wide.goto(f"/#/sessions/{empty}/learned")
    expect(wide.locator("[data-nothing-learned]")).to_contain_text("Nothing learned yet.")
    expect(wide.locator(".learned-view .js-plotly-plot")).to_have_count(0)

    sid, http = new_session(live_server, answers=6, method="ppl", query_mode="archive")
    wide.goto(f"/#/sessions/{sid}/best")
    summary = http.get(f"/api/sessions/{sid}/best").json()["outcome"]["summary"]
    assert re.match(r"(full|high|moderate|low|no) dose|about \d\.\d in month", summary)
    expect(wide.locator("[data-recommendation] strong")).to_have_text(summary)
    with wide.expect_download() as download:
        wide.get_by_role("button", name="Export this policy").click()
    policy = json.loads(Path(download.value.path()).read_text())
    best = http.get(f"/api/sessions/{sid}/best").json()
    assert policy["format"] == "prefpolicy-policy" and policy["params"] == best["params"]
    assert download.value.suggested_filename == f"prefpolicy-{sid}-policy-{best['id']}.json"
    open_view(wide, "What it learned")
    regions = http.get(f"/api/sessions/{sid}/utility").json()["regions"]
    first = regions[0]
    expect(wide.locator("[data-regions]")).to_contain_text(
        f"a dose of {first['dose']} while the tumor is {first['tumor']} and the toxicity "
        f"{first['toxicity']}")
    if wide.width == 1400:
        screenshot(wide, "learned", docs="screenshot-learned.png")


def test_a_ranking_is_sent_only_once_every_card_is_placed_and_undo_restores_it(wide, live_server):
    sid, http = new_session(live_server, query_mode="ranking")
    wide.goto(f"/#/sessions/{sid}/query")
    wait_for_query(wide, 0)
    expect(wide.locator("[data-explain]")).to_have_text(
        "Only 2 treatments have been demonstrated so far; rankings show up to 4 once there "
        "are more.")
    place_all(wide)
    wide.get_by_role("button", name="Submit ranking").click()
    wait_for_query(wide, 1)
    expect(wide.locator("[data-explain]")).to_contain_text("Only 3 treatments")
    # A treatment shown again says how it was ranked.
    expect(wide.locator("[data-seen]").first).to_contain_text("seen before: ranked")
    submit = wide.get_by_role("button", name="Submit ranking")
    expect(submit).to_be_disabled()
    expect(wide.locator(".submit-hint")).to_have_text("Place all 3 treatments left to submit.")
    place_all(wide)
    wide.locator(".rank-card").nth(2).focus()
    wide.keyboard.press("Home")
    sent = card_ids(wide)
    submit.click()
    wait_for_query(wide, 2)
    assert [level[0] for level in http.get(f"/api/sessions/{sid}/history").json()
            ["entries"][1]["ranking"]] == sent
    wide.get_by_role("button", name="Undo last answer").click()
    wait_for_query(wide, 3)  # query 1 reopened, under a new id
    assert card_ids(wide) == sent  # the order that was sent, not a fresh pool
    expect(submit).to_be_enabled()
    if wide.width == 1400:
        screenshot(wide, "query-ranking-undone", docs="screenshot-ranking.png")


def test_cant_decide_says_what_it_does(wide, live_server):
    sid, http = new_session(live_server)
    wide.goto(f"/#/sessions/{sid}/query")
    wait_for_query(wide, 0)
    expect(wide.locator(".hint-tie")).to_have_text(
        "“Can't decide” ends this comparison and places the two side by side; it teaches the "
        "learner no preference.")
    wide.get_by_role("button", name="Can't decide").click()
    wait_for_query(wide, 1)
    assert len(http.get(f"/api/sessions/{sid}/history").json()["entries"][0]["ranking"]) == 1


def test_a_note_is_kept_escaped_and_survives_export_and_import(wide, live_server):
    sid, http = new_session(live_server, name=f"Notes at {wide.width}")
    wide.goto(f"/#/sessions/{sid}/query")
    wait_for_query(wide, 0)
    note = "Too toxic by month 3 <b>not bold</b> & unsure"
    wide.get_by_label("Note with this answer").fill(note)
    wide.get_by_role("button", name="B is better", exact=True).click()
    wait_for_query(wide, 1)
    open_view(wide, "History & replay")
    expect(wide.locator("[data-note]")).to_have_text(f"Note: {note}")
    expect(wide.locator("[data-note] b")).to_have_count(0)
    with wide.expect_download() as download:
        wide.get_by_role("button", name="Export JSON").click()
    exported = Path(download.value.path())
    assert json.loads(exported.read_text())["answers"][0]["note"] == note
    open_view(wide, "Sessions")
    with wide.expect_file_chooser() as chooser:
        wide.get_by_text("Import JSON…").click()
    chooser.value.set_files(str(exported))
    expect(wide).to_have_url(re.compile(rf"#/sessions/(?!{sid})[^/]+/history$"))
    expect(wide.locator(".session-title")).to_have_text(f"Notes at {wide.width} (copy)")
    expect(wide.locator("[data-note]")).to_have_text(f"Note: {note}")


def tabs_to(page, selector, limit=12):
    """Tabs from where the focus is until it reaches ``selector``; None if it never does."""
    for count in range(1, limit + 1):
        page.keyboard.press("Tab")
        if page.evaluate(f"document.activeElement.matches({json.dumps(selector)})"):
            return count
    return None


def test_the_keyboard_reaches_an_answer_in_at_most_four_tabs(wide, live_server):
    pair, _ = new_session(live_server)
    wide.goto(f"/#/sessions/{pair}/query")
    wait_for_query(wide, 0)
    # No toolbar button, nor anything else a Tab could stop at, inside a chart.
    expect(wide.locator(".js-plotly-plot :is(a, button, [tabindex], .modebar-btn)")).to_have_count(0)
    expect(wide.locator("#query-heading")).to_be_focused()
    assert tabs_to(wide, "[data-answer]") <= 4
    wide.keyboard.press("Enter")
    wait_for_query(wide, 1)
    expect(wide.locator("[data-answer]").first).to_be_focused()  # the next query: no Tab at all

    ranking, _ = new_session(live_server, answers=4, query_mode="ranking")
    wide.goto(f"/#/sessions/{ranking}/query")
    wait_for_query(wide, 4)
    expect(wide.locator("#query-heading")).to_be_focused()
    assert tabs_to(wide, ".btn-place") <= 4


def test_a_narrow_window_clips_nothing(wide, live_server):
    sid, _ = new_session(live_server)
    wide.goto(f"/#/sessions/{sid}/query")
    wait_for_query(wide, 0)
    for button in wide.locator(".answer-bar button").all():
        box = button.bounding_box()
        assert box["x"] >= 0 and box["x"] + box["width"] <= wide.width, box
    open_view(wide, "Sessions")
    table = wide.locator(".table-wrap")
    expect(table.locator("tbody tr").first).to_be_visible()
    assert table.evaluate("el => el.scrollWidth <= el.clientWidth + 1"), table.evaluate(
        "el => [el.scrollWidth, el.clientWidth, [...el.querySelectorAll('tbody tr:first-child > *')].map(t => [t.offsetWidth, t.innerText])]")
    expect(table.get_by_role("button", name=re.compile("^Delete")).first).to_be_in_viewport()


def test_after_an_outage_the_header_says_so_and_every_view_recovers_by_itself(wide, live_server):
    sid, _ = new_session(live_server, answers=2)
    wide.goto(f"/#/sessions/{sid}/query")
    wait_for_query(wide, 2)
    status = wide.locator("#server-status")
    expect(status).to_have_attribute("data-connection", "online")
    wide.watch.allow(r"Failed to load resource")
    for view, ready in [("Best policy", ".best-view .js-plotly-plot"),
                        ("What it learned", "[data-regions], [data-nothing-learned]"),
                        ("History & replay", ".entry .js-plotly-plot")]:
        wide.route("**/api/**", lambda route: route.abort())
        open_view(wide, view)
        expect(status).to_have_attribute("data-connection", "offline")
        alert = wide.get_by_role("alert")
        expect(alert).to_contain_text("Cannot reach the server")
        expect(alert.get_by_role("button", name="Try again")).to_be_visible()
        expect(status).to_contain_text("trying again every few seconds")
        # The server is back: the page notices by itself and loads the view, no click.
        wide.unroute("**/api/**")
        expect(status).to_have_attribute("data-connection", "online", timeout=10_000)
        expect(wide.locator(ready).first).to_be_visible()
        expect(wide.locator("#alerts [data-offline]")).to_have_count(0)


def test_a_session_can_start_from_its_reference(wide, live_server):
    wide.goto("/#/new")
    form = wide.locator("form.new-session")
    form.get_by_label("Name", exact=True).fill(f"From the reference at {wide.width}")
    form.get_by_label("Reference dose every month").fill("0.4")
    form.get_by_label("Start from").select_option("reference")
    form.get_by_label("Survival shown at month").fill("4")
    form.get_by_label("Planned answers").fill("8")
    form.get_by_role("button", name="Create session").click()
    wait_for_query(wide, 0)
    expect(wide.locator(".session-bar")).to_contain_text("start: constant dose 0.4")
    expect(wide.locator('.stat[data-stat="answers"]')).to_have_text("Answer 1 of 8 planned")
    expect(wide.locator("[data-reference]")).to_contain_text("constant 0.4")
    expect(wide.locator(".query-view figcaption").first).to_contain_text("survival at month 4")
    # With no reference, none can be the start.
    wide.goto("/#/new")
    form.get_by_label("Reference treatment").select_option("none")
    expect(form.get_by_label("Reference dose every month")).to_be_hidden()
    expect(form.locator('option[value="reference"]')).to_be_disabled()
