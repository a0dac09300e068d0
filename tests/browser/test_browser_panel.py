"""The panel view in the browser: each member's answers, rate of mistakes and agreement,
the flag on an expert who answers against the panel, Krippendorff's alpha, the
recommendation, and the pairs that split the panel drawn side by side; an observer reads
it too, and a session that weighs no answer by who gave it says why."""

import re
import uuid

import pytest

pytest.importorskip("playwright.sync_api", reason="browser tests need Playwright for Python")

from playwright.sync_api import expect

from app_driver import screenshot
from conftest import VIEWPORT
from factories import oracle_ranking, worst_first

PASSWORD = "a long enough password"
# "0.03 (0.01–0.38)": a rate of mistakes with its 90% interval; "68%": an agreement.
RATE = re.compile(r"^\d\.\d\d \(\d\.\d\d–\d\.\d\d\)$")
PERCENT = re.compile(r"^\d{1,3}%$")
PANEL_SETTINGS = {"rounds": 3, "offspring": 5, "recommend": "evidence", "reliability": "estimated"}


def panel_session(live_server, mode: str, answers: int = 15) -> tuple[str, dict[str, str]]:
    """A session weighed by estimated reliability, its owner and two experts answering in
    turn through the API, the second expert the worst first every time; its id and the
    experts' names by part ("ada": agrees, "ben": against)."""
    tag = uuid.uuid4().hex[:6]
    names = {"ada": f"ada-{tag}", "ben": f"ben-{tag}"}
    tokens = {part: live_server.add_user(name) for part, name in names.items()}
    owner = live_server.client()
    response = owner.post("/api/v1/sessions", json={
        "name": f"Tumour board {mode}", "seed": 7, "method": "ppl-ei", "query_mode": mode,
        "settings": PANEL_SETTINGS})
    assert response.status_code == 201, response.text
    sid = response.json()["id"]
    for name in names.values():
        added = owner.post(f"/api/v1/sessions/{sid}/members", json={"username": name, "role": "expert"})
        assert added.status_code == 201, added.text
    turns = [(owner, oracle_ranking), (live_server.client(tokens["ada"]), oracle_ranking),
             (live_server.client(tokens["ben"]), worst_first)]
    for k in range(answers):
        http, rank = turns[k % 3]
        query = http.get(f"/api/v1/sessions/{sid}/query").json()
        given = http.post(f"/api/v1/sessions/{sid}/answers",
                          json={"query_id": query["id"], "ranking": rank(query)})
        assert given.status_code == 200, given.text
    return sid, names


def test_the_panel_flags_the_expert_who_answers_against_it(page, live_server, browser):
    sid, names = panel_session(live_server, "pair")
    page.goto(f"/#/sessions/{sid}/panel")
    view = page.locator(".panel-view")
    rows = view.locator(".panel-table tbody tr")
    expect(rows).to_have_count(3)
    expect(rows.nth(0)).to_have_attribute("data-member", live_server.user)
    expect(rows.nth(0)).to_have_attribute("data-role", "owner")
    ben = view.locator(f'.panel-table tr[data-member="{names["ben"]}"]')
    ada = view.locator(f'.panel-table tr[data-member="{names["ada"]}"]')
    expect(ben).to_have_attribute("data-flagged", "true")
    expect(ben.locator("[data-flag]")).to_be_visible()
    expect(ada).to_have_attribute("data-flagged", "false")
    expect(ada.locator("[data-flag]")).to_have_count(0)
    for row in (rows.nth(0), ada, ben):
        expect(row.locator("td").first).to_have_text("5")  # five answers each, in turn
        expect(row.locator("[data-rate]")).to_have_text(RATE)
        expect(row.locator(".agreement-value")).to_have_text(PERCENT)
    evidence = view.locator(f'[data-flags] li[data-member="{names["ben"]}"]')
    expect(evidence).to_contain_text("answers run against the panel's: agreement ")
    expect(evidence).to_contain_text("comparisons contradicted, estimated mistake rate")
    expect(view.locator("[data-flags] li")).to_have_count(1)
    # Answered in turn, pairs never hold the same two treatments: no alpha, no split.
    alpha = view.locator("[data-alpha]")
    expect(alpha).to_contain_text("No pair compared by two members yet.")
    expect(view.locator("[data-no-splits]")).to_be_visible()
    expect(view.locator("[data-recommended]")).to_contain_text("likely the best of those shown")
    screenshot(page, "panel")

    # An observer reads the same panel.
    observer = f"observer-{uuid.uuid4().hex[:6]}"
    live_server.add_user(observer, PASSWORD)
    added = live_server.client().post(f"/api/v1/sessions/{sid}/members",
                                      json={"username": observer, "role": "observer"})
    assert added.status_code == 201, added.text
    context = browser.new_context(viewport=VIEWPORT, base_url=live_server.url)
    try:
        live_server.sign_in(context, observer, PASSWORD)
        theirs = context.new_page()
        errors = []
        theirs.on("pageerror", lambda e: errors.append(str(e)))
        theirs.goto(f"/#/sessions/{sid}/query")
        theirs.get_by_role("navigation", name="Views").get_by_role("link", name="Panel").click()
        expect(theirs).to_have_url(f"{live_server.url}/#/sessions/{sid}/panel")
        their_rows = theirs.locator(".panel-view .panel-table tbody tr")
        expect(their_rows).to_have_count(4)
        expect(their_rows.nth(3)).to_have_attribute("data-member", observer)
        expect(their_rows.nth(3)).to_have_attribute("data-role", "observer")
        expect(theirs.locator(f'.panel-table tr[data-member="{names["ben"]}"]')).to_have_attribute(
            "data-flagged", "true")
        assert errors == []
    finally:
        context.close()


def test_the_pairs_that_split_the_panel_are_drawn_side_by_side(page, live_server):
    sid, names = panel_session(live_server, "ranking")
    panel = live_server.client().get(f"/api/v1/sessions/{sid}/panel").json()
    splits = panel["splits"]
    assert len(splits) > 5, splits  # more than the view draws at first
    page.goto(f"/#/sessions/{sid}/panel")
    view = page.locator(".panel-view")
    expect(view.locator(f'.panel-table tr[data-member="{names["ben"]}"]')).to_have_attribute(
        "data-flagged", "true")
    alpha = view.locator("[data-alpha]")
    expect(alpha).to_have_attribute("data-alpha", str(panel["alpha"]))
    expect(alpha).to_contain_text("1 when they always agree, 0 when they agree as often as chance")
    cards = view.locator(".split")
    expect(cards).to_have_count(5)
    # The latest first: the pair with the newest treatment.
    latest = max(splits, key=lambda s: (max(s["policies"]), min(s["policies"])))
    first = cards.first
    expect(first).to_have_attribute("data-policies", ",".join(map(str, latest["policies"])))
    expect(first.locator('[data-for="first"]')).to_contain_text(", ".join(latest["for_first"]))
    expect(first.locator('[data-for="second"]')).to_contain_text(", ".join(latest["for_second"]))
    for k in range(5):
        expect(cards.nth(k).locator(".js-plotly-plot")).to_have_count(2)
        expect(cards.nth(k).locator(".main-svg").first).to_be_visible()
    a, b = latest["policies"]
    expect(first.locator("figure.chart-card").nth(0)).to_have_attribute("data-policy-id", str(a))
    expect(first.locator("figure.chart-card").nth(1)).to_have_attribute("data-policy-id", str(b))
    show_all = view.get_by_role("button", name=f"Show all {len(splits)} splits")
    show_all.click()
    expect(cards).to_have_count(len(splits))
    expect(show_all).to_have_count(0)
    expect(view.locator(".split .js-plotly-plot")).to_have_count(2 * len(splits))
    screenshot(page, "panel-splits")


def test_a_session_without_an_estimate_says_why_and_counts_the_answers(page, live_server):
    http = live_server.client()
    response = http.post("/api/v1/sessions", json={"name": "Winner's panel", "seed": 4,
                                                   "method": "ppl", "settings": {"rounds": 3, "offspring": 5}})
    assert response.status_code == 201, response.text
    sid = response.json()["id"]
    for _ in range(2):
        query = http.get(f"/api/v1/sessions/{sid}/query").json()
        assert http.post(f"/api/v1/sessions/{sid}/answers",
                         json={"query_id": query["id"], "ranking": oracle_ranking(query)}).status_code == 200
    page.goto(f"/#/sessions/{sid}/panel")
    view = page.locator(".panel-view")
    expect(view.locator("[data-reason]")).to_contain_text("recommend=evidence")
    rows = view.locator(".panel-table tbody tr")
    expect(rows).to_have_count(1)
    expect(rows.first.locator("td")).to_have_text(["2"])
    expect(view.locator("[data-recommended]")).to_contain_text("the winner of the comparisons")
    expect(view.locator(".split")).to_have_count(0)

