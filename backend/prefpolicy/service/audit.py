"""Verifying an export with no server and no database, as an auditor does.

:func:`verify` re-runs an export's log from its config and seed and compares, bit for
bit, everything the file records: every proposed policy's parameters, the policies each
query showed, the emulated expert's answers, the learner after each answer (σ, α, the
best policy, the counts of calls and comparisons, the recommendation and its confidence,
J_t's weights) and each policy's treatment and score.  The first difference is named
with both values.

Its command, ``prefpolicy replay``, is `cli/audit.py`.
"""

from __future__ import annotations

import itertools
from collections.abc import Callable, Mapping, Sequence

from ..core.learn.learner import Learner, LearnerConfig
from .outcomes import central_course
from .replay import numerics, rerun

# What an export records of the learner after each answer, and how to read it off one.
AFTER_ANSWER = {
    "sigma": lambda learner: float(learner.sigma),
    "alpha": lambda learner: float(learner.alpha),
    "best": lambda learner: int(learner.best),
    "n_calls": lambda learner: int(learner.n_calls),
    "n_comparisons": lambda learner: int(learner.n_comparisons),
}


class Diverged(Exception):
    """A re-run that stopped at its first divergence (:attr:`divergence`)."""

    def __init__(self, divergence: dict):
        super().__init__(divergence["what"])
        self.divergence = divergence


def _shown(value: object) -> object:
    """A recorded value as a report shows it: floats by their exact hexadecimal bits."""
    if isinstance(value, float):
        return value.hex()
    if isinstance(value, list):
        return [_shown(v) for v in value]
    return value


def _first_difference(recorded: Sequence, replayed: Sequence) -> int | None:
    """Where two lists first differ (their lengths included), or None."""
    for k, (a, b) in enumerate(zip(recorded, replayed, strict=False)):
        if a != b:
            return k
    return None if len(recorded) == len(replayed) else min(len(recorded), len(replayed))


def _divergence(seq: int, query_id: int, what: str, recorded: object,
                replayed: object) -> dict:
    return {"seq": seq, "query_id": query_id, "what": what, "recorded": recorded,
            "replayed": replayed}


def verify(doc: Mapping, *, on_progress: Callable[[int], None] | None = None,
           exact_floats: bool = True) -> dict:
    """Re-run the export ``doc`` (validated) and compare all it records.

    Returns ``{"identical", "answers", "first_divergence", "recorded_on",
    "replayed_on", "numerics"}``; ``first_divergence`` is None or names the answer (its
    log position ``seq`` and ``query_id``), ``what`` differs and the two values (floats
    by their exact hexadecimal bits, unless ``exact_floats`` is False: as the JSON numbers
    of the file);
    ``numerics`` is the session's (``portable``: the same bits on every machine).
    ``on_progress(k)`` is told after k answers are re-run.
    """
    config = LearnerConfig.from_dict(doc["session"]["config"])
    seed = int(doc["session"]["seed"])
    answers, queries = doc["answers"], doc["queries"]
    policies = {int(p["id"]): p for p in doc["policies"]}
    learner = Learner(config, seed)

    def told(k: int, learner_now: Learner, answer: Mapping) -> None:
        # Each answer with its expert's name, as the service told it (an export from
        # before the names: none; with reliability="fixed" no number depends on it).
        learner_now.tell(answer["ranking"], expert=answer.get("answered_by"))
        check_after_answer(k, learner_now, answer)
        if on_progress is not None:
            on_progress(k + 1)

    query_id = query_ids(answers, queries)

    try:
        found = rerun(config, seed, answers, [q["policies"] for q in queries],
                      lambda pid: policies[pid]["params"] if pid in policies else None,
                      learner=learner, on_answer=told)
        divergence = None if found is None else _divergence(
            found["seq"], query_id(found["seq"]), found["what"], found["expected"],
            found["got"])
    except Diverged as exc:
        divergence = exc.divergence
    if divergence is None:
        divergence = treatments_differ(learner, policies, query_id)
    if divergence is not None and exact_floats:
        divergence = {**divergence, "recorded": _shown(divergence["recorded"]),
                      "replayed": _shown(divergence["replayed"])}
    return {"identical": divergence is None, "answers": len(answers),
            "first_divergence": divergence, "recorded_on": doc.get("numerics"),
            "replayed_on": numerics(), "numerics": config.numerics}


def query_ids(answers: Sequence[Mapping], queries: Sequence[Mapping]) -> Callable[[int], int]:
    """The id of the query at each place of an export's log (the open one's, past it)."""
    return lambda seq: answers[seq]["query_id"] if seq < len(answers) else queries[-1]["id"]


def check_after_answer(k: int, learner: Learner, answer: Mapping) -> None:
    """Raise :class:`Diverged` where the learner told answer ``k`` is not what the export
    records after it: σ, α, the best, the counts, the recommendation and its confidence
    (where the export records them), J_t's weights."""
    for key, read in AFTER_ANSWER.items():
        if answer[key] != read(learner):
            raise Diverged(_divergence(k, answer["query_id"], f"{key} after the answer",
                                       answer[key], read(learner)))
    if answer.get("recommended") is not None:  # absent from exports before it was
        pid, confidence = learner.recommendation()
        for key, value in (("recommended", int(pid)), ("confidence", confidence)):
            if answer.get(key) != value:
                raise Diverged(_divergence(k, answer["query_id"], f"{key} after the answer",
                                           answer.get(key), value))
    if answer.get("reliability") is not None:  # a session that estimates them
        replayed = [{"expert": r.expert, "mistake_rate": r.lapse}
                    for r in learner.reliability()]
        for recorded, got in itertools.zip_longest(answer["reliability"], replayed):
            if recorded and got and got["expert"] is None:
                # The owner's answers, which a live session's learner is told as no one's.
                got = {**got, "expert": recorded["expert"]}
            if recorded != got:
                name = (recorded or got or {}).get("expert")
                raise Diverged(_divergence(
                    k, answer["query_id"], f"{name}'s estimated rate of mistakes after the "
                    f"answer", recorded, got))
    if answer.get("utility") is not None:
        fitted = learner.utility_weights()
        weights = [] if fitted is None else fitted.tolist()
        at = _first_difference(answer["utility"], weights)
        if at is not None:
            raise Diverged(_divergence(
                k, answer["query_id"], f"J_t's weight {at} after the answer",
                answer["utility"][at] if at < len(answer["utility"]) else None,
                weights[at] if at < len(weights) else None))


def treatments_differ(learner: Learner, policies: Mapping[int, Mapping],
                      query_id: Callable[[int], int]) -> dict | None:
    """The first recorded policy whose treatment or score the re-run does not give."""
    for pid, policy in sorted(policies.items()):
        try:
            trajectory = learner.trajectory(pid)
        except (IndexError, KeyError):
            return _divergence(policy["first_query"], query_id(policy["first_query"]),
                               f"policy {pid} is recorded but never proposed", pid, None)
        replayed = central_course(trajectory.to_dict())
        for key, recorded in policy["trajectory"].items():
            at = _first_difference(recorded, replayed.get(key, []))
            if at is not None:
                return _divergence(policy["first_query"], query_id(policy["first_query"]),
                                   f"the treatment of policy {pid}: {key} at month {at}",
                                   recorded[at] if at < len(recorded) else None,
                                   replayed[key][at] if at < len(replayed[key]) else None)
        if policy["score"] != float(trajectory.score()):
            return _divergence(policy["first_query"], query_id(policy["first_query"]),
                               f"the score of policy {pid}", policy["score"],
                               float(trajectory.score()))
    return None
