"""OpenAPI links: how one operation's answer feeds the next (a created session's id
names it in every session route; an open query's id and policies answer it; an export
imports).  Clients that follow links, and stateful API testers, chain them."""

_OPS = {  # each operation's operationId: its function's name (api/app.py)
    "query": "open_query",
    "answer": "answer",
    "undo": "undo_answer",
    "auto": "auto_answer",
    "export": "export_session",
    "history": "session_history",
    "replay": "replay_session",
    "best": "best_policy",
    "delete": "delete_session",
    "import": "import_session",
}


def _session(op: str, id_expr: str) -> dict:
    return {"operationId": _OPS[op], "parameters": {"session_id": id_expr}}


def session_links() -> dict:
    """From a session (its ``id``) to every operation on it."""
    ids = "$response.body#/id"
    return {"links": {
        "OpenQuery": _session("query", ids), "Undo": _session("undo", ids),
        "Auto": _session("auto", ids), "Export": _session("export", ids),
        "History": _session("history", ids), "Replay": _session("replay", ids),
        "Best": _session("best", ids), "Delete": _session("delete", ids),
    }}


def query_links() -> dict:
    """From an open query to its answer (the first two shown, in the order shown) and on."""
    ids = "$response.body#/session_id"
    return {"links": {
        "Answer": {**_session("answer", ids), "requestBody": {
            "query_id": "$response.body#/id",
            "ranking": [["$response.body#/policies/0/id"], ["$response.body#/policies/1/id"]]}},
        "Undo": _session("undo", ids), "Export": _session("export", ids),
    }}


def export_links() -> dict:
    """From an export to its import."""
    return {"links": {"Import": {"operationId": _OPS["import"], "requestBody": "$response.body"}}}
