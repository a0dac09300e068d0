"""Export (JSON, CSV), import and replay."""

import csv
import io
import json
import math
import sqlite3
from datetime import UTC, datetime

import numpy as np
import pytest

from factories import (
    answer_open,
    finished,
    make_client,
    make_session,
    state_of,
    worst_first,
)
from prefpolicy.api.schemas import ExportDoc
from prefpolicy.core.learn.config import LearnerConfig
from prefpolicy.service import bounds, exchange


def played(client, **overrides) -> str:
    sid = make_session(client, query_mode="ranking", **overrides)["id"]
    answer_open(client, sid)
    answer_open(client, sid, rank=worst_first)
    client.post(f"/api/sessions/{sid}/auto", json={"n": 3, "noise": {"kind": "mistake",
                                                                     "epsilon": 0.5}})
    return sid


def test_export_carries_everything_needed(client):
    sid = played(client)
    response = client.get(f"/api/sessions/{sid}/export")
    assert response.headers["content-type"] == "application/json"
    assert "attachment" in response.headers["content-disposition"]
    doc = response.json()
    assert doc["format"] == "prefpolicy-session" and doc["version"] == 1
    assert doc["session"]["config"]["query_mode"] == "ranking"
    assert len(doc["answers"]) == 5 and len(doc["queries"]) == 6
    assert all(len(p["params"]) == 41 and "trajectory" in p for p in doc["policies"])
    answer = doc["answers"][0]
    assert {"ranking", "answered_at", "sigma", "alpha", "utility", "recommended",
            "confidence"} <= set(answer)
    assert len(answer["utility"]) == 490
    # The recommendation after each answer is the one the session showed then.
    history = client.get(f"/api/sessions/{sid}/history").json()["entries"]
    assert [a["recommended"] for a in doc["answers"]] == [e["recommended"] for e in history]
    shown = {pid for q in doc["queries"] for pid in q["policies"]}
    assert shown <= {p["id"] for p in doc["policies"]}


def test_csv_export_has_one_row_per_compared_pair(client):
    sid = make_session(client, query_mode="archive")["id"]
    client.post(f"/api/sessions/{sid}/answers", json={"query_id": 0, "ranking": [[1], [0]]})
    client.post(f"/api/sessions/{sid}/answers", json={"query_id": 1, "ranking": [[2, 1], [0]]})
    response = client.get(f"/api/sessions/{sid}/export?format=csv")
    assert response.headers["content-type"].startswith("text/csv")
    rows = list(csv.DictReader(io.StringIO(response.text)))
    assert [(r["seq"], r["better_id"], r["worse_id"], r["tie"]) for r in rows] == [
        ("0", "1", "0", "0"),
        ("1", "2", "1", "1"), ("1", "2", "0", "0"), ("1", "1", "0", "0"),
    ]
    assert all(r["answered_at"] for r in rows)


def test_the_streamed_export_is_the_documents_own_bytes_whatever_its_batches(
        client, monkeypatch):
    # One time stamps every export, so that two of them compare byte for byte.
    monkeypatch.setattr(exchange, "utcnow", lambda: datetime(2025, 1, 2, 3, 4, 5, 6789, UTC))
    # A pair-mode session: its placements span answers, so J_t's weights are stored
    # where one began, often in an earlier batch of answers than the one that shows it.
    sid = make_session(client, query_mode="pair")["id"]
    client.post(f"/api/sessions/{sid}/auto", json={"n": 9})
    batches = (exchange.POLICY_BATCH, exchange.ANSWER_BATCH, exchange.CSV_PIECE)
    for session in (sid, make_session(client)["id"]):
        whole = client.get(f"/api/sessions/{session}/export").content
        # Exactly what the document's model writes: every field, in its order.
        assert whole == ExportDoc.model_validate(json.loads(whole)).model_dump_json().encode()
        csv_whole = client.get(f"/api/sessions/{session}/export?format=csv").text
        for policies, answers, piece in ((1, 1, 1), (3, 2, 200), batches):
            monkeypatch.setattr(exchange, "POLICY_BATCH", policies)
            monkeypatch.setattr(exchange, "ANSWER_BATCH", answers)
            monkeypatch.setattr(exchange, "CSV_PIECE", piece)
            assert client.get(f"/api/sessions/{session}/export").content == whole
            assert client.get(f"/api/sessions/{session}/export?format=csv").text == csv_whole
    doc = json.loads(whole)
    assert doc["answers"] == [] and len(doc["queries"]) == 1 and len(doc["policies"]) >= 1


def test_an_export_is_not_held_to_the_import_s_limits(client, monkeypatch):
    # A cohort's long proposals, or a long log, put a session beyond what one import
    # re-runs: its export is whole all the same (it was a 500).
    sid = played(client, cohort={"size": 4})
    for limit in ("MAX_IMPORT_ANSWERS", "MAX_IMPORT_POLICIES", "MAX_IMPORT_RANKED",
                  "MAX_IMPORT_SIMULATION_NS"):
        monkeypatch.setattr(exchange, limit, 1)
    response = client.get(f"/api/sessions/{sid}/export")
    assert response.status_code == 200
    assert len(response.json()["answers"]) == 5
    assert client.get(f"/api/sessions/{sid}/export?format=csv").status_code == 200
    refused = client.post("/api/sessions/import", content=response.content,
                          headers={"content-type": "application/json"})
    assert refused.status_code == 413 and "at most 1" in refused.json()["detail"]


def test_export_import_replay_round_trip(client):
    sid = played(client)
    doc = client.get(f"/api/sessions/{sid}/export").json()
    response = client.post("/api/sessions/import", json=doc)
    assert response.status_code == 201, response.text
    copy = response.json()
    assert copy["id"] != sid and copy["name"] == doc["session"]["name"] + " (copy)"
    assert response.headers["Location"] == f"/api/v1/sessions/{copy['id']}"
    assert client.get(f"/api/sessions/{copy['id']}/replay").json() == \
        {"identical": True, "n_answers": 5, "divergence": None}
    original, rebuilt = (client.get(f"/api/sessions/{s}/history").json()["entries"]
                         for s in (sid, copy["id"]))
    assert [{k: e[k] for k in ("ranking", "source", "answered_at", "sigma", "alpha", "best")}
            for e in original] == \
        [{k: e[k] for k in ("ranking", "source", "answered_at", "sigma", "alpha", "best")}
         for e in rebuilt]
    assert client.get(f"/api/sessions/{copy['id']}/query").json()["policies"] == \
        client.get(f"/api/sessions/{sid}/query").json()["policies"]


def test_a_long_session_of_the_longest_search_imports_whole(client):
    # New one-patient ppl-ei sessions simulate 35,200 offspring a proposal: the re-run of
    # 45 answers is priced beyond a request's 5 s, so the import is a job (202), which
    # re-runs every proposal and refuses one that differs.
    sid = client.post("/api/sessions", json={"name": "long search"}).json()["id"]
    config = LearnerConfig.from_dict(client.get(f"/api/sessions/{sid}").json()["config"])
    assert bounds.max_proposals(config) < 46
    while client.get(f"/api/sessions/{sid}").json()["n_answers"] < 45:
        left = 45 - client.get(f"/api/sessions/{sid}").json()["n_answers"]
        assert client.post(f"/api/sessions/{sid}/auto", json={"n": left}).status_code == 200
    doc = client.get(f"/api/sessions/{sid}/export").json()
    assert doc["session"]["config"]["rounds"] == 3200 and len(doc["answers"]) == 45
    response = client.post("/api/sessions/import", json=doc)
    assert response.status_code == 202, response.text
    copy = finished(client, response)
    assert client.get(f"/api/sessions/{copy['id']}").json()["n_answers"] == 45


def test_import_into_another_server(tmp_path, client):
    doc = client.get(f"/api/sessions/{played(client)}/export").json()
    with make_client(tmp_path / "other") as other:
        assert other.post("/api/sessions/import", json=doc).status_code == 201
        assert len(other.get("/api/sessions").json()) == 1


def tampered_params(doc):
    doc["policies"][3]["params"][5] += 1e-12
    return "at query 2: treatment 3 differs from what the session's answers lead to"


def tampered_answer(doc):
    doc["answers"][1]["ranking"] = doc["answers"][1]["ranking"][:-1]
    return "at query 1"


def tampered_auto(doc):
    doc["answers"][3]["ranking"] = doc["answers"][3]["ranking"][::-1]
    return "emulated expert"


def tampered_seed(doc):
    doc["session"]["seed"] += 1
    return "at query 0"


def tampered_query(doc):
    doc["queries"][2]["policies"] = doc["queries"][2]["policies"][::-1]
    return "at query 2: it showed other treatments than the session's answers lead to"


def tampered_version(doc):
    doc["version"] = 2
    return "version"


def tampered_config(doc):
    doc["session"]["config"]["rounds"] = -1
    return "rounds"


def tampered_expert(doc):
    doc["answers"][3]["expert"] = {"kind": "mistake", "epsilon": 7}
    return "answers[3].expert noise: epsilon"


def tampered_budget(doc):
    doc["session"]["config"]["rounds"] = 10_000
    return "session.config.rounds must be an integer in [1, 4000], got 10000"


def tampered_total_budget(doc):
    doc["session"]["config"].update(rounds=4000, offspring=11)
    return "session.config.rounds × offspring is 44000; the limit is 40000"


def _next_float(value):
    return math.nextafter(value, math.inf)


def tampered_sigma(doc):
    doc["answers"][2]["sigma"] = _next_float(doc["answers"][2]["sigma"])
    return "at query 2: sigma after the answer"


def tampered_recommendation(doc):
    answer = doc["answers"][3]
    if answer["confidence"] is not None:  # recommend="evidence": its probability's last bit
        answer["confidence"] = _next_float(answer["confidence"])
        return "at query 3: confidence after the answer"
    answer["recommended"] = (answer["recommended"] + 1) % len(doc["policies"])
    return "at query 3: recommended after the answer"


def tampered_utility(doc):
    weights = doc["answers"][3]["utility"]
    k = next(i for i, w in enumerate(weights) if w != 0.0)
    weights[k] = _next_float(weights[k])
    return f"at query 3: J_t's weight {k} after the answer"


def tampered_survival(doc):
    survival = doc["policies"][2]["trajectory"]["survival"]
    survival[5] = _next_float(survival[5])
    return "the treatment of policy 2: survival at month 5"


def dropped_query(doc):
    doc["queries"].pop()
    return "needs 6 queries"


@pytest.mark.parametrize("tamper", [tampered_params, tampered_answer, tampered_auto,
                                    tampered_seed, tampered_query, tampered_version,
                                    tampered_config, tampered_expert, tampered_budget,
                                    tampered_total_budget, tampered_sigma,
                                    tampered_recommendation, tampered_utility,
                                    tampered_survival, dropped_query])
def test_import_refuses_an_export_that_does_not_reproduce(client, tamper):
    doc = client.get(f"/api/sessions/{played(client)}/export").json()
    names = tamper(doc)
    response = client.post("/api/sessions/import", json=doc)
    assert response.status_code == 422, response.text
    assert names in response.json()["detail"]
    assert len(client.get("/api/sessions").json()) == 1


def test_import_has_its_own_body_limit(tmp_path):
    with make_client(tmp_path, max_import_bytes=10_000) as small:
        doc = small.get(f"/api/sessions/{played(small)}/export").content
        assert len(doc) > 10_000
        response = small.post("/api/sessions/import", content=doc,
                              headers={"content-type": "application/json"})
        assert response.status_code == 413 and "10000" in response.json()["detail"]


def test_replay_finds_the_first_divergence(tmp_path, client):
    sid = played(client)
    assert client.get(f"/api/sessions/{sid}/replay").json()["identical"]
    before = state_of(client, sid)
    # Corrupt one stored policy behind the service's back.
    with sqlite3.connect(tmp_path / "test.sqlite") as db:
        (params,) = db.execute("SELECT params FROM policies WHERE session_id = ? AND pid = 4",
                               (sid,)).fetchone()
        params = json.loads(params)
        params[0] = -params[0]
        db.execute("UPDATE policies SET params = ? WHERE session_id = ? AND pid = 4",
                   (json.dumps(params), sid))
    replay = client.get(f"/api/sessions/{sid}/replay").json()
    first_shown = next(e["seq"] for e in before["/history"]["entries"]
                       if 4 in [p["id"] for p in e["shown"]])
    assert replay["identical"] is False
    assert replay["divergence"]["seq"] == first_shown
    assert replay["divergence"]["what"] == "parameters of policy 4"
    assert replay["divergence"]["expected"] == params


@pytest.mark.parametrize("column, changed, what", [
    ("score", lambda score: score + 2.0 ** -40, "the score of policy 2"),
    ("trajectory", lambda t: {**t, "tumor": [t["tumor"][0], t["tumor"][1] * (1 + 2 ** -52)]
                                            + t["tumor"][2:]},
     "the treatment of policy 2: tumor at month 1"),
])
def test_replay_compares_every_stored_treatment_and_score(tmp_path, client, column, changed,
                                                          what):
    # The parameters still reproduce; a last bit of what the session stored of a
    # treatment does not, and the server's replay says where, as the verifier does.
    sid = played(client)
    with sqlite3.connect(tmp_path / "test.sqlite") as db:
        (value,) = db.execute(f"SELECT {column} FROM policies WHERE session_id = ? AND pid = 2",
                              (sid,)).fetchone()
        value = changed(json.loads(value) if column == "trajectory" else value)
        db.execute(f"UPDATE policies SET {column} = ? WHERE session_id = ? AND pid = 2",
                   (json.dumps(value) if column == "trajectory" else value, sid))
    replay = client.post(f"/api/sessions/{sid}/replay").json()
    assert replay["identical"] is False
    assert replay["divergence"]["what"] == what
    assert replay["divergence"]["expected"] != replay["divergence"]["got"]


def test_an_export_records_what_its_bits_depend_on_and_a_refusal_names_a_difference(client):
    # numpy's tanh gives other last bits on other vector instructions: a file that does
    # not reproduce says where it was recorded, if that is not where it is imported.
    doc = client.get(f"/api/sessions/{played(client)}/export").json()
    here = doc["numerics"]
    assert here["numpy"] == np.__version__
    assert isinstance(here["vector_instructions"], list)
    tampered_params(doc)
    same = client.post("/api/sessions/import", json=doc).json()["detail"]
    assert "treatment 3 differs" in same and "It was recorded on" not in same
    doc["numerics"] = {"numpy": "1.26.4", "vector_instructions": ["AVX512_SKX"]}
    other = client.post("/api/sessions/import", json=doc).json()["detail"]
    assert "It was recorded on numpy 1.26.4 with AVX512_SKX; this server runs numpy " \
           f"{np.__version__}" in other
    # A file from before the record (or without it) imports as before.
    fine = client.get(f"/api/sessions/{played(client)}/export").json()
    del fine["numerics"]
    assert client.post("/api/sessions/import", json=fine).status_code == 201
