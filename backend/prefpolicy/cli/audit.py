"""``prefpolicy replay FILE...``: verify exports offline, as an auditor does.

No server and no database: the file's log is re-run from its config and seed, and
everything it records is compared bit for bit (:func:`prefpolicy.service.audit.verify`).
Exit code 0 when identical, 1 when it diverges (the first answer that does, what differs,
both values and both machines' numerics), 2 for a file that is not a valid export.

The verifier itself is `service/audit.py`.
"""

from __future__ import annotations

import json
from pathlib import Path
from typing import Annotated

import typer

EXIT_IDENTICAL, EXIT_DIVERGES, EXIT_INVALID = 0, 1, 2


class _Invalid(Exception):
    """A file that is not a valid export (exit 2), with the message that says why."""


def _read(path: Path) -> dict:
    """The export in ``path``, validated entry by entry (with no import's size limits:
    an auditor verifies a session of any length)."""
    from pydantic import TypeAdapter, ValidationError

    from ..api.schemas import ExportAnswer, ExportHead, ExportPolicy, ExportQuery

    try:
        data = json.loads(path.read_bytes())
    except OSError as exc:
        raise _Invalid(f"cannot read {path}: {exc.strerror or exc}") from None
    except (ValueError, RecursionError) as exc:
        raise _Invalid(f"{path} is not JSON: {exc}") from None
    if not isinstance(data, dict):
        raise _Invalid(f"{path} is not a prefpolicy export: it holds no JSON object")
    lists = {"policies": ExportPolicy, "queries": ExportQuery, "answers": ExportAnswer}
    try:
        doc = ExportHead.model_validate(data).model_dump()
        for name, model in lists.items():
            items = TypeAdapter(list[model]).validate_python(data.get(name))
            doc[name] = [item.model_dump() for item in items]
    except ValidationError as exc:
        first = exc.errors()[0]
        where = ".".join(str(part) for part in first["loc"]) or "the file"
        raise _Invalid(f"{path} is not a valid prefpolicy export: {where}: "
                       f"{first['msg']}") from None
    if len(doc["queries"]) != len(doc["answers"]) + 1:
        raise _Invalid(f"{path} has {len(doc['answers'])} answers and {len(doc['queries'])} "
                       f"queries; an export has one query more than answers (the open one)")
    return doc


def _numerics(record: dict | None) -> str:
    if not record:
        return "not recorded"
    found = record.get("vector_instructions")
    found = ("vector instructions not known" if found is None else
             ", ".join(map(str, found)) if found else "its baseline")
    return f"numpy {record.get('numpy', '?')} with {found}"


def replay(
    files: Annotated[list[Path], typer.Argument(
        help="Sessions' JSON exports (GET /api/sessions/{id}/export), one or more.",
        metavar="FILE...")],
    as_json: Annotated[bool, typer.Option(
        "--json", help="Print each result as one JSON object (one line a file).")] = False,
) -> None:
    """Re-run exported sessions with no server and no database, and say whether every
    proposed policy, score and recommendation matches bit for bit (exit 0), where one
    first diverges (exit 1), or that a file is not a valid export (exit 2); with several
    files, each is told apart and the exit code is the worst of theirs."""
    codes = [_replay_one(file, as_json, named=len(files) > 1) for file in files]
    raise typer.Exit(code=max(codes))


def _replay_one(file: Path, as_json: bool, named: bool) -> int:
    """Verify one export and print the verdict; its exit code."""
    from tqdm import tqdm

    from ..service.audit import verify

    head = {"file": str(file)} if named else {}
    try:
        doc = _read(file)
        with tqdm(total=len(doc["answers"]), desc="answers re-run", unit="answer",
                  disable=None) as bar:
            def progress(done: int) -> None:
                bar.update(done - bar.n)

            try:
                result = verify(doc, on_progress=progress)
            except (TypeError, ValueError, KeyError) as exc:
                raise _Invalid(f"{file}'s session cannot be re-run: {exc}") from None
    except _Invalid as exc:
        if as_json:
            typer.echo(json.dumps({**head, "valid": False, "error": str(exc)}))
        else:
            typer.echo(f"Error: {exc}", err=True)
        return EXIT_INVALID
    prefix = f"{file}: " if named else ""
    if as_json:
        typer.echo(json.dumps({**head, **result}, default=str))
    elif result["identical"]:
        typer.echo(f"{prefix}identical: all {result['answers']} answers re-run to the same "
                   f"policies, treatments, scores and learner, bit for bit "
                   f"(recorded on {_numerics(result['recorded_on'])}; replayed on "
                   f"{_numerics(result['replayed_on'])})")
    else:
        d = result["first_divergence"]
        kind = ("portable numerics: the same bits on every machine, so the file was changed"
                if result["numerics"] == "portable" else
                "native numerics (before portable ones): it replays bit for bit only on the "
                "kind of machine it was recorded on")
        typer.echo(f"{prefix}diverges at answer {d['seq']} (query {d['query_id']}): "
                   f"{d['what']}\n"
                   f"  recorded: {d['recorded']}\n  replayed: {d['replayed']}\n"
                   f"  recorded on {_numerics(result['recorded_on'])}\n"
                   f"  replayed on {_numerics(result['replayed_on'])}\n"
                   f"  the session computes with {kind}")
    return EXIT_IDENTICAL if result["identical"] else EXIT_DIVERGES
