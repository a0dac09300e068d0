"""Re-running a session's log: the emulated expert's answers, drawn again, and the
first divergence from what was stored."""

from __future__ import annotations

from collections.abc import Callable, Mapping, Sequence

import numpy as np

from ..core.answers.experts import make_expert
from ..core.answers.preferences import AnswerError, Ranking
from ..core.learn.learner import Learner, LearnerConfig
from .errors import Invalid


def emulated_answer(spec: Mapping, seed: int, learner: Learner) -> Ranking:
    """The emulated expert's answer to the open query: a pure function of the session."""
    position = len(learner.answers)
    return make_expert(dict(spec), np.random.default_rng([seed, 1, position])).answer(learner.ask())


def rerun(config: LearnerConfig, seed: int, answers: Sequence[Mapping],
          shown: Sequence[Sequence[int]], stored_params: Callable[[int], list | None], *,
          learner: Learner | None = None,
          on_answer: Callable[[int, Learner, Mapping], None] | None = None,
          on_progress: Callable[[int], None] | None = None) -> dict | None:
    """Tell ``answers`` to a new learner; return the first divergence from what was stored.

    At every position k the learner's query must show ``shown[k]``, each policy
    with exactly (bit for bit) ``stored_params(pid)``; an automatic answer must
    be what its emulated expert answers again.  ``on_answer`` (if given) tells
    the answer itself, else it is told here; ``on_progress(k)`` is told after k answers.
    """
    learner = learner or Learner(config, seed)
    checked: set[int] = set()
    for k in range(len(answers) + 1):
        query = learner.ask()
        got = [int(p) for p in query.policies]
        if k < len(shown) and got != [int(p) for p in shown[k]]:
            return _divergence(k, "shown policies", shown[k], got)
        for pid in got:
            if pid in checked:
                continue
            kept = stored_params(pid)
            params = learner.params(pid)
            if kept is None:
                return _divergence(k, f"policy {pid} is not stored", None, params.tolist())
            stored = np.asarray(kept, dtype=float)
            if stored.shape != params.shape or stored.tobytes() != params.tobytes():
                return _divergence(k, f"parameters of policy {pid}", stored.tolist(),
                                   params.tolist())
            checked.add(pid)
        if k == len(answers):
            return None
        answer = answers[k]
        if answer.get("source") == "auto" and answer.get("expert"):
            again = [list(level) for level in emulated_answer(answer["expert"], seed, learner)]
            if again != [list(level) for level in answer["ranking"]]:
                return _divergence(k, "the emulated expert's answer", answer["ranking"], again)
        try:
            if on_answer is not None:
                on_answer(k, learner, answer)
            else:
                learner.tell(answer["ranking"], expert=answer.get("answered_by"))
        except (AnswerError, Invalid) as exc:
            return _divergence(k, f"the answer no longer fits its query: {exc}",
                               answer["ranking"], None)
        if on_progress is not None:
            on_progress(k + 1)
    return None


def numerics() -> dict:
    """What a session stored before portable numerics depends on beyond its log: numpy's
    version and the vector loops its float64 exp, log and tanh run here (numpy's public
    ``numpy.lib.introspect``; other loops give other last bits, docs/architecture.md).
    Recorded in an export, named when an import of such a session fails; a session
    with portable numerics depends on neither."""
    try:
        from numpy.lib.introspect import opt_func_info
        info = opt_func_info(func_name="^(exp|log|tanh)$", signature="^float64")
        found = sorted({sig["current"] for sigs in info.values() for sig in sigs.values()})
    except (ImportError, KeyError, TypeError):  # a numpy that does not say
        found = None
    return {"numpy": np.__version__, "vector_instructions": found}


def _platform_words(recorded: Mapping | None) -> str:
    """The export's numerics beside this server's, where they differ (else nothing)."""
    here = numerics()
    if not isinstance(recorded, Mapping) or not recorded or dict(recorded) == here:
        return ""

    def said(record: Mapping) -> str:
        found = record.get("vector_instructions")
        found = ("vector instructions not known" if found is None else
                 ", ".join(map(str, found)) if found else "its baseline")
        return f"numpy {record.get('numpy', '?')} with {found}"

    return f" It was recorded on {said(recorded)}; this server runs {said(here)}."


def in_words(divergence: Mapping, recorded: Mapping | None = None,
             portable: bool = False) -> str:
    """Why an export does not reproduce, for the person who imports it; ``recorded``:
    the export's :func:`numerics`, named where it differs from this server's;
    ``portable``: whether the session computes with portable numerics (the same bits on
    every machine), else it predates them."""
    what, seq = divergence["what"], divergence["seq"]
    if what.startswith("parameters of policy "):
        detail = f"treatment {what.removeprefix('parameters of policy ')} differs from what " \
                 f"the session's answers lead to"
    elif what.endswith(" is not stored"):
        detail = f"treatment {what.split()[1]} is missing from the file"
    elif what == "shown policies":
        detail = "it showed other treatments than the session's answers lead to"
    elif what == "the emulated expert's answer":
        detail = "its answer is not what the session's emulated expert answers"
    else:
        detail = what
    head = f"This file does not reproduce its session at query {seq}: {detail}."
    if portable:
        return (f"{head} It was changed after export or is not an export of this program "
                f"(its session computes with portable numerics, the same bits on every "
                f"machine).{_platform_words(recorded)}")
    return (f"{head} It was changed after export, is not an export of this program, or "
            f"predates portable numerics and was recorded on a processor whose vector "
            f"instructions give numpy's functions other last bits (such a session replays "
            f"bit for bit on the kind of processor and the library versions it was "
            f"recorded with).{_platform_words(recorded)}")


def _divergence(seq: int, what: str, expected: object, got: object) -> dict:
    return {"seq": seq, "query_id": seq, "what": what, "expected": expected, "got": got}
