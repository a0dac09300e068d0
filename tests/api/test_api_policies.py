"""Policies, the recommended one with its dose map, and J_t's weights."""

import pytest

from factories import answer_open, make_session


def test_policy_has_its_parameters_treatment_and_score(client):
    sid = make_session(client)["id"]
    answer_open(client, sid)
    policy = client.get(f"/api/sessions/{sid}/policies/1").json()
    assert policy["id"] == 1 and policy["first_query"] == 0
    assert len(policy["params"]) == 41
    trajectory = policy["trajectory"]
    assert policy["score"] == max(max(trajectory["tumor"]), max(trajectory["toxicity"]))
    shown = client.get(f"/api/sessions/{sid}/history").json()["entries"][0]["shown"]
    assert {p["id"] for p in shown} == {0, 1}


def test_unknown_policy(client):
    sid = make_session(client)["id"]
    missing = client.get(f"/api/sessions/{sid}/policies/9")
    assert missing.status_code == 404 and "no policy 9" in missing.json()["detail"]
    negative = client.get(f"/api/sessions/{sid}/policies/-1")
    assert negative.status_code == 422 and "pid" in negative.json()["detail"]


def test_best_with_dose_map(client):
    sid = make_session(client)["id"]
    for _ in range(4):
        answer_open(client, sid)
    best = client.get(f"/api/sessions/{sid}/best").json()
    session = client.get(f"/api/sessions/{sid}").json()
    assert best["id"] == session["best"] and best["n_answers"] == 4
    grid = best["dose_map"]
    assert grid["tumor"][0] == 0 and grid["toxicity"][0] == 0
    assert len(grid["dose"]) == len(grid["toxicity"])
    assert {len(row) for row in grid["dose"]} == {len(grid["tumor"])}
    assert all(0 < d < 1 for row in grid["dose"] for d in row)
    policy = client.get(f"/api/sessions/{sid}/policies/{best['id']}").json()
    assert best["params"] == policy["params"]


@pytest.mark.parametrize("method", ["ppl-ei", "ppl"])
def test_utility_weights_with_their_bin_layout(client, method):
    sid = make_session(client, method=method)["id"]
    answer_open(client, sid)
    utility = client.get(f"/api/sessions/{sid}/utility").json()
    assert utility["method"] == method and utility["reason"] is None
    assert len(utility["weights"]) == 490 and any(w != 0 for w in utility["weights"])
    assert utility["layout"]["shape"] == [7, 7, 10]
    assert utility["layout"]["order"] == ["tumor", "toxicity", "dose"]


@pytest.mark.parametrize("method", ["es", "ppl-parametric"])
def test_no_utility_weights_says_why(client, method):
    sid = make_session(client, method=method)["id"]
    answer_open(client, sid)
    utility = client.get(f"/api/sessions/{sid}/utility").json()
    assert utility["weights"] is None and utility["layout"] is None
    assert method in utility["reason"] or "ES" in utility["reason"]


def test_history_records_every_answer(client):
    sid = make_session(client, expert={"kind": "emulated"})["id"]
    answer_open(client, sid)
    client.post(f"/api/sessions/{sid}/auto", json={"n": 3})
    history = client.get(f"/api/sessions/{sid}/history").json()
    assert history["emulated"] and history["open_query_id"] == 4
    entries = history["entries"]
    assert [e["seq"] for e in entries] == [0, 1, 2, 3]
    assert [e["source"] for e in entries] == ["human", "auto", "auto", "auto"]
    assert entries == sorted(entries, key=lambda e: e["answered_at"])
    for e in entries:
        assert {p["id"] for p in e["shown"]} == {pid for level in e["ranking"] for pid in level}
        assert e["sigma"] > 0 and e["alpha"] > 0 and e["n_calls"] >= 2
        chosen = client.get(f"/api/sessions/{sid}/policies/{e['recommended']}").json()
        assert e["recommended_score"] == chosen["score"]
        # The names before, kept: the recommended policy's, despite "best".
        assert (e["best_score"], e["best_outcome"]) == (e["recommended_score"],
                                                        e["recommended_outcome"])
    assert [e["n_comparisons"] for e in entries] == sorted(e["n_comparisons"] for e in entries)
