"""Every click counts, in the browser: no question between treatments practically the
same (and a cue where an older session asks one), the stop advice, how sure the
recommendation is, and rankings whose other members change."""

import pytest

pytest.importorskip("playwright.sync_api", reason="browser tests need Playwright for Python")

from playwright.sync_api import expect

from app_driver import open_view, shown_ids, wait_for_query

TOLERANCE = 0.02


def _session(live_server, seed, **settings):
    http = live_server.client()
    sid = http.post("/api/sessions", json={"name": "Clicks", "seed": seed,
                                           "settings": {"rounds": 20, **settings}}).json()["id"]
    return sid, http


def _auto_until(http, sid, done, most):
    """Let the emulated expert answer one at a time until ``done(query)``; the query."""
    for _ in range(most):
        query = http.get(f"/api/sessions/{sid}/query").json()
        if done(query):
            return query
        assert http.post(f"/api/sessions/{sid}/auto", json={"n": 1}).status_code == 200
    raise AssertionError(f"not reached in {most} answers")


def _alike(a, b):
    oa, ob = a["outcome"], b["outcome"]
    return (abs(oa["peak_tumor"] - ob["peak_tumor"]) <= TOLERANCE
            and abs(oa["peak_toxicity"] - ob["peak_toxicity"]) <= TOLERANCE
            and all(abs(x - y) <= TOLERANCE for x, y in zip(a["trajectory"]["survival"],
                                                           b["trajectory"]["survival"],
                                                           strict=True)))


def test_no_question_between_treatments_that_are_practically_the_same(page, live_server):
    sid, http = _session(live_server, seed=5)
    page.goto(f"/#/sessions/{sid}/query")
    for k in range(20):
        wait_for_query(page, k)
        query = http.get(f"/api/sessions/{sid}/query").json()
        first, second = query["policies"]
        assert not _alike(first, second), f"query {k} asks between practically equal ones"
        expect(page.locator("[data-same]")).to_have_count(0)
        better = "A" if first["outcome"]["score"] <= second["outcome"]["score"] else "B"
        page.get_by_role("button", name=f"{better} is better", exact=True).click()
    wait_for_query(page, 20)


def test_a_session_without_a_tolerance_says_which_treatment_one_repeats(page, live_server):
    # Sessions stored before the tolerance (or that set none) may still ask one: the page
    # says so where it matters.
    sid, http = _session(live_server, seed=5, tolerance=None)
    query = _auto_until(http, sid, lambda q: any(p["same_as"] is not None
                                                 for p in q["policies"]), 40)
    repeat = next(p for p in query["policies"] if p["same_as"] is not None)
    other = next(p for p in query["policies"] if p["id"] == repeat["same_as"])
    page.goto(f"/#/sessions/{sid}/query")
    wait_for_query(page, query["id"])
    cue = page.locator(f'figure[data-policy-id="{repeat["id"]}"] [data-same]')
    expect(cue).to_have_text(f" · practically the same as treatment {other['label']} "
                             f"(#{other['id']})")


def test_the_page_says_when_one_can_stop_and_how_sure_it_is(page, live_server):
    sid, http = _session(live_server, seed=4)
    query = _auto_until(http, sid, lambda q: q["stop"] is not None and q["stop"]["can_stop"], 60)
    assert query["stop"]["chance"] < 0.05
    page.goto(f"/#/sessions/{sid}/query")
    wait_for_query(page, query["id"])
    expect(page.locator("[data-stop]")).to_have_text(query["stop"]["text"])
    assert query["stop"]["text"].startswith("You can stop: the chance that the next 5 ")
    open_view(page, "Best policy")
    best = http.get(f"/api/sessions/{sid}/best").json()
    expect(page.locator(".best-view [data-stop]")).to_have_text(query["stop"]["text"])
    expect(page.locator("[data-confidence]")).to_have_text(best["confidence_text"])
    expect(page.locator("[data-recommendation]")).to_contain_text(f"(treatment #{best['id']})")
    # Answering may go on: the query is still there.
    open_view(page, "Query")
    wait_for_query(page, query["id"])
    page.get_by_role("button", name="A is better", exact=True).click()
    wait_for_query(page, query["id"] + 1)


def test_a_rankings_other_members_change_and_the_worst_does_not_return(page, live_server):
    http = live_server.client()
    sid = http.post("/api/sessions", json={"name": "Rankings", "seed": 3, "query_mode": "ranking",
                                           "settings": {"rounds": 20}}).json()["id"]
    assert http.post(f"/api/sessions/{sid}/auto", json={"n": 6}).status_code == 200
    page.goto(f"/#/sessions/{sid}/query")
    others, shown = [], []
    for k in range(6, 10):
        wait_for_query(page, k)
        query = http.get(f"/api/sessions/{sid}/query").json()
        ids = [p["id"] for p in query["policies"]]
        assert sorted(shown_ids(page)) == sorted(ids)
        shown.append(ids)
        others.append(frozenset(ids[2:]))  # beside the new one and the best
        for a in query["policies"]:
            for b in query["policies"]:
                assert a["id"] == b["id"] or not _alike(a, b)
        assert http.post(f"/api/sessions/{sid}/auto", json={"n": 1}).status_code == 200
        page.reload()
    assert len(set(others)) > 1, others
    # The worst treatment demonstrated before these rankings is not in all of them.
    earlier = range(shown[0][0])
    scores = {pid: http.get(f"/api/sessions/{sid}/policies/{pid}").json()["score"]
              for pid in earlier}
    worst = max(scores, key=scores.get)
    assert not all(worst in ids for ids in shown), (worst, shown)
