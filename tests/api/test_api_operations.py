"""The OpenAPI schema names every operation as a client generator would want it: an
explicit, unique snake_case operationId (its function's name), under a tag; every link
points at one of them; every 201 and 202 says where the new thing is (``Location``)."""

import re

from factories import make_client


def _operations(schema):
    return [(method.upper(), path, op) for path, methods in schema["paths"].items()
            for method, op in methods.items()]


def _links(node):
    """Every OpenAPI link object anywhere in the schema."""
    if isinstance(node, dict):
        for key, value in node.items():
            if key == "links" and isinstance(value, dict):
                yield from value.values()
            else:
                yield from _links(value)
    elif isinstance(node, list):
        for value in node:
            yield from _links(value)


def test_every_operation_has_a_clean_unique_name_and_a_tag(tmp_path):
    with make_client(tmp_path) as client:
        schema = client.get("/openapi.json").json()
    operations = _operations(schema)
    ids = [op["operationId"] for _, _, op in operations]
    assert len(ids) == len(set(ids)), sorted(ids)
    for method, path, op in operations:
        assert re.fullmatch(r"[a-z]+(_[a-z]+)*", op["operationId"]), (method, path, op)
        assert "api" not in op["operationId"].split("_"), (method, path, op["operationId"])
        assert op.get("tags"), (method, path)
    assert {"create_session", "open_query", "answer", "undo_answer", "export_session",
            "import_session", "start_replay", "get_job"} <= set(ids)
    linked = {link["operationId"] for link in _links(schema)}
    assert linked and linked <= set(ids), linked - set(ids)


def test_every_201_and_202_documents_its_location(tmp_path):
    with make_client(tmp_path) as client:
        schema = client.get("/openapi.json").json()
    answered = [(method, path, code, reply) for method, path, op in _operations(schema)
                for code, reply in op["responses"].items() if code in ("201", "202")]
    assert {(m, p) for m, p, _, _ in answered} >= {("POST", "/api/v1/sessions"),
                                                  ("POST", "/api/v1/sessions/import"),
                                                  ("POST", "/api/v1/tokens")}
    for method, path, code, reply in answered:
        assert "Location" in reply.get("headers", {}), (method, path, code)
