"""A panel on one session: its owner adds experts (who answer) and observers (who read);
each answer records who gave it, in the history and the export, and an import keeps it;
a non-member, and a member once removed, finds no session (404)."""

import pytest

from factories import make_session, oracle_ranking, other_user, worst_first

V1 = "/api/v1"


@pytest.fixture
def panel(client):
    """A session of the client's user with two experts and an observer, and a stranger."""
    heads = {name: other_user(client, name) for name in ("ada", "ben", "cy", "dee")}
    sid = make_session(client)["id"]
    for name, role in (("ada", "expert"), ("ben", "expert"), ("cy", "observer")):
        response = client.post(f"{V1}/sessions/{sid}/members",
                               json={"username": name, "role": role})
        assert response.status_code == 201, response.text
        assert response.json()["username"] == name and response.json()["role"] == role
        assert response.headers["location"] == f"{V1}/sessions/{sid}/members/{name}"
    return sid, heads


def answer(client, sid, headers, rank=oracle_ranking):
    query = client.get(f"{V1}/sessions/{sid}/query", headers=headers).json()
    return client.post(f"{V1}/sessions/{sid}/answers", headers=headers,
                       json={"query_id": query["id"], "ranking": rank(query)})


def test_the_members_list_is_the_owner_then_the_members_for_everyone_on_it(client, panel):
    sid, heads = panel
    for headers, role in ((None, "owner"), (heads["ada"], "expert"),
                          (heads["cy"], "observer")):
        listed = client.get(f"{V1}/sessions/{sid}/members", headers=headers)
        assert listed.status_code == 200, listed.text
        assert listed.json()["role"] == role
        assert [(m["username"], m["role"]) for m in listed.json()["members"]] == \
            [("tester", "owner"), ("ada", "expert"), ("ben", "expert"), ("cy", "observer")]
    assert client.get(f"/api/sessions/{sid}/members").status_code == 200  # the alias too


def test_members_see_the_session_in_their_lists_and_pages_stay_right(client, panel):
    sid, heads = panel
    # Sessions of ada's own after the one she is on, and another she observes: the
    # pages go through them all, newest first.
    mine = [client.post(f"{V1}/sessions", headers=heads["ada"],
                        json={"name": f"ada {k}", "seed": k,
                              "settings": {"rounds": 3, "offspring": 5}}).json()["id"]
            for k in range(3)]
    later = make_session(client, name="later")["id"]
    client.post(f"{V1}/sessions/{later}/members", json={"username": "ada", "role": "observer"})
    seen, url = [], f"{V1}/sessions?limit=2"
    while url:
        page = client.get(url, headers=heads["ada"]).json()
        seen += [s["id"] for s in page["items"]]
        url = page["next"]
    assert seen == [later, *reversed(mine), sid]
    for name in ("ben", "cy"):
        assert [s["id"] for s in client.get(f"{V1}/sessions",
                                            headers=heads[name]).json()["items"]] == [sid]
    assert client.get(f"{V1}/sessions", headers=heads["dee"]).json()["items"] == []
    assert client.get(f"{V1}/sessions/{sid}", headers=heads["cy"]).json()["id"] == sid


def session_routes(client):
    """(method, path) of every route of one session under /api/v1, as the schema lists
    them."""
    for path, operations in client.app.openapi()["paths"].items():
        if path.startswith(V1 + "/sessions/{session_id}"):
            for method in sorted(operations):
                yield method.upper(), path


BODIES = {"/answers": {"query_id": 0, "ranking": [[0], [1]]}, "/undo": {"query_id": 0},
          "/auto": {"n": 1}, "/members": {"username": "ada", "role": "expert"}}


def request(client, method, path, sid, headers):
    url = (path.replace("{session_id}", sid).replace("{pid}", "0")
           .replace("{username}", "ada"))
    body = next((b for end, b in BODIES.items() if path.endswith(end)), None)
    return client.request(method, url, headers=headers,
                          json=body if method == "POST" else None)


def test_a_non_member_finds_no_session_on_any_route(client, panel):
    sid, heads = panel
    routes = list(session_routes(client))
    assert len(routes) >= 15 and ("POST", V1 + "/sessions/{session_id}/members") in routes
    before = client.get(f"{V1}/sessions/{sid}/export").json()
    for method, path in routes:
        response = request(client, method, path, sid, heads["dee"])
        assert response.status_code == 404, (method, path, response.text)
        assert response.json()["type"] == "urn:prefpolicy:problem:not-found"
    after = client.get(f"{V1}/sessions/{sid}/export").json()
    assert after["answers"] == before["answers"]


def test_an_observer_reads_everything_and_changes_nothing(client, panel):
    sid, heads = panel
    cy = heads["cy"]
    assert answer(client, sid, None).status_code == 200
    before = client.get(f"{V1}/sessions/{sid}/export").json()
    for read in ("", "/query", "/history", "/policies/0", "/policies/0/export", "/best",
                 "/utility", "/export", "/export?format=csv", "/members"):
        response = client.get(f"{V1}/sessions/{sid}{read}", headers=cy)
        assert response.status_code == 200, (read, response.text)
    refused = answer(client, sid, cy)
    assert refused.status_code == 403
    assert refused.headers["content-type"] == "application/problem+json"
    assert refused.json()["type"] == "urn:prefpolicy:problem:not-an-expert"
    assert "observer" in refused.json()["detail"] and refused.json()["role"] == "observer"
    last = client.get(f"{V1}/sessions/{sid}/query").json()["last_query_id"]
    for method, path, body, kind in (
            ("POST", "/undo", {"query_id": last}, "not-an-expert"),
            ("POST", "/auto", {"n": 2}, "not-an-expert"),
            ("POST", "/replay", None, "not-the-owner"), ("GET", "/replay", None, "not-the-owner"),
            ("POST", "/members", {"username": "cy", "role": "expert"}, "not-the-owner"),
            ("DELETE", "/members/ada", None, "not-the-owner"),
            ("DELETE", "", None, "not-the-owner")):
        response = client.request(method, f"{V1}/sessions/{sid}{path}", headers=cy, json=body)
        assert response.status_code == 403, (method, path, response.text)
        assert response.json()["type"] == f"urn:prefpolicy:problem:{kind}"
    assert client.get(f"{V1}/sessions/{sid}/export").json()["answers"] == before["answers"]
    members = client.get(f"{V1}/sessions/{sid}/members").json()["members"]
    assert [m["role"] for m in members] == ["owner", "expert", "expert", "observer"]


def test_experts_answer_and_each_answer_records_who_gave_it(client, panel):
    sid, heads = panel
    assert answer(client, sid, heads["ada"]).status_code == 200
    assert answer(client, sid, heads["ben"], worst_first).status_code == 200
    assert answer(client, sid, None).status_code == 200
    auto = client.post(f"{V1}/sessions/{sid}/auto", headers=heads["ben"], json={"n": 1})
    assert auto.status_code == 200, auto.text
    names = ["ada", "ben", "tester", "ben"]
    history = client.get(f"{V1}/sessions/{sid}/history", headers=heads["cy"]).json()
    assert [e["answered_by"] for e in history["entries"]] == names
    assert [e["source"] for e in history["entries"]] == ["human"] * 3 + ["auto"]
    export = client.get(f"{V1}/sessions/{sid}/export", headers=heads["ada"]).json()
    assert export["version"] == 1
    assert [a["answered_by"] for a in export["answers"]] == names
    # Only the owner replays; the learner was told who answered, and replays the same.
    assert client.get(f"{V1}/sessions/{sid}/replay").json()["identical"] is True
    # An expert may not re-answer another's query as its own, nor undo it.
    last = client.get(f"{V1}/sessions/{sid}/query").json()["last_query_id"]
    undo = client.post(f"{V1}/sessions/{sid}/undo", headers=heads["ada"],
                       json={"query_id": last})
    assert undo.status_code == 403 and undo.json()["answered_by"] == "ben"
    assert undo.json()["type"] == "urn:prefpolicy:problem:not-your-answer"
    assert client.post(f"{V1}/sessions/{sid}/undo", headers=heads["ben"],
                       json={"query_id": last}).status_code == 200
    assert client.get(f"{V1}/sessions/{sid}/query").json()["n_answers"] == 3
    # An expert is not the owner: it neither deletes nor changes the panel.
    assert client.delete(f"{V1}/sessions/{sid}", headers=heads["ada"]).status_code == 403
    assert client.delete(f"{V1}/sessions/{sid}/members/ben",
                         headers=heads["ada"]).status_code == 403


def test_an_answer_sent_again_by_another_account_is_not_taken_for_its_own(client, panel):
    sid, heads = panel
    query = client.get(f"{V1}/sessions/{sid}/query").json()
    body = {"query_id": query["id"], "ranking": oracle_ranking(query)}
    first = client.post(f"{V1}/sessions/{sid}/answers", headers=heads["ada"], json=body)
    assert first.status_code == 200
    again = client.post(f"{V1}/sessions/{sid}/answers", headers=heads["ada"], json=body)
    assert again.json() == first.json()
    other = client.post(f"{V1}/sessions/{sid}/answers", headers=heads["ben"], json=body)
    assert other.status_code == 409 and "by ada" in other.json()["detail"]
    assert other.json()["type"] == "urn:prefpolicy:problem:answer-differs"


def test_an_export_imports_with_the_names_of_who_answered(client, panel):
    sid, heads = panel
    for who in ("ada", "ben"):
        assert answer(client, sid, heads[who]).status_code == 200
    assert answer(client, sid, None).status_code == 200
    export = client.get(f"{V1}/sessions/{sid}/export").json()
    # Imported by an account of its own: the names stay as in the file, accounts or not.
    export["answers"][1]["answered_by"] = "someone elsewhere"
    imported = client.post(f"{V1}/sessions/import", json=export, headers=heads["dee"])
    assert imported.status_code == 201, imported.text
    copy = imported.json()["id"]
    names = ["ada", "someone elsewhere", "tester"]
    history = client.get(f"{V1}/sessions/{copy}/history", headers=heads["dee"]).json()
    assert [e["answered_by"] for e in history["entries"]] == names
    again = client.get(f"{V1}/sessions/{copy}/export", headers=heads["dee"]).json()
    assert [a["answered_by"] for a in again["answers"]] == names
    assert client.get(f"{V1}/sessions/{copy}/replay", headers=heads["dee"]).json()["identical"]
    # An export from before the names: its answers are the importing account's.
    for entry in export["answers"]:
        del entry["answered_by"]
    older = client.post(f"{V1}/sessions/import", json=export, headers=heads["dee"]).json()
    history = client.get(f"{V1}/sessions/{older['id']}/history", headers=heads["dee"]).json()
    assert [e["answered_by"] for e in history["entries"]] == ["dee"] * 3


def test_adding_again_changing_a_role_and_the_refusals(client, panel):
    sid, heads = panel
    members = f"{V1}/sessions/{sid}/members"
    again = client.post(members, json={"username": "ada", "role": "expert"})
    assert again.status_code == 200 and again.json()["role"] == "expert"
    changed = client.post(members, json={"username": "cy", "role": "expert"})
    assert changed.status_code == 200 and changed.json()["role"] == "expert"
    assert answer(client, sid, heads["cy"]).status_code == 200  # now an expert
    unknown = client.post(members, json={"username": "nobody", "role": "expert"})
    assert unknown.status_code == 422 and "'nobody'" in unknown.json()["detail"]
    assert unknown.json()["type"] == "urn:prefpolicy:problem:unknown-user"
    owner = client.post(members, json={"username": "tester", "role": "observer"})
    assert owner.status_code == 409
    assert owner.json()["type"] == "urn:prefpolicy:problem:member-is-owner"
    assert client.delete(f"{members}/tester").status_code == 409
    bad = client.post(members, json={"username": "dee", "role": "owner"})
    assert bad.status_code == 422
    assert client.delete(f"{members}/dee").status_code == 404
    assert client.delete(f"{members}/nobody").status_code == 404


def test_removed_members_lose_access_and_their_answers_stay(client, panel):
    sid, heads = panel
    assert answer(client, sid, heads["ada"]).status_code == 200
    for name in ("ada", "cy"):
        assert client.delete(f"{V1}/sessions/{sid}/members/{name}").status_code == 204
        for path in ("", "/query", "/history", "/members"):
            assert client.get(f"{V1}/sessions/{sid}{path}",
                              headers=heads[name]).status_code == 404
        assert client.post(f"{V1}/sessions/{sid}/answers", headers=heads[name],
                           json={"query_id": 1, "ranking": [[0], [1]]}).status_code == 404
        assert client.get(f"{V1}/sessions", headers=heads[name]).json()["items"] == []
    history = client.get(f"{V1}/sessions/{sid}/history").json()
    assert [e["answered_by"] for e in history["entries"]] == ["ada"]
    assert [m["username"] for m in
            client.get(f"{V1}/sessions/{sid}/members").json()["members"]] == ["tester", "ben"]
    # The owner deletes the session, and its panel with it.
    assert client.delete(f"{V1}/sessions/{sid}").status_code == 204
    assert client.get(f"{V1}/sessions/{sid}", headers=heads["ben"]).status_code == 404


def test_a_panel_weighed_by_estimated_reliability_replays_and_imports(client):
    """With reliability="estimated" who gave which answers counts: the replay and the
    import, told every account's name (the owner's too), give the same numbers."""
    heads = {name: other_user(client, name) for name in ("ada", "ben")}
    sid = make_session(client, settings={"rounds": 3, "offspring": 5,
                                         "reliability": "estimated"})["id"]
    for name in heads:
        client.post(f"{V1}/sessions/{sid}/members", json={"username": name, "role": "expert"})
    for headers, rank in ((heads["ada"], oracle_ranking), (None, worst_first),
                          (heads["ben"], worst_first), (heads["ada"], oracle_ranking),
                          (None, oracle_ranking)):
        assert answer(client, sid, headers, rank).status_code == 200
    assert client.get(f"{V1}/sessions/{sid}/replay").json()["identical"] is True
    export = client.get(f"{V1}/sessions/{sid}/export").json()
    assert export["session"]["config"]["reliability"] == "estimated"
    imported = client.post(f"{V1}/sessions/import", json=export, headers=heads["ben"])
    assert imported.status_code == 201, imported.text


def test_the_panel_says_who_agrees_and_flags_who_runs_against_it(client):
    """Two experts who answer as the oracle and one who answers the other way round:
    every member reads the panel; the one against it is flagged, with the evidence."""
    heads = {name: other_user(client, name) for name in ("ada", "ben", "cy", "dee")}
    sid = make_session(client, method="ppl-ei", query_mode="pair",
                       settings={"rounds": 3, "offspring": 5, "recommend": "evidence",
                                 "reliability": "estimated"})["id"]
    for name, role in (("ada", "expert"), ("ben", "expert"), ("cy", "observer")):
        client.post(f"{V1}/sessions/{sid}/members", json={"username": name, "role": role})
    for k in range(15):
        who, rank = [(None, oracle_ranking), (heads["ada"], oracle_ranking),
                     (heads["ben"], worst_first)][k % 3]
        assert answer(client, sid, who, rank).status_code == 200
    response = client.get(f"{V1}/sessions/{sid}/panel", headers=heads["cy"])
    assert response.status_code == 200, response.text
    panel = response.json()
    assert panel["reliability"] == "estimated" and panel["reason"] is None
    assert panel["n_answers"] == 15
    by = {m["username"]: m for m in panel["members"]}
    assert list(by) == ["tester", "ada", "ben", "cy"]
    assert [by[n]["answers"] for n in by] == [5, 5, 5, 0]
    assert by["ben"]["flagged"] and by["ben"]["agreement"] < 0.5
    assert by["ben"]["contradicted"] >= 3
    assert not by["ada"]["flagged"] and by["ada"]["agreement"] > 0.5
    assert by["ben"]["mistake_rate"] > by["ada"]["mistake_rate"]
    low, high = by["ben"]["mistake_interval"]
    assert 0 <= low < high <= 1
    assert by["cy"]["mistake_rate"] is None and not by["cy"]["flagged"]
    assert 0 < panel["probability"] <= 1
    assert client.get(f"{V1}/sessions/{sid}/panel", headers=heads["dee"]).status_code == 404
    # The same panel for the owner, and through the alias.
    assert client.get(f"/api/sessions/{sid}/panel").json() == panel


def test_a_session_that_weighs_no_answer_by_who_gave_it_says_why(client):
    ada = other_user(client, "ada")
    sid = make_session(client, method="ppl")["id"]  # the recommendation: the winner
    client.post(f"{V1}/sessions/{sid}/members", json={"username": "ada", "role": "expert"})
    assert answer(client, sid, ada).status_code == 200
    panel = client.get(f"{V1}/sessions/{sid}/panel").json()
    assert panel["reliability"] is None and "recommend=evidence" in panel["reason"]
    assert [(m["username"], m["answers"]) for m in panel["members"]] == [
        ("tester", 0), ("ada", 1)]
    assert panel["alpha"] is None and panel["splits"] == [] and panel["probability"] is None


def test_each_experts_estimated_rate_goes_with_every_answer_into_the_record(client):
    """The history and the export carry each expert's estimated rate of mistakes after
    every answer, by account name; a replay and an import compare them, and a file that
    says other rates is refused, naming whose."""
    heads = {name: other_user(client, name) for name in ("ada", "ben")}
    sid = make_session(client, settings={"rounds": 3, "offspring": 5,
                                         "reliability": "estimated"})["id"]
    for name in heads:
        client.post(f"{V1}/sessions/{sid}/members", json={"username": name, "role": "expert"})
    for headers, rank in ((None, oracle_ranking), (heads["ada"], oracle_ranking),
                          (heads["ben"], worst_first), (heads["ada"], oracle_ranking),
                          (heads["ben"], worst_first)):
        assert answer(client, sid, headers, rank).status_code == 200
    history = client.get(f"{V1}/sessions/{sid}/history").json()["entries"]
    assert [[r["expert"] for r in e["reliability"]] for e in history] == [
        ["tester"], ["tester", "ada"], ["tester", "ada", "ben"], ["tester", "ada", "ben"],
        ["tester", "ada", "ben"]]
    last = {r["expert"]: r["mistake_rate"] for r in history[-1]["reliability"]}
    assert last["ben"] > last["ada"]
    export = client.get(f"{V1}/sessions/{sid}/export").json()
    assert [a["reliability"] for a in export["answers"]] == [e["reliability"] for e in history]
    assert client.get(f"{V1}/sessions/{sid}/replay").json()["identical"] is True
    assert client.post(f"{V1}/sessions/import", json=export).status_code == 201
    export["answers"][-1]["reliability"][2]["mistake_rate"] = 0.01
    refused = client.post(f"{V1}/sessions/import", json=export)
    assert refused.status_code == 422, refused.text
    assert "ben's estimated rate of mistakes after the answer" in refused.text
    # A session that estimates none records none.
    plain = make_session(client)["id"]
    assert answer(client, plain, None).status_code == 200
    assert client.get(f"{V1}/sessions/{plain}/history").json()["entries"][0]["reliability"] \
        is None
    assert client.get(f"{V1}/sessions/{plain}/export").json()["answers"][0]["reliability"] is None
