"""OpenAPI links: how one operation's answer feeds the next (a created session's id
names it in every session route; an open query's id and policies answer it; an export
imports).  Clients that follow links, and stateful API testers, chain them."""

_OPS = {
    "query": "open_query_api_sessions__session_id__query_get",
    "answer": "answer_api_sessions__session_id__answers_post",
    "undo": "undo_api_sessions__session_id__undo_post",
    "auto": "auto_api_sessions__session_id__auto_post",
    "export": "export_api_sessions__session_id__export_get",
    "history": "history_api_sessions__session_id__history_get",
    "replay": "replay_api_sessions__session_id__replay_get",
    "best": "best_api_sessions__session_id__best_get",
    "delete": "delete_session_api_sessions__session_id__delete",
    "import": "import_session_api_sessions_import_post",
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
