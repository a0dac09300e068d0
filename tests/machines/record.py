"""Record a session of every kind and print a hash of each one's export.

``python tests/machines/record.py DIR`` (or ``python -m record DIR`` from this folder)
creates, in a fresh SQLite database and through the service's REST API (the app in
process, as the tests drive it), one session of every kind in :data:`KINDS`, lets the
emulated expert give :data:`ANSWERS` answers to each, writes each export to
``DIR/<kind>.json`` and prints one JSON line: ``{kind: sha256 of its export}``, with the
fields that do not come from the session's config, seed and answers left out
(:data:`NOT_COMPUTED`).

A session is a pure function of those three, so every machine must print the same
line; ``test_machines.py`` runs this script on emulated machines and compares.
"""

from __future__ import annotations

import hashlib
import json
import sys
import tempfile
from pathlib import Path

# The tests' own builders (tests/factories.py), imported as the tests import them.
sys.path.insert(0, str(Path(__file__).resolve().parents[1]))

from factories import FAST, make_client  # noqa: E402
from prefpolicy.core.answers.experts import EXPERT_KINDS  # noqa: E402
from prefpolicy.core.answers.queries import QUERY_MODES  # noqa: E402
from prefpolicy.core.learn.defaults import METHODS  # noqa: E402
from prefpolicy.core.sim.cancer import CRITERIA  # noqa: E402

SEED = 7
# Answers per session: past the first placement, several self-training proposals and
# refits of J_t in every query mode.
ANSWERS = 5
COHORT = {"size": 4}
ORACLE = {"kind": "emulated", "noise": {"kind": "oracle"}}

# What an export holds that is not computed from the session's config, seed and answers,
# and so is left out of its hash (a path of keys; "*" is every item of a list):
NOT_COMPUTED = (
    ("exported_at",),             # the clock when the export was made
    ("numerics",),                # the recording machine's numpy and vector instructions
    ("session", "id"),            # a random id drawn at creation
    ("session", "created_at"),    # the clock at creation
    ("answers", "*", "answered_at"),  # the clock at each answer
)


def _kinds() -> dict[str, dict]:
    """Each kind of session by its plain name, and the body that creates it (beside its
    name and seed).

    Every method in every query mode, on one patient and on a drawn cohort, answered by
    the oracle with a small self-training budget (:data:`FAST`) and otherwise the
    service's settings for a new session of that method (for ppl-ei: the fast rollout;
    on a drawn cohort J_t on the peaks, simulated patients and the CMA-ES search).  Then
    what those leave out: the other population criteria of a cohort's expert, ppl-ei's
    other rollout and search, the other emulated experts, and a new session with nothing
    set but its name and seed (what a user who sends only a name gets, with the seed
    fixed so that it is the same session everywhere) on one patient and on a cohort.
    """
    kinds = {}
    for method in METHODS:
        for mode in QUERY_MODES:
            plain = {"method": method, "query_mode": mode, "settings": FAST, "expert": ORACLE}
            kinds[f"{method} {mode} patient"] = plain
            kinds[f"{method} {mode} cohort-4"] = {**plain, "cohort": COHORT}
    # A criterion changes only the expert's answers: a learner of each kind of J_t (ppl-ei's
    # Bayesian one, ppl's RankSVM) answered by each.
    for method in ("ppl-ei", "ppl"):
        for criterion in CRITERIA[1:]:  # the first, mean, is the default
            judge = {"kind": "oracle", "criterion": criterion}
            kinds[f"{method} ranking cohort-4 {criterion}"] = {
                "method": method, "query_mode": "ranking", "settings": FAST, "cohort": COHORT,
                "expert": {"kind": "emulated", "noise": judge}}
    # The plain ppl-ei kinds have the fast rollout, and the sample search on one patient
    # and the CMA-ES on a cohort (a new session's): the other value of each.
    for where, cohort, setting, value in (("patient", {}, "rollout", "exact"),
                                          ("patient", {}, "search", "cma"),
                                          ("cohort-4", {"cohort": COHORT}, "rollout", "exact"),
                                          ("cohort-4", {"cohort": COHORT}, "search", "sample")):
        kinds[f"ppl-ei pair {where} {setting} {value}"] = {
            "method": "ppl-ei", "query_mode": "pair", "expert": ORACLE, **cohort,
            "settings": {**FAST, setting: value}}
    for expert in EXPERT_KINDS[1:]:  # the first, the oracle, answers every kind above
        kinds[f"ppl-ei ranking patient {expert}"] = {
            "method": "ppl-ei", "query_mode": "ranking", "settings": FAST,
            "expert": {"kind": "emulated", "noise": {"kind": expert}}}
    kinds["new session patient"] = {}
    kinds["new session cohort-4"] = {"cohort": COHORT}
    return kinds


KINDS = _kinds()


def _drop(value, path: tuple[str, ...]) -> None:
    """Remove the field at ``path`` from ``value`` in place ("*": each item of a list)."""
    head, *rest = path
    if head == "*":
        for item in value:
            _drop(item, tuple(rest))
    elif not rest:
        value.pop(head, None)
    elif head in value:
        _drop(value[head], tuple(rest))


def comparable(export: dict) -> dict:
    """``export`` without the fields that are not computed (:data:`NOT_COMPUTED`)."""
    doc = json.loads(json.dumps(export))
    for path in NOT_COMPUTED:
        _drop(doc, path)
    return doc


def digest(export: dict) -> str:
    """The sha256 of the computed part of an export, its floats by their exact digits."""
    text = json.dumps(comparable(export), sort_keys=True, separators=(",", ":"))
    return hashlib.sha256(text.encode()).hexdigest()


def record_one(client, kind: str, body: dict) -> dict:
    """Create a session of ``kind``, let its emulated expert (for a human's session the
    oracle) answer :data:`ANSWERS` queries, one a request as a client's "answer for me"
    does, and return its export."""
    created = client.post("/api/sessions", json={"name": kind, "seed": SEED, **body})
    assert created.status_code == 201, f"{kind}: {created.text}"
    sid = created.json()["id"]
    for _ in range(ANSWERS):  # one a request: a new cohort session's answer takes seconds
        auto = client.post(f"/api/sessions/{sid}/auto", json={"n": 1})
        assert auto.status_code == 200, f"{kind}: {auto.text}"
    export = client.get(f"/api/sessions/{sid}/export")
    assert export.status_code == 200, f"{kind}: {export.text}"
    return export.json()


def record(directory: Path) -> dict[str, str]:
    """Every kind's export written to ``directory/<kind>.json``; their digests by kind."""
    directory.mkdir(parents=True, exist_ok=True)
    digests = {}
    with tempfile.TemporaryDirectory() as database, make_client(Path(database)) as client:
        for kind, body in KINDS.items():
            export = record_one(client, kind, body)
            (directory / f"{kind}.json").write_text(json.dumps(export))
            digests[kind] = digest(export)
    return digests


def main(argv: list[str]) -> None:
    if len(argv) != 1:
        sys.exit("usage: record.py DIR (where the exports are written)")
    print(json.dumps(record(Path(argv[0]))))


if __name__ == "__main__":
    main(sys.argv[1:])
