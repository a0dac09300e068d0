"""``prefpolicy replay FILE``: verify an export offline, as an auditor does.

No server and no database: the file's log is re-run from its config and seed, and
everything it records is compared bit for bit (:func:`prefpolicy.service.audit.verify`).
Exit code 0 when identical, 1 when it diverges (the first answer that does, what differs,
both values and both machines' numerics), 2 for a file that is not a valid export.
"""

from __future__ import annotations

import json
from pathlib import Path
from typing import Annotated

import typer

EXIT_IDENTICAL, EXIT_DIVERGES, EXIT_INVALID = 0, 1, 2


def _invalid(message: str, as_json: bool) -> None:
    if as_json:
        typer.echo(json.dumps({"valid": False, "error": message}))
    else:
        typer.echo(f"Error: {message}", err=True)
    raise typer.Exit(code=EXIT_INVALID)


def _read(path: Path, as_json: bool) -> dict:
    """The export in ``path``, validated entry by entry (with no import's size limits:
    an auditor verifies a session of any length)."""
    from pydantic import TypeAdapter, ValidationError

    from ..api.schemas import ExportAnswer, ExportHead, ExportPolicy, ExportQuery

    try:
        data = json.loads(path.read_bytes())
    except OSError as exc:
        _invalid(f"cannot read {path}: {exc.strerror or exc}", as_json)
    except (ValueError, RecursionError) as exc:
        _invalid(f"{path} is not JSON: {exc}", as_json)
    if not isinstance(data, dict):
        _invalid(f"{path} is not a prefpolicy export: it holds no JSON object", as_json)
    lists = {"policies": ExportPolicy, "queries": ExportQuery, "answers": ExportAnswer}
    try:
        doc = ExportHead.model_validate(data).model_dump()
        for name, model in lists.items():
            items = TypeAdapter(list[model]).validate_python(data.get(name))
            doc[name] = [item.model_dump() for item in items]
    except ValidationError as exc:
        first = exc.errors()[0]
        where = ".".join(str(part) for part in first["loc"]) or "the file"
        _invalid(f"{path} is not a valid prefpolicy export: {where}: {first['msg']}", as_json)
    if len(doc["queries"]) != len(doc["answers"]) + 1:
        _invalid(f"{path} has {len(doc['answers'])} answers and {len(doc['queries'])} "
                 f"queries; an export has one query more than answers (the open one)", as_json)
    return doc


def _numerics(record: dict | None) -> str:
    if not record:
        return "not recorded"
    found = record.get("vector_instructions")
    found = ("vector instructions not known" if found is None else
             ", ".join(map(str, found)) if found else "its baseline")
    return f"numpy {record.get('numpy', '?')} with {found}"


def replay(
    file: Annotated[Path, typer.Argument(help="A session's JSON export "
                                               "(GET /api/sessions/{id}/export).")],
    as_json: Annotated[bool, typer.Option(
        "--json", help="Print the result as one JSON object.")] = False,
) -> None:
    """Re-run an exported session with no server and no database, and say whether every
    proposed policy, score and recommendation matches bit for bit (exit 0), where it
    first diverges (exit 1), or that the file is not a valid export (exit 2)."""
    from tqdm import tqdm

    from ..service.audit import verify

    doc = _read(file, as_json)
    with tqdm(total=len(doc["answers"]), desc="answers re-run", unit="answer",
              disable=None) as bar:
        def progress(done: int) -> None:
            bar.update(done - bar.n)

        try:
            result = verify(doc, on_progress=progress)
        except (TypeError, ValueError, KeyError) as exc:
            _invalid(f"{file}'s session cannot be re-run: {exc}", as_json)
    if as_json:
        typer.echo(json.dumps(result, default=str))
    elif result["identical"]:
        typer.echo(f"identical: all {result['answers']} answers re-run to the same policies, "
                   f"treatments, scores and learner, bit for bit "
                   f"(recorded on {_numerics(result['recorded_on'])}; replayed on "
                   f"{_numerics(result['replayed_on'])})")
    else:
        d = result["first_divergence"]
        kind = ("portable numerics: the same bits on every machine, so the file was changed"
                if result["numerics"] == "portable" else
                "native numerics (before portable ones): it replays bit for bit only on the "
                "kind of machine it was recorded on")
        typer.echo(f"diverges at answer {d['seq']} (query {d['query_id']}): {d['what']}\n"
                   f"  recorded: {d['recorded']}\n  replayed: {d['replayed']}\n"
                   f"  recorded on {_numerics(result['recorded_on'])}\n"
                   f"  replayed on {_numerics(result['replayed_on'])}\n"
                   f"  the session computes with {kind}")
    raise typer.Exit(code=EXIT_IDENTICAL if result["identical"] else EXIT_DIVERGES)
