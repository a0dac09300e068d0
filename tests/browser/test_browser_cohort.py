"""A cohort session in the browser: every treatment as a fan over the patients with the
worst patient drawn, a strip to follow one patient, and the recommendation per patient."""

import re

import pytest

pytest.importorskip("playwright.sync_api", reason="browser tests need Playwright for Python")

from playwright.sync_api import expect

from app_driver import new_session, open_view, place_all, screenshot, trace_names, wait_for_query


def cohort_session(live_server, answers=0, **body):
    return new_session(live_server, answers, name="Cohort", cohort={"size": 6}, **body)


def test_each_treatment_is_a_fan_with_its_worst_patient_and_one_can_be_followed(wide, live_server):
    sid, http = cohort_session(live_server, answers=2)
    wide.goto(f"/#/sessions/{sid}/query")
    wait_for_query(wide, 2)
    query = http.get(f"/api/sessions/{sid}/query").json()
    figures = wide.locator(".query-view figure.chart-card")
    expect(figures).to_have_count(2)
    for k in range(2):
        fig = figures.nth(k)
        shown = next(p for p in query["policies"] if p["id"] == int(fig.get_attribute("data-policy-id")))
        names = set(trace_names(fig.locator(".js-plotly-plot")))
        worst = shown["cohort"]["worst"] + 1
        assert {"tumor 10–90% of patients", "toxicity 10–90% of patients",
                "survival 10–90% of patients", f"worst patient ({worst}) tumor"} <= names
        expect(fig.locator("figcaption")).to_contain_text(
            f"mean of 6 patients: peak tumor {shown['outcome']['peak_tumor']:.2f}")
        expect(fig.locator("figcaption")).to_contain_text(
            f"worst fifth's mean peak {shown['outcome']['tail_score']:.2f} · "
            f"worst patient's peak {shown['outcome']['worst_score']:.2f}")
        # The line drawn is the cohort's median; the band is its 10th to 90th percentile.
        data = fig.locator(".js-plotly-plot").evaluate("el => el.data")
        tumor = next(t for t in data if t["name"] == "median tumor")  # named so
        assert tumor["y"] == shown["cohort"]["band"]["tumor"]["p50"]
        band = next(t for t in data if t["name"] == "tumor 10–90% of patients")
        assert band["y"] == shown["cohort"]["band"]["tumor"]["p90"]
    strip = wide.locator("[data-cohort] .patient-strip")
    expect(strip.locator("button")).to_have_count(7)  # "none" and the six patients
    strip.get_by_role("button", name="3", exact=True).click()
    expect(strip.get_by_role("button", name="3", exact=True)).to_have_attribute("aria-pressed", "true")
    for k in range(2):
        fig = figures.nth(k)
        data = fig.locator(".js-plotly-plot").evaluate("el => el.data")
        own = next(t for t in data if t["name"] == "patient 3 tumor")
        shown = next(p for p in query["policies"] if p["id"] == int(fig.get_attribute("data-policy-id")))
        assert own["y"] == shown["cohort"]["patients"][2]["trajectory"]["tumor"]
    screenshot(wide, f"cohort-query-{wide.width}", docs="screenshot-cohort.png" if wide.width == 1400 else None)
    strip.get_by_role("button", name="none").click()
    assert "patient 3 tumor" not in trace_names(figures.first.locator(".js-plotly-plot"))
    # An answer keeps the view working: the next query is drawn as a fan too.
    wide.get_by_role("button", name=re.compile(r"^A is better")).click()
    wait_for_query(wide, 3)
    assert "tumor 10–90% of patients" in trace_names(figures.first.locator(".js-plotly-plot"))


def test_the_recommendation_shows_every_patient_and_their_paths(wide, live_server):
    sid, http = cohort_session(live_server, answers=3)
    wide.goto(f"/#/sessions/{sid}/query")
    wait_for_query(wide, 3)
    open_view(wide, "Best policy")
    best = http.get(f"/api/sessions/{sid}/best").json()
    cohort = best["cohort"]
    table = wide.locator("[data-patients]")
    rows = table.locator("tbody tr")
    expect(rows).to_have_count(6)
    order = sorted(cohort["patients"], key=lambda p: -p["outcome"]["score"])
    assert [int(r) for r in rows.evaluate_all("els => els.map(e => e.dataset.patient)")] == [
        p["index"] for p in order]
    expect(rows.first.locator("th")).to_have_text(f"{cohort['worst'] + 1} (worst)")
    expect(rows.first.locator("td").nth(2)).to_have_text(f"{order[0]['outcome']['score']:.2f}")
    expect(wide.locator(".best-view .fact", has_text="Worst patient's peak")).to_contain_text(
        f"{best['outcome']['worst_score']:.2f}")
    plots = wide.locator(".best-view .js-plotly-plot")
    dose_map = plots.nth(1).evaluate("el => el.data")
    paths = [t for t in dose_map if t.get("legendgroup") == "paths"]
    assert len(paths) == 6
    assert paths[1]["x"] == cohort["patients"][1]["trajectory"]["tumor"]
    assert f"worst patient ({cohort['worst'] + 1}), month 0 →" in [t.get("name") for t in dose_map]
    assert "tumor 10–90% of patients" in trace_names(plots.first)
    wide.locator(".best-view .patient-strip").get_by_role("button", name="2", exact=True).click()
    assert "patient 2 tumor" in trace_names(plots.first)
    table_box = table.bounding_box()
    assert table_box["x"] + table_box["width"] <= wide.width  # nothing clipped at 800 px
    expect(wide.locator("[data-scroll-cue]")).to_be_hidden()  # six rows: shown whole


def test_a_cohort_session_is_created_from_the_form(page, live_server):
    page.goto("/#/new")
    form = page.locator("form.new-session")
    form.get_by_label("Name", exact=True).fill("Cohort from the form")
    form.get_by_label("Treat", exact=True).select_option("cohort")
    expect(form.get_by_label("Initial tumor size M₀")).to_be_disabled()
    form.get_by_label("Patients in the cohort").fill("5")
    form.get_by_text("Advanced settings").click()
    form.get_by_label("Search rounds per new treatment").fill("3")
    form.get_by_role("button", name="Create session").click()
    expect(page).to_have_url(re.compile(r"#/sessions/[^/]+/query$"))
    wait_for_query(page, 0)
    sid = page.url.split("#/sessions/")[1].split("/")[0]
    session = live_server.client().get(f"/api/sessions/{sid}").json()
    assert session["cohort"]["size"] == 5 and session["cohort"]["spec"] == {"size": 5}
    expect(page.locator("[data-cohort] .patient-strip button")).to_have_count(6)


def test_an_emulated_expert_judging_a_cohort_by_its_worst_fifth_is_set_in_the_form(page,
                                                                                   live_server):
    page.goto("/#/new")
    form = page.locator("form.new-session")
    form.get_by_label("Name", exact=True).fill("Judged by the worst fifth")
    form.get_by_label("Emulated — a simulated expert answers").check()
    criterion = form.get_by_label("Judges a cohort by")
    expect(criterion).to_be_hidden()  # one patient: every criterion is the same
    form.get_by_label("Treat", exact=True).select_option("cohort")
    expect(criterion).to_be_visible()
    form.get_by_label("Emulated expert").select_option("myopic")
    expect(criterion).to_be_hidden()  # it judges by its own discounted peak
    form.get_by_label("Emulated expert").select_option("mistake")
    criterion.select_option("cvar20")
    form.get_by_label("Patients in the cohort").fill("5")
    form.get_by_text("Advanced settings").click()
    form.get_by_label("Search rounds per new treatment").fill("3")
    form.get_by_role("button", name="Create session").click()
    expect(page).to_have_url(re.compile(r"#/sessions/[^/]+/query$"))
    sid = page.url.split("#/sessions/")[1].split("/")[0]
    session = live_server.client().get(f"/api/sessions/{sid}").json()
    assert session["expert"]["noise"] == {"kind": "mistake", "epsilon": 0.1, "criterion": "cvar20"}
    expect(page.locator(".session-bar")).to_contain_text(
        "emulated mistake (ε = 0.1), judging by the worst fifth's mean peak")


def test_the_cohort_page_says_which_figure_is_a_mean_and_which_the_median(wide, live_server):
    sid, http = new_session(live_server, 2, name="Cohort of 16", cohort={"size": 16})
    wide.goto(f"/#/sessions/{sid}/best")
    best = http.get(f"/api/sessions/{sid}/best").json()
    out, view = best["outcome"], wide.locator(".best-view")
    card = view.locator(".fact", has_text="Mean peak of max(tumor, toxicity)")
    expect(card).to_contain_text(f"{out['score']:.2f}")
    expect(view.locator(".fact", has_text="Worst fifth's mean peak")).to_contain_text(
        f"{out['tail_score']:.2f}")
    month = out["survival_month"]
    # The other cards are means too, and say so in the words the caption uses.
    for term, value in [("Mean tumor at the end", out["final_tumor"]),
                        ("Mean peak toxicity", out["peak_toxicity"]),
                        (f"Mean survival at month {month}", out["survival"])]:
        expect(view.locator(".fact dt", has_text=term)).to_have_text(term)
        expect(view.locator(".fact", has_text=term).locator("dd").first).to_have_text(f"{value:.2f}")
    # The caption under the chart gives the figures of the lines drawn, each month's
    # median over the patients (the API's trajectory is its band's 50th percentile), and
    # names each one so: no figure of it reads as a mean or as one patient's.
    central, band = best["trajectory"], best["cohort"]["band"]
    for name in ("tumor", "toxicity", "survival"):
        assert central[name] == band[name]["p50"]
    doses = central["dose"][:-1]
    expect(view.locator("[data-course]")).to_have_text(
        "The lines are each month's median over the 16 patients, not one patient's course "
        "(the cards above are means): "
        f"median tumor at the end {central['tumor'][-1]:.2f} "
        f"({central['tumor'][0]:.2f} at month 0, peak {max(central['tumor']):.2f}) · "
        f"peak of the median toxicity {max(central['toxicity']):.2f} · "
        f"median survival at month {month} {central['survival'][month]:.3f} · "
        f"median dose {sum(doses) / len(doses):.2f} on average; "
        f"thin grey: the reference, {best['reference']['label']}")
    if wide.width == 1400:
        screenshot(wide, "cohort-best-1400")
    # Sixteen rows do not fit the table's box: a cue says it scrolls, and how far.
    box, cue = view.locator(".patient-table-wrap"), view.locator("[data-scroll-cue]")
    expect(cue).to_be_visible()
    expect(cue).to_contain_text(re.compile(r"Scroll within the table for every patient: \d+ of 16"))
    box.evaluate("el => { el.scrollTop = el.scrollHeight; }")
    expect(cue).to_contain_text("The end of the table")
    header = view.locator(".patient-table thead th").first
    assert header.bounding_box()["y"] >= box.bounding_box()["y"] - 1  # the header stays in view
    if wide.width == 800:
        screenshot(wide, "cohort-table-800")


def test_a_cohorts_ranking_cards_give_its_three_figures(wide, live_server):
    sid, http = cohort_session(live_server, answers=1, query_mode="ranking")
    wide.goto(f"/#/sessions/{sid}/query")
    wait_for_query(wide, 1)
    query = http.get(f"/api/sessions/{sid}/query").json()
    place_all(wide)  # the captions go with the cards once placed
    cards = wide.locator(".rank-card")
    expect(cards).to_have_count(len(query["policies"]))
    for policy in query["policies"]:
        out = policy["outcome"]
        card = wide.locator(f'.rank-card[data-id="{policy["id"]}"]')
        expect(card.locator(".rank-caption").first).to_contain_text(
            f"means of 6 patients: peaks: tumor {out['peak_tumor']:.2f}")
        expect(card.locator(".rank-caption").first).to_contain_text(
            f"peak: mean {out['score']:.2f}, worst fifth {out['tail_score']:.2f}, "
            f"worst {out['worst_score']:.2f}")


def test_the_search_rounds_follow_the_method_and_the_patients_unless_set(page, live_server):
    # One patient's ppl-ei sessions search 3200 rounds, a cohort's 400 (each offspring is
    # simulated on every patient); the form shows the default it will get, and a number
    # the user typed stays.
    page.goto("/#/new")
    form = page.locator("form.new-session")
    form.get_by_text("Advanced settings").click()
    rounds = form.get_by_label("Search rounds per new treatment")
    expect(rounds).to_have_value("3200")
    form.get_by_label("Treat", exact=True).select_option("cohort")
    expect(rounds).to_have_value("400")
    form.get_by_label("Treat", exact=True).select_option("one")
    expect(rounds).to_have_value("3200")
    form.get_by_label("Method").select_option("ppl")
    expect(rounds).to_have_value("20")
    form.get_by_label("Method").select_option("ppl-ei")
    rounds.fill("900")
    form.get_by_label("Treat", exact=True).select_option("cohort")
    expect(rounds).to_have_value("900")
    form.get_by_label("Treat", exact=True).select_option("one")
    rounds.fill("3200")
    form.get_by_label("Name", exact=True).fill("The default search")
    form.get_by_role("button", name="Create session").click()
    expect(page).to_have_url(re.compile(r"#/sessions/[^/]+/query$"))
    sid = page.url.split("#/sessions/")[1].split("/")[0]
    assert live_server.client().get(f"/api/sessions/{sid}").json()["config"]["rounds"] == 3200
