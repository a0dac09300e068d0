"""The settings of one learning run (:class:`LearnerConfig`), validated at construction.

Stored sessions keep ``LearnerConfig.to_dict()``; a setting added later has a
default that leaves every method it does not concern unchanged, so a session
stored before it restores and replays exactly as it was recorded.
"""

from __future__ import annotations

import math
from collections.abc import Mapping
from dataclasses import asdict, dataclass, field, fields, replace

import numpy as np

from ..answers.queries import QUERY_MODES
from ..model.ranking.base import SOLVERS
from ..model.ranking.exact import REVISIONS
from ..numerics.arithmetic import NUMERICS, Numerics, numerics
from ..sim.cancer import CancerTreatment
from ..sim.cohort import DEFAULT_DISTRIBUTION, Cohort, check_cohort, draw_patients
from ..sim.features import BinLayout
from ..sim.policy import N_PARAMS
from .defaults import (
    CENTRES,
    DEFAULT_C,
    DEFAULT_METHOD,
    DEFAULT_NUMERICS,
    DEFAULT_ROUNDS,
    DEFAULT_SOLVER,
    FEATURES,
    MAX_SIMULATED,
    METHODS,
    PLACEMENTS,
    RANKING_MEMBERS,
    RECOMMENDS,
    ROLLOUTS,
    SEARCHES,
    SOLVER_REVISION,
    STORED_NUMERICS,
    STORED_SOLVER,
    STORED_SOLVER_REVISION,
)
from .values import check_initial, check_tolerance, plain, positive

# A constant start's dose: inside (0, 1), which the sigmoid output never reaches.
MIN_DOSE, MAX_DOSE = 0.001, 0.999


def constant_dose_params(dose: float) -> np.ndarray:
    """θ of the policy that gives ``dose`` every month: output bias logit(dose), all else 0."""
    if isinstance(dose, bool) or not (isinstance(dose, (int, float))
                                      and MIN_DOSE <= dose <= MAX_DOSE):
        raise ValueError(f"a constant dose lies in [{MIN_DOSE}, {MAX_DOSE}], got {dose!r}")
    theta = np.zeros(N_PARAMS)
    theta[-1] = math.log(dose / (1.0 - dose))
    return theta


@dataclass(frozen=True)
class LearnerConfig:
    """Settings of a run; the defaults are the paper's where it gives them.

    Parameters
    ----------
    method : {"ppl-ei", "ppl", "ppl-parametric", "es"}, default="ppl-ei"
    query_mode : {"pair", "ranking", "archive"}, default="pair"
    ranking_size : int, default=4
        Policies shown by a ``ranking`` query (the candidate included).
    rounds : int, optional
        Self-training rounds; by default ``DEFAULT_ROUNDS[method]`` (20, and
        400 for ``ppl-ei``).
    offspring : int, default=11
        Offspring per round; for ``es``, λ of the (1+λ)-ES.
    sigma0, alpha0 : float, default=1.0
        Initial mutation step and exploration weight (α is not used by ``ppl-ei``).
    increase : float, default=1.5
        Factor c applied on improvement.
    sigma_failures, alpha_failures : float, default=4, 2
        p such that p failures (each dividing by c^(1/p)) cancel one success.
    C : float, optional
        RankSVM trade-off of problem (P); by default ``DEFAULT_C[method]``
        (1000 for ``ppl``, 10 for ``ppl-parametric``).
    gamma : float, default=1e-3
        Gaussian kernel width of ``ppl-parametric`` (``PAPER_GAMMA`` = 5e5 is
        the paper's "σ = 10⁻³" read as a kernel width).
    solver : {"exact", "liblinear"}, default="exact"
        How ``ppl`` and ``ppl-parametric`` solve the RankSVM problem (P):
        exactly, or with liblinear (the solver of sessions stored before this
        setting, which :meth:`from_dict` reads back with it).
    solver_revision : {1, 2, 3, 4}, default=4
        Revision of the exact solver (see
        :func:`prefpolicy.core.model.ranking.exact.solve_exact`): 2 also accepts an
        iterate whose duality gap is at most 1e-10 of the objective, and is
        several times faster on large, degenerate problems; 3 starts large
        problems from the squared hinge's solution, in fewer iterations; 1 is
        the first revision, which :meth:`from_dict` reads a config stored
        without this setting with, so that its session replays bit for bit
        (as sessions stored with 2 do with 2).
    placement : {"binary", "best", "confirm"}, default="binary"
        ``pair`` mode: how a candidate is placed after its first comparison, against
        the best.  ``binary`` (SPEC §5, and every session stored before the setting):
        a winner is placed, a loser compared on, a binary insertion into the
        archive's order (up to 1 + ⌈log₂ n⌉ clicks).  ``best``: placed either way,
        one click a proposal (a loser is known only to be worse than the best).
        ``confirm``: a loser is placed, a winner (the new best) compared once more,
        with the runner-up: every improvement then rests on two answers, and one
        wrong click that crowned a worse candidate is met by a second that
        contradicts it (the cycle they make is left out of J_t's constraints).
        Other query modes place the candidate with one answer whatever this says.
    ranking_members : {"spread", "top"}, default="spread"
        ``ranking`` mode: the archive policies shown beside the candidate and the
        best.  ``spread`` (SPEC §5, and every session stored before the setting):
        evenly along the archive's order, its worst included; ``top``: the next best.
    recommend : {"winner", "posterior", "evidence"}, default="winner"
        Which archive policy is the best: the recommendation, the centre of the
        self-training and the first a candidate is compared with.  ``winner`` (the
        paper's, and every session stored before the setting): the candidate once it
        beats the best, else the policy the expert put first.  ``posterior``
        (``ppl-ei`` only): after every refit of J_t, the archive policy of the
        highest posterior mean utility, which weighs every answer, so that one wrong
        click cannot crown a treatment the other answers rank lower.  ``evidence``
        (``ppl-ei`` only) leaves the best to the comparisons won, as ``winner``, and
        recommends the placed policy every answer makes most likely the best
        (:mod:`~prefpolicy.core.model.evidence`), with that probability: the search moves
        on from the last win, the clinician is recommended what all the answers say.
    centre : {"fixed", "moving"}, default="fixed"
        ``fixed``: all self-training offspring perturb the current best
        policy; ``moving``: after each round the centre moves to the best
        offspring so far when it beats the centre on J_t + α·E_t.
    prior_scale : float, default=3.0
        ``ppl-ei``: s, the prior standard deviation of J's weights.
    restart_share : float, default=0.5
        ``ppl-ei``: the share of the offspring drawn with the initial step
        σ0 instead of σ_t (a restart of the step size at every proposal, so
        that a shrunken σ cannot trap the search); in [0, 1].
    tie_scale : float, optional
        ``ppl-ei``: τ of a Gaussian likelihood that two tied policies' utilities
        are close (⟨w, μ_i − μ_j⟩ ~ N(0, τ²)); None, the default, ignores ties
        as ``ppl`` does.
    tolerance : float, optional
        ``ppl-ei``: treatments practically the same within it
        (:mod:`~prefpolicy.core.answers.sameness`: peaks and survival curves within this
        much) are not proposed again: of the self-training offspring, one
        practically the same as a policy shown already is left out, unless all
        are.  None, the default (and every session stored before the setting),
        proposes any; in [0, 0.5].
    features : {"visitation", "peaks"}, default="visitation"
        What J_t is a linear function of.  ``visitation``: μ, the paper's (and every
        session's stored before the setting).  ``peaks`` (``ppl-ei`` only): each
        patient's peak of max(M, W) over the months, as the share of the patients whose
        peak exceeds each level 0.25, 0.5, … 10, counted linearly within a level
        (:func:`~prefpolicy.core.sim.features.peak_levels`), so that J_t can be any
        piecewise-linear function of a patient's peak, summed over the patients: a
        utility that a new patient's treatment can be scored with (docs/population.md).
    simulate : int, optional
        ``ppl-ei`` on a drawn cohort: the self-training scores its offspring on this
        many patients drawn from the cohort's distribution (a generator of their own,
        seeded from the run's seed), not on the cohort the expert is shown, so that the
        policy is learned for the distribution and not for the patients shown; J_t is
        still fitted on the shown cohort's treatments.  None, the default (and every
        session stored before the setting): the shown cohort; in [1, 256].
    rollout : {"exact", "fast"}, default="exact"
        ``ppl-ei``: how the self-training simulates offspring: numpy's bits (and every
        stored session's), or ``fast``, the MLP's tanh vectorised
        (:mod:`~prefpolicy.core.numerics.tanh`, within 4 ulp of numpy's); the treatments
        shown stay numpy's.
    search : {"sample", "cma"}, default="sample"
        ``ppl-ei``: how the self-training spends its ``budget`` offspring.  ``sample``
        (the paper's way, and every stored session's): all drawn at once around the best,
        with steps σ_t and σ0 (``restart_share``).  ``cma``: a CMA-ES
        (:mod:`~prefpolicy.core.learn.cmaes`) from the best with step σ_t, ``CMA_POPSIZE``
        offspring a generation, that follows the expected improvement to a narrow
        optimum; the proposal is the offspring of the highest seen (docs/population.md).
    numerics : {"portable", "native"}, default="portable"
        The arithmetic of the run (:mod:`~prefpolicy.core.numerics.arithmetic`): ``portable``, the
        same bits on every machine; ``native``, numpy's, scipy's and the BLAS's, whose
        last bits depend on the processor (what every session stored before the setting
        computed with, and what :meth:`from_dict` reads a config without it with).
    initial_params : sequence of 41 floats, optional
        θ of the first policy; by default a N(0, I) draw.  Zeros are the
        constant dose 0.5 (see :func:`constant_dose_params`).
    patient : mapping, default={}
        Keyword arguments of :class:`~prefpolicy.core.sim.cancer.CancerTreatment`.
    bins : mapping, default={}
        Keyword arguments of :class:`~prefpolicy.core.sim.features.BinLayout`.
    cohort : mapping, default={}
        Empty: one patient, ``patient``.  Else a virtual cohort
        (:mod:`~prefpolicy.core.sim.cohort`) treated by every policy: ``size``
        patients (1 … 64) drawn from ``distribution`` (default M_0, W_0 ~
        U(0, 2), Zhao et al. 2009) over the settings of ``patient``, with a
        generator of their own seeded from the run's seed; or the ``patients``
        given, each a mapping of settings over those of ``patient``.
    """

    method: str = DEFAULT_METHOD
    query_mode: str = "pair"
    ranking_size: int = 4
    rounds: int | None = None
    offspring: int = 11
    sigma0: float = 1.0
    alpha0: float = 1.0
    increase: float = 1.5
    sigma_failures: float = 4.0
    alpha_failures: float = 2.0
    C: float | None = None
    gamma: float = 1e-3
    centre: str = "fixed"
    placement: str = "binary"
    ranking_members: str = "spread"
    recommend: str = "winner"
    solver: str = DEFAULT_SOLVER
    solver_revision: int = SOLVER_REVISION
    prior_scale: float = 3.0
    restart_share: float = 0.5
    tie_scale: float | None = None
    tolerance: float | None = None
    features: str = "visitation"
    simulate: int | None = None
    rollout: str = "exact"
    search: str = "sample"
    numerics: str = DEFAULT_NUMERICS
    initial_params: tuple[float, ...] | None = None
    patient: Mapping = field(default_factory=dict)
    bins: Mapping = field(default_factory=dict)
    cohort: Mapping = field(default_factory=dict)

    def __post_init__(self):
        if self.method not in METHODS:
            raise ValueError(f"unknown method {self.method!r}; expected one of "
                             f"{', '.join(METHODS)}")
        if self.query_mode not in QUERY_MODES:
            raise ValueError(f"unknown query mode {self.query_mode!r}; "
                             f"expected one of {', '.join(QUERY_MODES)}")
        if self.centre not in CENTRES:
            raise ValueError(f"centre must be one of {', '.join(CENTRES)}, got {self.centre!r}")
        for name, choices in (("placement", PLACEMENTS), ("ranking_members", RANKING_MEMBERS),
                              ("recommend", RECOMMENDS), ("features", FEATURES),
                              ("rollout", ROLLOUTS), ("search", SEARCHES),
                              ("numerics", NUMERICS)):
            if getattr(self, name) not in choices:
                raise ValueError(f"{name} must be one of {', '.join(choices)}, "
                                 f"got {getattr(self, name)!r}")
        if self.recommend != "winner" and self.method != "ppl-ei":
            raise ValueError(f"recommend={self.recommend} needs ppl-ei's posterior utility; "
                             f"{self.method} recommends the winner")
        if self.solver not in SOLVERS:
            raise ValueError(f"solver must be one of {', '.join(SOLVERS)}, got {self.solver!r}")
        if isinstance(self.solver_revision, bool) or self.solver_revision not in REVISIONS:
            raise ValueError(f"solver_revision must be one of {', '.join(map(str, REVISIONS))}, "
                             f"got {self.solver_revision!r}")
        for name in ("ranking_size", "rounds", "offspring"):
            value = getattr(self, name)
            if name == "rounds" and value is None:
                continue
            if isinstance(value, bool) or not isinstance(value, int) or value < 1:
                raise ValueError(f"{name} must be a positive integer, got {value!r}")
        if self.ranking_size < 2:
            raise ValueError("ranking_size must be at least 2 (the candidate and the best)")
        for name in ("sigma0", "alpha0", "gamma", "sigma_failures", "alpha_failures",
                     "prior_scale"):
            positive(name, getattr(self, name))
        if self.C is not None:
            positive("C", self.C)
        if self.tie_scale is not None:
            positive("tie_scale", self.tie_scale)
        if self.tolerance is not None:
            check_tolerance(self.tolerance, self.method)
        share = self.restart_share
        if isinstance(share, bool) or not (isinstance(share, (int, float)) and 0 <= share <= 1):
            raise ValueError(f"restart_share must be a number in [0, 1], got {share!r}")
        if not (isinstance(self.increase, (int, float)) and self.increase > 1):
            raise ValueError(f"increase must be a number above 1, got {self.increase!r}")
        if self.features != "visitation" and self.method != "ppl-ei":
            raise ValueError(f"features={self.features} needs ppl-ei; {self.method} learns "
                             f"on {'θ' if self.method == 'ppl-parametric' else 'μ'}")
        if self.rollout != "exact" and self.method != "ppl-ei":
            raise ValueError(f"rollout={self.rollout} needs ppl-ei; {self.method} is exact")
        if self.search != "sample" and self.method != "ppl-ei":
            raise ValueError(f"search={self.search} needs ppl-ei's expected improvement; "
                             f"{self.method} samples its offspring")
        if self.simulate is not None:
            self._check_simulate()
        if self.initial_params is not None:
            object.__setattr__(self, "initial_params", check_initial(self.initial_params))
        CancerTreatment(**self.patient)  # validates
        BinLayout(**self.bins)
        check_cohort(self.cohort, self.patient)

    def _check_simulate(self) -> None:
        value = self.simulate
        if isinstance(value, bool) or not isinstance(value, int) \
                or not 1 <= value <= MAX_SIMULATED:
            raise ValueError(f"simulate must be an integer in [1, {MAX_SIMULATED}], "
                             f"got {value!r}")
        if self.method != "ppl-ei":
            raise ValueError(f"simulate needs ppl-ei's self-training; {self.method} "
                             f"scores its offspring on the cohort shown")
        if not self.cohort or "patients" in self.cohort:
            raise ValueError("simulate needs a cohort drawn from a distribution "
                             "(cohort.size): it draws more patients from it")

    def self_training_simulator(self, seed: int) -> CancerTreatment | Cohort | None:
        """The patients the self-training of a run with this seed scores its offspring
        on when they are not the ones shown (``simulate``), else None."""
        if self.simulate is None:
            return None
        base = {k: v for k, v in self.patient.items() if k != "horizon"}
        rng = np.random.default_rng([SIMULATE_STREAM, int(seed)])
        distribution = self.cohort.get("distribution", DEFAULT_DISTRIBUTION)
        return Cohort(draw_patients(int(self.simulate), distribution, rng, base),
                      horizon=self.patient.get("horizon", 12)).using(self.arithmetic)

    def simulator(self, seed: int) -> CancerTreatment | Cohort:
        """The patient, or the cohort of a run with this seed (the same one every time)."""
        patients = self.cohort_patients(seed)
        if patients is None:
            return CancerTreatment(**self.patient).using(self.arithmetic)
        return Cohort(patients, horizon=self.patient.get("horizon", 12)).using(self.arithmetic)

    def cohort_patients(self, seed: int) -> list[dict] | None:
        """The cohort's patients (settings without the horizon), or None for one patient.

        Drawn patients come from a generator of their own, seeded by the run's
        seed and a fixed stream number: they never shift the learner's draws.
        """
        if not self.cohort:
            return None
        base = {k: v for k, v in self.patient.items() if k != "horizon"}
        if "patients" in self.cohort:
            return [{**base, **dict(p)} for p in self.cohort["patients"]]
        rng = np.random.default_rng([COHORT_STREAM, int(seed)])
        distribution = self.cohort.get("distribution", DEFAULT_DISTRIBUTION)
        return draw_patients(int(self.cohort["size"]), distribution, rng, base)

    @property
    def arithmetic(self) -> Numerics:
        """The functions of the run's :attr:`numerics`."""
        return numerics(self.numerics)

    @property
    def svm_C(self) -> float:
        """The C in force: the one given, else the method's default."""
        return float(self.C) if self.C is not None else DEFAULT_C[self.method]

    @property
    def n_rounds(self) -> int:
        """The self-training rounds in force: the ones given, else the method's default."""
        return self.rounds if self.rounds is not None else DEFAULT_ROUNDS[self.method]

    @property
    def budget(self) -> int:
        """Policies simulated per self-training proposal."""
        return self.n_rounds * self.offspring

    def resolved(self) -> LearnerConfig:
        """The same run with every method default written out (what a session stores),
        so that a later change of a default cannot change a stored session."""
        return replace(self, rounds=self.n_rounds, C=self.svm_C)

    def to_dict(self) -> dict:
        data = asdict(self)
        data["patient"], data["bins"] = dict(self.patient), dict(self.bins)
        data["cohort"] = plain(self.cohort)
        if self.initial_params is not None:
            data["initial_params"] = list(self.initial_params)
        return data

    @classmethod
    def from_dict(cls, data: Mapping) -> LearnerConfig:
        """The config of a stored dict (:meth:`to_dict`); one without ``solver`` was
        stored before the setting existed and is read with ``STORED_SOLVER``, one
        without ``solver_revision`` with ``STORED_SOLVER_REVISION``, one without
        ``numerics`` with ``STORED_NUMERICS``."""
        known = {f.name for f in fields(cls)}
        unknown = sorted(set(data) - known)
        if unknown:
            raise ValueError(f"unknown learner setting(s): {', '.join(unknown)}")
        if "solver" not in data:  # stored before the setting existed
            data = {**data, "solver": STORED_SOLVER}
        if "solver_revision" not in data:
            data = {**data, "solver_revision": STORED_SOLVER_REVISION}
        if "numerics" not in data:
            data = {**data, "numerics": STORED_NUMERICS}
        return cls(**data)


# Seeds the cohort's own generator together with the run's seed.
COHORT_STREAM = 0xC0401
# Seeds the generator of the patients the self-training simulates (``simulate``).
SIMULATE_STREAM = 0x51A7
