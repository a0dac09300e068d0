"""Trust, second round, at 1400 and 800 px: a reference value on every fact card and the
survival at the end, no chart of nothing, a visible "Can't decide", and the focus after a
ranking is sent."""

import pytest

pytest.importorskip("playwright.sync_api", reason="browser tests need Playwright for Python")

from playwright.sync_api import expect

from app_driver import new_session, place_all, screenshot, wait_for_query


def test_every_fact_card_has_the_reference_and_survival_at_the_end(wide, live_server):
    sid, http = new_session(live_server, answers=4)
    wide.goto(f"/#/sessions/{sid}/best")
    best = http.get(f"/api/sessions/{sid}/best").json()
    mine, ref = best["outcome"], best["reference"]["outcome"]
    facts = wide.locator(".facts .fact")
    expect(facts.first).to_be_visible()
    for k in range(facts.count()):
        if "Worst patient" not in facts.nth(k).locator("dt").inner_text():
            expect(facts.nth(k).locator(".fact-hint")).to_contain_text("for the reference")
    end = wide.locator(".fact", has_text="Survival at month 12, the end")
    expect(end.locator("dd").first).to_have_text(f"{mine['survival_end']:.2f}")
    expect(end.locator(".fact-hint")).to_have_text(f"{ref['survival_end']:.2f} for the reference.")
    alive = wide.locator(".fact", has_text="Months alive on average")
    expect(alive.locator(".fact-hint")).to_contain_text(f"{ref['rmst']:.1f} for the reference")


def test_no_progress_chart_before_the_first_answer(wide, live_server):
    sid, _ = new_session(live_server)
    wide.goto(f"/#/sessions/{sid}/best")
    expect(wide.locator("[data-recommendation]")).to_contain_text("No answer yet")
    wide_card = wide.locator(".best-view figure.wide")
    expect(wide_card.locator("figcaption")).to_have_text(
        "Its course over the answers appears after the first answer.")
    expect(wide_card.locator(".js-plotly-plot")).to_have_count(0)


def test_cant_decide_says_what_was_recorded(wide, live_server):
    sid, http = new_session(live_server)
    wide.goto(f"/#/sessions/{sid}/query")
    wait_for_query(wide, 0)
    wide.get_by_role("button", name="Can't decide").click()
    wait_for_query(wide, 1)
    expect(wide.locator("#status .notice")).to_have_text(
        "Recorded: can't decide between A and B. They are placed side by side, and the "
        "learner learns no preference from it.")
    answer = http.get(f"/api/sessions/{sid}/history").json()["entries"][0]
    assert len(answer["ranking"]) == 1 and len(answer["ranking"][0]) == 2


def test_after_a_ranking_is_sent_the_focus_is_on_the_next_querys_heading(wide, live_server):
    sid, _ = new_session(live_server, answers=3, query_mode="ranking")
    wide.goto(f"/#/sessions/{sid}/query")
    wait_for_query(wide, 3)
    place_all(wide)
    submit = wide.get_by_role("button", name="Submit ranking")
    submit.focus()
    wide.keyboard.press("Enter")
    wait_for_query(wide, 4)
    focused = wide.evaluate("document.activeElement.tagName + '#' + document.activeElement.id")
    assert focused == "H2#query-heading", focused


def test_the_dose_map_shades_the_states_never_visited_and_the_export_says_so(wide, live_server):
    import json
    from pathlib import Path

    sid, http = new_session(live_server, answers=6)
    wide.goto(f"/#/sessions/{sid}/best")
    best = http.get(f"/api/sessions/{sid}/best").json()
    coverage = best["dose_map"]["coverage"]
    assert 0 < coverage["share"] < 1
    plot = wide.locator(".best-view .js-plotly-plot").nth(1)
    expect(plot).to_be_visible()
    shade = plot.evaluate("el => el.data.find((t) => t.meta === 'unvisited').z")
    # Grey exactly where no treatment went.
    assert [[v is not None for v in row] for row in shade] == \
        [[not seen for seen in row] for row in coverage["visited"]]
    unvisited = round(100 * (1 - coverage["share"]))
    expect(wide.locator("[data-coverage]")).to_contain_text(
        f"Shaded grey: the states no treatment of this session reached ({unvisited}% of the map)")
    expect(wide.locator("[data-caveat]")).to_have_text(coverage["text"])
    with wide.expect_download() as download:
        wide.get_by_role("button", name="Export this policy").click()
    policy = json.loads(Path(download.value.path()).read_text())
    assert policy["caveat"] == coverage["text"]
    assert policy["learned_on"] == {"tumor": coverage["tumor"], "toxicity": coverage["toxicity"],
                                    "states": coverage["states"]}


def test_about_the_model_says_what_m_w_and_the_dose_are_and_what_this_is_not(wide, live_server):
    sid, _ = new_session(live_server)
    wide.goto(f"/#/sessions/{sid}/query")
    wait_for_query(wide, 0)
    about = wide.locator("[data-about]")
    about.get_by_text("About the model").click()
    for words in ("tumor size M", "toxicity W", "a share of the largest dose",
                  "Nothing it recommends has been validated on patients"):
        expect(about).to_contain_text(words)
    expect(about.locator("p").last).to_be_visible()
    box = about.bounding_box()
    assert box["x"] >= 0 and box["x"] + box["width"] <= wide.width  # nothing clipped
    screenshot(wide, f"about-model-{wide.width}")


def test_the_header_shows_who_is_signed_in_and_the_connection_whole(wide, live_server):
    wide.goto("/#/")
    name = wide.locator(".header-user-name")
    expect(name).to_contain_text(live_server.user)
    # Neither cut to "Signed in a…" nor wrapped over two lines.
    assert name.evaluate("el => el.scrollWidth <= el.clientWidth")
    status = wide.locator("#server-status")
    expect(status).to_contain_text("connected")
    height = status.evaluate("el => el.getBoundingClientRect().height")
    line = status.evaluate("el => parseFloat(getComputedStyle(el).lineHeight) || 20")
    assert height < 1.5 * line, (height, line)


def test_the_recommendation_names_a_full_dose_phase(wide, live_server):
    sid, http = new_session(live_server, start={"kind": "constant", "dose": 0.95})
    wide.goto(f"/#/sessions/{sid}/best")
    summary = http.get(f"/api/sessions/{sid}/best").json()["outcome"]["summary"]
    assert summary.startswith("full dose in months 0–11; ")
    assert ", the end, " in summary  # the survival at month 12 beside month 6
    expect(wide.locator("[data-recommendation] strong")).to_have_text(summary)


def test_a_note_survives_a_reload_and_comes_back_with_an_undo(wide, live_server):
    sid, http = new_session(live_server, answers=1)
    wide.goto(f"/#/sessions/{sid}/query")
    wait_for_query(wide, 1)
    field = wide.get_by_label("Note with this answer")
    field.fill("A draft not sent yet")
    wide.reload()
    wait_for_query(wide, 1)
    expect(field).to_have_value("A draft not sent yet")
    field.fill("Too toxic in month 2")
    wide.get_by_role("button", name="A is better", exact=True).click()
    wait_for_query(wide, 2)
    expect(field).to_have_value("")  # the next query's own note
    wide.get_by_role("button", name="Undo last answer").click()
    wait_for_query(wide, 3)  # query 1 reopened, under a new id
    expect(field).to_have_value("Too toxic in month 2")
    # Sent again, the note goes with it.
    wide.get_by_role("button", name="B is better", exact=True).click()
    wait_for_query(wide, 4)
    assert http.get(f"/api/sessions/{sid}/history").json()["entries"][1]["note"] == \
        "Too toxic in month 2"


@pytest.mark.parametrize("content, said", [
    ("not json at all", "wrong.json is not JSON; choose a session exported as JSON"),
    ('{"format": "prefpolicy-policy", "params": []}',
     "wrong.json is JSON but not a prefpolicy session export"),
    ('{"format": "prefpolicy-session", "session": {}}',
     'wrong.json is a session export with parts missing: it has no "version", "policies", '
     '"queries", "answers"'),
])
def test_a_wrong_file_to_import_is_refused_in_words_without_a_console_error(
        page, live_server, tmp_path, content, said):
    # The page fixture fails the test on any console error or warning.
    wrong = tmp_path / "wrong.json"
    wrong.write_text(content)
    page.goto("/#/")
    with page.expect_file_chooser() as chooser:
        page.get_by_text("Import JSON…").click()
    chooser.value.set_files(str(wrong))
    alert = page.get_by_role("alert")
    expect(alert).to_contain_text("Could not import wrong.json")
    expect(alert).to_contain_text(said)


def test_the_patient_chips_are_one_tab_stop_with_arrow_keys_within(wide, live_server):
    sid, _ = new_session(live_server, answers=2, cohort={"size": 6})
    wide.goto(f"/#/sessions/{sid}/query")
    wait_for_query(wide, 2)
    chips = wide.locator(".query-view .patient-chip")
    expect(chips).to_have_count(7)  # "none" and the six patients
    assert chips.evaluate_all("els => els.filter((el) => el.tabIndex === 0).length") == 1
    chips.first.focus()
    wide.keyboard.press("ArrowRight")
    expect(chips.nth(1)).to_be_focused()
    wide.keyboard.press("End")
    expect(chips.nth(6)).to_be_focused()
    # The arrows moved between the chips; they answered nothing (← and → answer a pair).
    expect(wide.locator(".query-view")).to_have_attribute("data-query-id", "2")
    wide.keyboard.press("Enter")  # follow patient 6
    expect(wide.locator(".query-view .patient-chip.is-selected")).to_have_attribute(
        "data-patient", "5")
    # One Tab leaves the group.
    wide.locator(".query-view .patient-chip.is-selected").focus()
    wide.keyboard.press("Tab")
    assert wide.evaluate("!document.activeElement.classList.contains('patient-chip')")


def test_the_history_says_each_answer_in_words(page, live_server):
    sid, http = new_session(live_server)
    page.goto(f"/#/sessions/{sid}/query")
    wait_for_query(page, 0)
    page.get_by_role("button", name="Can't decide").click()
    wait_for_query(page, 1)
    page.get_by_role("button", name="B is better", exact=True).click()
    wait_for_query(page, 2)
    page.get_by_role("navigation", name="Views").get_by_role("link", name="History & replay").click()
    answers = page.locator(".timeline-answer")
    expect(answers).to_have_count(2)
    texts = answers.all_inner_texts()
    assert not any("≻" in t for t in texts), texts
    assert any(t.endswith("(tied)") and " and " in t for t in texts), texts
    assert any(", then " in t for t in texts), texts


def test_the_form_speaks_plainly_and_every_choice_shows_whole(wide, live_server):
    wide.goto("/#/new")
    form = wide.locator("form.new-session")
    form.get_by_text("Advanced settings").click()
    form.get_by_label("Emulated — a simulated expert answers").check()
    form.get_by_label("Treat", exact=True).select_option("cohort")
    labels = form.locator("label").all_inner_texts()
    for jargon in ("Self-training", "Offspring", "σ", "utility"):
        assert not any(jargon in label for label in labels), (jargon, labels)
    # The technical names are kept in the hints under the plain ones.
    expect(form.locator(".field", has_text="Search rounds per new treatment")).to_contain_text(
        "Self-training rounds")
    # Each select is wide enough for the text of every option it offers.
    cut = form.evaluate("""form => {
      const ctx = document.createElement("canvas").getContext("2d");
      const out = [];
      for (const select of form.querySelectorAll("select")) {
        if (select.closest("[hidden]")) continue;
        const style = getComputedStyle(select);
        ctx.font = `${style.fontWeight} ${style.fontSize} ${style.fontFamily}`;
        const room = select.clientWidth - parseFloat(style.paddingLeft) - parseFloat(style.paddingRight);
        for (const option of select.options) {
          const need = ctx.measureText(option.text).width;
          if (need > room) out.push(`${select.name}: ${option.text} (${need.toFixed(0)} > ${room.toFixed(0)})`);
        }
      }
      return out;
    }""")
    assert cut == [], cut
    screenshot(wide, f"new-session-{wide.width}")
