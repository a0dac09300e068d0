"""The shape of every body is bounded before anything parses it: JSON nested past
MAX_DEPTH is a 422 that names the limit, on every route and for an import alike, and so
is one of more than MAX_VALUES values; an import over a limit of its size (its values,
its answers or policies, counted from the raw text) is a 413 that names the limit.
Nothing refused writes anything."""

import json

import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from factories import answer_open, make_client, make_session, session_body
from prefpolicy.api import app as app_module
from prefpolicy.api.limits import MAX_DEPTH, MAX_VALUES, json_shape
from prefpolicy.service import exchange
from prefpolicy.service.exchange import MAX_IMPORT_ANSWERS, import_size_error

DEPTHS = [MAX_DEPTH - 4, MAX_DEPTH + 1, 100, 400, 1000, 5000, 100_000]
DEEP = "@deep@"  # where the deep value goes, in a body written by json.dumps


def nested(depth: int, kind: str) -> str:
    """A value ``depth`` levels deep, written out as text: no encoder's recursion."""
    if kind == "object":
        return '{"a":' * depth + "1" + "}" * depth
    return "[" * depth + "1" + "]" * depth


def post(client, url: str, text: str):
    return client.post(url, content=text.encode(), headers={"content-type": "application/json"})


def written(client) -> tuple:
    """What the user has stored: every session with its number of answers."""
    sessions = client.get("/api/sessions").json()
    return tuple(sorted((s["id"], s["n_answers"]) for s in sessions))


@pytest.mark.parametrize("kind", ["object", "list"])
def test_deep_bodies_are_refused_on_every_route_and_write_nothing(client, kind):
    sid = make_session(client)["id"]
    answer_open(client, sid)
    export = client.get(f"/api/sessions/{sid}/export").json()
    query = client.get(f"/api/sessions/{sid}/query").json()
    before = written(client)
    for depth in DEPTHS:
        deep = nested(depth, kind)
        level = depth + 2
        bodies = {
            "/api/sessions": [session_body(patient={"tumor0": DEEP}),
                              session_body(settings={"rounds": DEEP})],
            f"/api/sessions/{sid}/answers": [{"query_id": query["id"], "ranking": [DEEP]},
                                             {"query_id": query["id"], "ranking": [[0]],
                                              "note": [DEEP]}],
            f"/api/sessions/{sid}/auto": [{"n": 1, "noise": {"kind": DEEP}}],
            "/api/sessions/import": [{**export, "session": {**export["session"],
                                                            "expert": {"kind": DEEP}}},
                                     {**export, "answers": [DEEP]}],
            "/api/tokens": [{"label": [DEEP]}],
        }
        for url, texts in bodies.items():
            for body in texts:
                # The deep value sits two levels down in every body above.
                response = post(client, url, json.dumps(body).replace(f'"{DEEP}"', deep))
                assert response.status_code < 500, (url, depth, response.text)
                assert response.status_code == 422, (url, depth, response.text)
                if level > MAX_DEPTH:
                    assert f"the limit is {MAX_DEPTH}" in response.json()["detail"]
    assert written(client) == before


def test_a_body_of_too_many_values_is_refused_before_it_is_parsed(client):
    before = written(client)
    many = json.dumps(session_body(patient={"tumor0": 1.0, "extra": [0] * MAX_VALUES}))
    response = post(client, "/api/sessions", many)
    assert response.status_code == 422
    assert f"the limit is {MAX_VALUES:,}" in response.json()["detail"]
    assert written(client) == before


def test_a_huge_import_is_refused_from_its_count_before_any_entry_is_read(client):
    sid = make_session(client)["id"]
    export = client.get(f"/api/sessions/{sid}/export").json()
    before = written(client)
    n = 100_000
    # Every answer is malformed: were they read one by one, the refusal would name the
    # first's missing fields; counted first, it names the count.
    doc = {**export, "answers": [{"query_id": k} for k in range(n)],
           "queries": [export["queries"][0]] * (n + 1)}
    response = client.post("/api/sessions/import", json=doc)
    assert response.status_code == 413
    assert response.json()["detail"] == (f"answers: the export has {n:,} answers; an import "
                                         f"takes at most {MAX_IMPORT_ANSWERS:,}, the most a "
                                         f"session holds")
    assert written(client) == before


def test_an_import_whose_keys_are_escaped_is_still_counted_after_the_parse(client):
    # "\u0071uery_id" is "query_id" to the parser but not to the count of the raw text.
    sid = make_session(client)["id"]
    export = client.get(f"/api/sessions/{sid}/export").json()
    n = MAX_IMPORT_ANSWERS + 1
    doc = {**export, "answers": [{"query_id": k} for k in range(n)]}
    text = json.dumps(doc).replace('"query_id"', '"\\u0071uery_id"')
    assert import_size_error(text.encode()) is None
    response = post(client, "/api/sessions/import", text)
    assert response.status_code == 413
    assert response.json()["detail"].startswith(f"answers: the export has {n:,} answers")


def test_an_import_over_a_limit_of_its_size_is_a_413_naming_it(tmp_path, monkeypatch):
    monkeypatch.setattr(app_module, "MAX_IMPORT_VALUES", 500)
    with make_client(tmp_path) as client:
        sid = make_session(client, query_mode="ranking")["id"]
        answer_open(client, sid)
        text = client.get(f"/api/sessions/{sid}/export").text
        doc = json.loads(text)
        assert json_shape(text.encode()).values > 500
        before = written(client)
        # Cut short, the text is not JSON: refused for its size, it was not parsed.
        response = post(client, "/api/sessions/import", text[:-1])
        assert response.status_code == 413
        assert "values; the limit is 500" in response.json()["detail"]
        assert written(client) == before
    monkeypatch.undo()
    with make_client(tmp_path / "other") as client:
        ranked = sum(len(level) for a in doc["answers"] for level in a["ranking"])
        for limit, value, cut in (("MAX_IMPORT_POLICIES", len(doc["policies"]) - 1, True),
                                  ("MAX_IMPORT_RANKED", ranked - 1, False)):
            with monkeypatch.context() as patch:
                patch.setattr(exchange, limit, value)
                # Counted from the raw text (not parsed), or the rankings' ids after the parse.
                response = post(client, "/api/sessions/import", text[:-1] if cut else text)
            assert response.status_code == 413, response.text
            assert f"an import takes at most {value}" in response.json()["detail"]
        assert written(client) == ()


def test_the_raw_count_reads_keys_not_text():
    note = 'a note that quotes \\"query_id\\": 3'
    answer = '{"seq": 0, "query_id": 0, "note": "%s"}' % note
    doc = '{"answers": [%s], "policies": [{"first_query": 0}]}' % ",".join(
        [answer] * MAX_IMPORT_ANSWERS)
    assert import_size_error(doc.encode()) is None
    more = doc.replace('"answers": [', '"answers": [%s, ' % answer, 1)
    assert "an import takes at most" in import_size_error(more.encode())


JSON = st.recursive(
    st.none() | st.booleans() | st.integers() | st.floats(allow_nan=False)
    | st.text(alphabet=st.sampled_from('ab"\\[]{},:\u00e9 \n')),
    lambda inner: st.lists(inner, max_size=4)
    | st.dictionaries(st.text(alphabet=st.sampled_from('k"\\[]{},'), max_size=3), inner,
                      max_size=4),
    max_leaves=30)


def depth_of(value) -> int:
    if isinstance(value, dict):
        return 1 + max((depth_of(v) for v in value.values()), default=0)
    if isinstance(value, list):
        return 1 + max((depth_of(v) for v in value), default=0)
    return 0


def values_of(value) -> int:
    if isinstance(value, dict):
        return 1 + sum(values_of(v) for v in value.values())
    if isinstance(value, list):
        return 1 + sum(values_of(v) for v in value)
    return 1


@settings(max_examples=300, deadline=None)
@given(JSON, st.booleans())
def test_the_shape_read_off_the_text_is_the_parsed_value_s(value, ascii_only):
    text = json.dumps(value, ensure_ascii=ascii_only)
    shape = json_shape(text.encode())
    assert shape.depth == depth_of(value)
    # An upper bound, never below the true count, at most one per container above it.
    assert values_of(value) <= shape.values <= 2 * values_of(value) + 1
