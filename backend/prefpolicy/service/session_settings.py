"""What a new session of each kind gets, where the core keeps the paper's defaults.

The core's defaults (:mod:`prefpolicy.core.learn.config`) are the paper's where it gives
them, so that ``ppl`` stays exactly the paper's and a stored config reads as it was
written.  A new session of the service is set up for a clinician's clicks instead: these
settings, under any the request gives.  ``prefpolicy reproduce`` and the benches use
them too, unless told otherwise, so that the figures they print are the product's.
"""

from __future__ import annotations

from collections.abc import Iterable, Mapping

from ..core.answers.sameness import TOLERANCE

__all__ = ["NEW_COHORT_SETTINGS", "NEW_SESSION_ROUNDS", "NEW_SESSION_SETTINGS",
           "new_session_settings"]

# What new ppl-ei sessions of the service use where the core keeps the paper's default
# (docs/clicks.md: confirm is per click better than binary placement at every checkpoint
# with an exact expert, and far less hurt by an expert who errs; a ranking of the top
# does as well as the spread with an exact expert, better with one who errs, and does
# not show the worst treatment every time; a treatment practically the same as one shown
# is not proposed; the recommendation weighs every answer, so that an expert who errs
# does not get a worse one as answers accumulate; the offspring simulated with the
# vectorised tanh, docs/architecture.md: a call on a cohort 2.2 × faster on a processor
# without 512-bit vectors, slower on one with them; one patient's 41 runs the same).
NEW_SESSION_SETTINGS = {"ppl-ei": {"placement": "confirm", "ranking_members": "top",
                                   "tolerance": TOLERANCE, "recommend": "evidence",
                                   "rollout": "fast"}}
# The rounds of a new one-patient session, where a method's default is not what new
# sessions search: ppl-ei's 3200 × 11 = 35,200 offspring a proposal, affordable with the
# compiled rollout (docs/clicks.md: per click, the recommendation is better at every
# checkpoint than with 400). A cohort's new sessions keep DEFAULT_ROUNDS: every
# offspring is simulated on each of its patients.
NEW_SESSION_ROUNDS = {"ppl-ei": 3200}
# What new ppl-ei sessions on a drawn cohort use besides (docs/population.md): J_t on
# each patient's peak, the offspring scored on 128 patients drawn apart from the shown
# ones, and searched for by a CMA-ES that follows the expected improvement.
NEW_COHORT_SETTINGS = {"ppl-ei": {"features": "peaks", "simulate": 128, "search": "cma"}}


def new_session_settings(method: str, *, cohort: Mapping | None = None,
                         given: Iterable[str] = ()) -> dict:
    """The settings a new session of ``method`` gets on ``cohort`` (None or empty: one
    patient) beside the core's defaults, where the request does not give them
    (``given``: the names it gives)."""
    given = set(given)
    out = dict(NEW_SESSION_SETTINGS.get(method, {}))
    if method in NEW_SESSION_ROUNDS and not cohort and not {"rounds", "offspring"} & given:
        out["rounds"] = NEW_SESSION_ROUNDS[method]  # one patient: a longer search
    if cohort and "patients" not in cohort:  # a drawn cohort: learn for its distribution
        out.update(NEW_COHORT_SETTINGS.get(method, {}))
    return {name: value for name, value in out.items() if name not in given}
