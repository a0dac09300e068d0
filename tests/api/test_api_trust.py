"""What a clinician needs to trust a recommendation, as the API gives it: a survival
figure that separates treatments, the reference treatment beside every one, progress
against a plan, the recommendation and the learned utility in words, notes."""

import csv
import io

import pytest

from factories import FAST, answer_open, make_session
from prefpolicy.core.sim.cancer import CancerTreatment


def test_shown_treatments_carry_a_survival_figure_that_separates_them(client):
    sid = make_session(client, query_mode="archive")["id"]
    client.post(f"/api/sessions/{sid}/auto", json={"n": 6})
    query = client.get(f"/api/sessions/{sid}/query").json()
    figures = [p["outcome"] for p in query["policies"]]
    assert all(f["survival_month"] == 6 for f in figures)
    for p in query["policies"]:
        f, traj = p["outcome"], p["trajectory"]
        assert f["survival"] == traj["survival"][6]
        assert f["peak_tumor"] == max(traj["tumor"]) and f["score"] == max(
            max(traj["tumor"]), max(traj["toxicity"]))
        assert 0 < f["rmst"] <= 12
        assert "survival" in f["summary"] and "month 6" in f["summary"]
    # Month 12 says 0.00 of nearly everything; month 6 tells treatments apart.
    assert len({round(f["survival"], 2) for f in figures}) > 1


def test_the_survival_month_is_set_per_session_within_the_horizon(client):
    session = make_session(client, survival_month=3, horizon=10)
    assert session["display"]["survival_month"] == 3
    query = client.get(f"/api/sessions/{session['id']}/query").json()
    assert query["policies"][0]["outcome"]["survival_month"] == 3
    response = client.post("/api/sessions", json={"name": "x", "horizon": 4, "survival_month": 6,
                                                  "settings": FAST})
    assert response.status_code == 422
    assert response.json()["detail"] == ("survival_month must be an integer in [1, 4] "
                                         "(the horizon), got 6")


def test_the_reference_treatment_is_beside_every_query_and_the_recommendation(client):
    sid = make_session(client)["id"]
    reference = client.get(f"/api/sessions/{sid}/query").json()["reference"]
    constant = CancerTreatment().rollout_doses([0.5] * 12)
    assert reference["dose"] == 0.5 and reference["label"] == "constant 0.5"
    assert reference["trajectory"]["tumor"] == constant.tumor.tolist()
    assert reference["outcome"]["score"] == pytest.approx(2.7358741923566834)
    best = client.get(f"/api/sessions/{sid}/best").json()
    assert best["reference"] == reference
    assert best["comparison"].startswith(f"peak {best['outcome']['score']:.2f} vs 2.74 for "
                                         f"constant 0.5")


def test_a_session_may_have_another_reference_or_none(client):
    other = make_session(client, reference={"kind": "constant", "dose": 0.3})
    assert other["display"]["reference"] == {"kind": "constant", "dose": 0.3}
    none = make_session(client, reference={"kind": "none"})["id"]
    assert client.get(f"/api/sessions/{none}/query").json()["reference"] is None
    assert client.get(f"/api/sessions/{none}/best").json()["comparison"] is None
    response = client.post("/api/sessions", json={"name": "x", "settings": FAST,
                                                  "reference": {"kind": "constant", "dose": 2}})
    assert response.status_code == 422
    assert response.json()["detail"] == ("reference.constant.dose: Input should be less than or "
                                         "equal to 0.999")


def test_a_session_can_start_from_its_reference(client):
    session = make_session(client, reference={"kind": "constant", "dose": 0.4},
                           start={"kind": "reference"})
    assert session["start"] == {"kind": "constant", "dose": 0.4}
    query = client.get(f"/api/sessions/{session['id']}/query").json()
    first = [p for p in query["policies"] if p["id"] == 0][0]
    assert first["trajectory"]["tumor"] == query["reference"]["trajectory"]["tumor"]
    response = client.post("/api/sessions", json={"name": "x", "settings": FAST,
                                                  "reference": {"kind": "none"},
                                                  "start": {"kind": "reference"}})
    assert response.status_code == 422
    assert "no reference treatment to start from" in response.json()["detail"]


def test_progress_counts_answers_against_the_plan_and_since_a_better_one(client):
    sid = make_session(client, planned_answers=3, query_mode="ranking")["id"]
    progress = client.get(f"/api/sessions/{sid}/query").json()["progress"]
    assert progress == {"n_answers": 0, "planned_answers": 3, "done": False,
                        "answers_since_better": 0, "stale": False}
    history = []
    for _ in range(3):
        query = answer_open(client, sid)
        history.append(query["best"])
    progress = query["progress"]
    assert progress["n_answers"] == 3 and progress["done"] is True
    bests = [0] + history
    last_change = max([k for k in range(1, 4) if bests[k] != bests[k - 1]], default=0)
    assert progress["answers_since_better"] == 3 - last_change


def test_a_ranking_with_fewer_treatments_than_asked_says_why(client):
    sid = make_session(client, query_mode="ranking", ranking_size=4)["id"]
    query = client.get(f"/api/sessions/{sid}/query").json()
    assert len(query["policies"]) == 2
    assert query["explain"] == ("Only 2 treatments have been demonstrated so far; rankings "
                                "show up to 4 once there are more.")


def test_a_treatment_shown_again_says_where_it_was_ranked(client):
    sid = make_session(client, query_mode="ranking")["id"]
    first = client.get(f"/api/sessions/{sid}/query").json()
    ids = [p["id"] for p in first["policies"]]
    assert all(p["seen"] is None for p in first["policies"])
    nxt = client.post(f"/api/sessions/{sid}/answers",
                      json={"query_id": 0, "ranking": [[ids[1]], [ids[0]]]}).json()
    seen = {p["id"]: p["seen"] for p in nxt["policies"]}
    for pid, rank in ((ids[1], 1), (ids[0], 2)):
        if pid in seen:
            assert seen[pid] == {"query_id": 0, "seq": 0, "rank": rank, "of": 2}


def test_the_recommendation_and_the_utility_in_words(client):
    sid = make_session(client, method="ppl", query_mode="archive")["id"]
    assert client.get(f"/api/sessions/{sid}/utility").json()["regions"] == []
    client.post(f"/api/sessions/{sid}/auto", json={"n": 4})
    best = client.get(f"/api/sessions/{sid}/best").json()
    summary = best["outcome"]["summary"]
    assert summary.startswith(("full dose", "high dose", "moderate dose", "low dose", "no dose",
                               "about "))
    assert "peak toxicity" in summary and ", the end," in summary  # survival at month 12 too
    regions = client.get(f"/api/sessions/{sid}/utility").json()["regions"]
    assert regions and {r["kind"] for r in regions} <= {"rewards", "penalises"}
    assert all(r["text"].startswith(f"J_t {r['kind']} a dose of {r['dose']}") for r in regions)
    weights = [r["weight"] for r in regions if r["kind"] == "rewards"]
    assert weights == sorted(weights, reverse=True)


def test_a_note_is_kept_in_the_log_the_history_the_exports_and_an_import(client):
    sid = make_session(client)["id"]
    query = client.get(f"/api/sessions/{sid}/query").json()
    ranking = [[p["id"]] for p in query["policies"]]
    note = "B's toxicity <script>alert(1)</script> is too high in month 3"
    response = client.post(f"/api/sessions/{sid}/answers",
                           json={"query_id": 0, "ranking": ranking, "note": note})
    assert response.status_code == 200, response.text
    assert client.get(f"/api/sessions/{sid}/history").json()["entries"][0]["note"] == note
    doc = client.get(f"/api/sessions/{sid}/export").json()
    assert doc["answers"][0]["note"] == note
    rows = list(csv.DictReader(io.StringIO(
        client.get(f"/api/sessions/{sid}/export?format=csv").text)))
    assert rows[0]["note"] == note and float(rows[0]["better_survival_month_6"]) > 0
    copy = client.post("/api/sessions/import", json=doc).json()
    assert copy["name"] == "test session (copy)"
    assert client.get(f"/api/sessions/{copy['id']}/history").json()["entries"][0]["note"] == note


def test_a_note_over_its_length_is_refused(client):
    sid = make_session(client)["id"]
    query = client.get(f"/api/sessions/{sid}/query").json()
    response = client.post(f"/api/sessions/{sid}/answers", json={
        "query_id": 0, "ranking": [[p["id"]] for p in query["policies"]], "note": "x" * 1001})
    assert response.status_code == 422 and "note" in response.json()["detail"]
    assert client.get(f"/api/sessions/{sid}").json()["n_answers"] == 0


def test_the_display_settings_survive_export_and_import(client):
    sid = make_session(client, survival_month=4, planned_answers=12,
                       reference={"kind": "constant", "dose": 0.6})["id"]
    doc = client.get(f"/api/sessions/{sid}/export").json()
    copy = client.post("/api/sessions/import", json=doc).json()
    assert copy["display"] == {"survival_month": 4, "planned_answers": 12,
                               "reference": {"kind": "constant", "dose": 0.6}}


def test_a_tie_shares_its_place_in_the_seen_before_cue(client):
    sid = make_session(client, query_mode="ranking", ranking_size=3)["id"]
    client.post(f"/api/sessions/{sid}/auto", json={"n": 1})
    query = client.get(f"/api/sessions/{sid}/query").json()
    ids = [p["id"] for p in query["policies"]]
    assert len(ids) == 3
    nxt = client.post(f"/api/sessions/{sid}/answers", json={
        "query_id": query["id"], "ranking": [[ids[0], ids[1]], [ids[2]]]}).json()
    again = [p for p in nxt["policies"] if p["id"] in ids]
    assert again  # the next ranking shows some of them again
    for p in again:
        assert p["seen"] == {"query_id": query["id"], "seq": query["n_answers"],
                             "rank": 3 if p["id"] == ids[2] else 1, "of": 3}


def test_seen_before_is_the_last_showing_in_the_whole_log(client):
    # Pair mode shows archive policies again and again: the cue must name the
    # latest earlier answer that ranked each shown policy, found by reading the
    # log from its end.
    sid = make_session(client, query_mode="pair")["id"]
    client.post(f"/api/sessions/{sid}/auto", json={"n": 40})
    query = client.get(f"/api/sessions/{sid}/query").json()
    answers = client.get(f"/api/sessions/{sid}/export").json()["answers"]
    for shown in query["policies"]:
        expected = None
        for k, answer in enumerate(answers):
            above = 0
            for level in answer["ranking"]:
                if shown["id"] in level:
                    expected = {"query_id": answer["query_id"], "seq": k, "rank": above + 1,
                                "of": sum(map(len, answer["ranking"]))}
                above += len(level)
        assert shown["seen"] == expected
    assert any(p["seen"] is not None for p in query["policies"])
