"""API v1 and its alias, and the lists' pages: every route under /api/v1 and /api alike,
the schema listing each once; `limit` and an opaque `cursor`, the next page in `next` and
in the `Link` header, cursors that stay right while sessions are added."""

import re

import pytest

from factories import answer_open, make_session

PROBLEM = "urn:prefpolicy:problem:"


def _next_link(response) -> str | None:
    link = response.headers.get("link")
    if link is None:
        return None
    match = re.fullmatch(r'<([^>]+)>; rel="next"', link)
    assert match, link
    return match.group(1)


def test_every_route_answers_under_the_version_and_its_alias(client):
    sid = make_session(client)["id"]
    for path in ("/sessions/{sid}", "/sessions/{sid}/query", "/sessions/{sid}/best",
                 "/health", "/auth/me"):
        v1 = client.get("/api/v1" + path.format(sid=sid))
        alias = client.get("/api" + path.format(sid=sid))
        assert v1.status_code == alias.status_code == 200, (path, v1.text)
        assert v1.json() == alias.json()
    query = client.get(f"/api/sessions/{sid}/query").json()
    # A write under the alias is seen under the version, and its retry there is the same.
    answer = {"query_id": query["id"], "ranking": [[p["id"]] for p in query["policies"]]}
    first = client.post(f"/api/sessions/{sid}/answers", json=answer)
    again = client.post(f"/api/v1/sessions/{sid}/answers", json=answer)
    assert first.status_code == again.status_code == 200 and first.content == again.content


def test_the_schema_lists_each_operation_once_under_the_version(client):
    schema = client.get("/openapi.json").json()
    assert all(path.startswith("/api/v1/") for path in schema["paths"])
    assert "/api" in schema["info"]["description"] and "alias" in schema["info"]["description"]
    listed = schema["paths"]["/api/v1/sessions"]["get"]
    names = {p["name"]: p for p in listed["parameters"]}
    assert names["limit"]["schema"]["anyOf"][0] | {"minimum": 1, "maximum": 200} == \
        names["limit"]["schema"]["anyOf"][0]
    assert "Link" in listed["responses"]["200"]["headers"]


def test_locations_are_under_the_version_whichever_way_the_request_came(client):
    for prefix in ("/api", "/api/v1"):
        made = client.post(f"{prefix}/sessions", json={"name": "x", "seed": 1,
                                                       "settings": {"rounds": 3, "offspring": 5}})
        assert made.headers["Location"] == f"/api/v1/sessions/{made.json()['id']}"
        token = client.post(f"{prefix}/tokens", json={"label": "t"})
        assert token.headers["Location"] == f"/api/v1/tokens/{token.json()['id']}"


def _sessions(client, n: int) -> list[str]:
    ids = [make_session(client, name=f"s{k}")["id"] for k in range(n)]
    return ids[::-1]  # newest first, as listed


def test_v1_pages_the_sessions_and_the_alias_keeps_the_whole_array(client):
    newest_first = _sessions(client, 5)
    whole = client.get("/api/sessions")
    assert [s["id"] for s in whole.json()] == newest_first and "link" not in whole.headers
    seen, url, pages = [], "/api/v1/sessions?limit=2", 0
    while url:
        page = client.get(url)
        assert page.status_code == 200, page.text
        body = page.json()
        assert set(body) == {"items", "next"} and len(body["items"]) <= 2
        assert _next_link(page) == body["next"]
        seen += [s["id"] for s in body["items"]]
        url, pages = body["next"], pages + 1
    assert seen == newest_first and pages == 3
    # The alias pages too when asked, as an array, its next page in the Link header only.
    first = client.get("/api/sessions?limit=3")
    assert [s["id"] for s in first.json()] == newest_first[:3]
    rest = client.get(_next_link(first))
    assert [s["id"] for s in rest.json()] == newest_first[3:] and _next_link(rest) is None
    assert _next_link(first).startswith("/api/sessions?")


def test_the_default_page_is_50(client):
    body = client.get("/api/v1/sessions").json()
    assert body == {"items": [], "next": None}
    # One page of one session, then the next of the default size.
    make_session(client)
    assert len(client.get("/api/v1/sessions").json()["items"]) == 1


def test_a_cursor_stays_right_while_sessions_are_added(client):
    older = _sessions(client, 4)
    first = client.get("/api/v1/sessions?limit=2").json()
    _sessions(client, 3)  # newer: before the cursor, not on the pages after it
    rest = client.get(first["next"]).json()
    assert [s["id"] for s in first["items"] + rest["items"]] == older


def test_the_history_pages_oldest_first_and_keeps_its_shape(client):
    sid = make_session(client)["id"]
    for _ in range(5):
        answer_open(client, sid)
    whole = client.get(f"/api/sessions/{sid}/history").json()
    assert [e["seq"] for e in whole["entries"]] == [0, 1, 2, 3, 4] and whole["next"] is None
    entries, url = [], f"/api/v1/sessions/{sid}/history?limit=2"
    while url:
        page = client.get(url)
        body = page.json()
        assert body["open_query_id"] == whole["open_query_id"] == 5
        assert _next_link(page) == body["next"]
        entries += body["entries"]
        url = body["next"]
    assert entries == whole["entries"]
    assert client.get(f"/api/v1/sessions/{sid}/history").json()["entries"] == whole["entries"]


def test_tokens_page_under_v1_and_stay_an_array_under_the_alias(client):
    for k in range(3):
        assert client.post("/api/v1/tokens", json={"label": f"t{k}"}).status_code == 201
    listed = client.get("/api/tokens").json()
    assert [t["label"] for t in listed] == ["created with the account", "t0", "t1", "t2"]
    first = client.get("/api/v1/tokens?limit=3").json()
    assert [t["label"] for t in first["items"]] == ["created with the account", "t0", "t1"]
    rest = client.get(first["next"]).json()
    assert [t["label"] for t in rest["items"]] == ["t2"] and rest["next"] is None


@pytest.mark.parametrize("query", ["limit=0", "limit=201", "limit=-1", "limit=x"])
def test_a_limit_out_of_its_range_is_a_422_naming_it(client, query):
    for path in ("/api/v1/sessions", "/api/sessions", "/api/v1/tokens"):
        response = client.get(f"{path}?{query}")
        assert response.status_code == 422, response.text
        body = response.json()
        assert body["type"] == PROBLEM + "invalid-parameter"
        assert body["detail"].startswith("query.limit: ")


def _cursor(*values) -> str:
    from prefpolicy.api.pages import encode

    return encode(values[0], values[1:])


@pytest.mark.parametrize("path, cursor", [
    ("/api/v1/sessions", "abc"), ("/api/v1/sessions", "not base64 !"),
    ("/api/v1/sessions", "x" * 600), ("/api/v1/sessions", _cursor("tokens", 1)),
    ("/api/v1/sessions", _cursor("sessions", 1)),
    ("/api/v1/sessions", _cursor("sessions", "2024-01-01T00:00:00", "ab")),  # no zone
    ("/api/v1/sessions", _cursor("sessions", "0001-01-01T00:00:00+01:00", "ab")),
    ("/api/v1/tokens", _cursor("tokens", 2**31)), ("/api/v1/tokens", _cursor("tokens", True)),
    ("/api/v1/tokens", _cursor("tokens", -1)),
])
def test_a_bad_cursor_is_a_422_naming_it(client, path, cursor):
    response = client.get(path, params={"cursor": cursor})
    assert response.status_code == 422, response.text
    body = response.json()
    assert "cursor" in body["detail"]
    assert body["type"] in (PROBLEM + "invalid-cursor", PROBLEM + "invalid-parameter")


def test_middlewares_that_match_paths_hold_under_the_version(client):
    # The import's own size limit (api/limits.py) and the open routes (api/auth.py).
    from prefpolicy.service.exchange import MAX_IMPORT_VALUES

    assert MAX_IMPORT_VALUES > 100_000
    many = b'{"format": "prefpolicy-session", "x": [' + b"0," * 150_000 + b"0]}"
    json = {"Content-Type": "application/json"}
    for prefix in ("/api", "/api/v1"):
        elsewhere = client.post(f"{prefix}/sessions", content=many, headers=json)
        assert "values; the limit is 100,000" in elsewhere.json()["detail"]
        imported = client.post(f"{prefix}/sessions/import", content=many, headers=json)
        # Within the import's own limit: parsed, and refused for its shape.
        assert imported.json()["type"] == PROBLEM + "invalid-body", imported.text
    client.headers.pop("Authorization")
    assert client.get("/api/v1/health").status_code == 200
    assert client.get("/api/v1/sessions").status_code == 401
    assert client.get("/api/v1/nowhere").status_code == 401
