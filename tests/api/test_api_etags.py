"""ETags and 304: what a polling script is sent again only when it changed."""

from factories import answer_open, make_session


def test_an_unchanged_query_is_a_304_and_a_changed_one_a_new_etag(client):
    sid = make_session(client)["id"]
    first = client.get(f"/api/sessions/{sid}/query")
    tag = first.headers["ETag"]
    assert tag.startswith('"') and tag.endswith('"')
    assert client.get(f"/api/sessions/{sid}/query").headers["ETag"] == tag  # the same body
    again = client.get(f"/api/sessions/{sid}/query", headers={"If-None-Match": tag})
    assert again.status_code == 304 and again.content == b"" and again.headers["ETag"] == tag
    # A weak form of the tag, or one of several, matches too (RFC 9110's weak comparison).
    listed = client.get(f"/api/sessions/{sid}/query",
                        headers={"If-None-Match": f'"other", W/{tag}'})
    assert listed.status_code == 304
    answer_open(client, sid)
    moved = client.get(f"/api/sessions/{sid}/query", headers={"If-None-Match": tag})
    assert moved.status_code == 200 and moved.headers["ETag"] != tag
    assert moved.json()["id"] != first.json()["id"]


def test_sessions_histories_and_lists_carry_etags_and_exports_stream_as_they_are(client):
    sid = make_session(client)["id"]
    answer_open(client, sid)
    for path in (f"/api/sessions/{sid}", f"/api/sessions/{sid}/history", "/api/sessions",
                 f"/api/sessions/{sid}/best"):
        tag = client.get(path).headers["ETag"]
        assert client.get(path, headers={"If-None-Match": tag}).status_code == 304, path
    export = client.get(f"/api/sessions/{sid}/export")
    assert export.status_code == 200 and "ETag" not in export.headers
    # Refusals carry none and are never 304.
    missing = client.get("/api/sessions/nope", headers={"If-None-Match": "*"})
    assert missing.status_code == 404 and "ETag" not in missing.headers
