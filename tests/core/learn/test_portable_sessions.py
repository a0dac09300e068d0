"""Sessions in portable numerics replay the recorded bits on any machine, with no tolerance.

The fixture was recorded once, on purpose, when portable numerics came in (and must be
recorded again only by a change that means to change the numerics: run this file as a
script with ``--record``). Unlike the native fixtures, which are compared bit for bit only
where their environment is this machine's, these are compared bit for bit everywhere.
"""

import json
import sys
from pathlib import Path

import pytest

from factories import oracle_session
from prefpolicy.core.learn.learner import LearnerConfig
from prefpolicy.service.checks import learner_config

FIXTURE = Path(__file__).resolve().parents[2] / "fixtures" / "portable-sessions.json"


def _new(query_mode="pair", cohort=None, **settings):
    return learner_config(method="ppl-ei", query_mode=query_mode, ranking_size=4, patient={},
                          settings=settings, cohort=cohort)


# Each method and query mode, one patient and a cohort, both searches and both rollouts.
KINDS = {
    "new ppl-ei session, one patient, pair": (lambda: _new(), 7),
    "new ppl-ei session, cohort of 4, ranking": (
        lambda: _new("ranking", {"size": 4}, rounds=20, simulate=8), 5),
    "ppl-ei archive, exact rollout, sample search": (
        lambda: LearnerConfig(query_mode="archive", rollout="exact", rounds=40), 6),
    "ppl pair": (lambda: LearnerConfig(method="ppl"), 8),
    "ppl ranking, cohort of 4": (lambda: LearnerConfig(method="ppl", query_mode="ranking",
                                                       cohort={"size": 4}), 5),
    "ppl-parametric archive": (lambda: LearnerConfig(method="ppl-parametric",
                                                     query_mode="archive"), 8),
    "es pair": (lambda: LearnerConfig(method="es"), 6),
}


def record(kind: str) -> dict:
    """What a session of ``kind`` stores after its answers, every float as hex."""
    make, calls = KINDS[kind]
    config = make()
    assert config.numerics == "portable"
    learner = oracle_session(config, calls, seed=3)
    weights = learner.utility_weights()
    pid, chance = learner.recommendation()
    return {
        "params": [[float(x).hex() for x in learner.params(p)] for p in range(learner.n_calls)],
        "survival": [float(x).hex() for x in learner.trajectory(learner.best).survival.ravel()],
        "utility": None if weights is None else [float(x).hex() for x in weights],
        "sigma": float(learner.sigma).hex(), "alpha": float(learner.alpha).hex(),
        "best": learner.best, "recommended": [pid, None if chance is None else float(chance).hex()],
        "answers": len(learner.answers),
    }


RECORDED = json.loads(FIXTURE.read_text()) if FIXTURE.exists() else {}


@pytest.mark.parametrize("kind", sorted(KINDS))
def test_a_portable_session_replays_its_recorded_bits_on_any_machine(kind):
    assert record(kind) == RECORDED[kind]


if __name__ == "__main__" and "--record" in sys.argv:
    FIXTURE.write_text(json.dumps({kind: record(kind) for kind in sorted(KINDS)}, indent=1)
                       + "\n")
    print(f"recorded {len(KINDS)} sessions in {FIXTURE}")
