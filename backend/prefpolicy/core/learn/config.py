"""The settings of one learning run (:class:`LearnerConfig`), validated at construction.

Stored sessions keep ``LearnerConfig.to_dict()``; a setting added later has a
default that leaves every method it does not concern unchanged, so a session
stored before it restores and replays exactly as it was recorded.
"""

from __future__ import annotations

import math
from collections.abc import Mapping
from dataclasses import asdict, dataclass, fields, replace
from typing import Any

import numpy as np

from ..answers.queries import QUERY_MODES
from ..answers.sameness import MAX_TOLERANCE
from ..model.evidence import RELIABILITIES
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
from .table import docstring, setting, stored_values, validate
from .values import check_initial, plain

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


INTRO = """Settings of a run; the defaults are the paper's where it gives them.

Each field is declared once below, with :func:`~prefpolicy.core.learn.table.setting`:
its type, default, values, the range a session accepts, the methods that read it and
its description (this docstring is made from them), and validated at construction
against them in one place (:func:`~prefpolicy.core.learn.table.validate`).
"""

_PPL_EI = ("ppl-ei",)


@dataclass(frozen=True)
class LearnerConfig:
    method: str = setting(
        DEFAULT_METHOD, kind="choice", choices=METHODS, label="method",
        doc="The learner: ``ppl-ei`` (beyond the paper), or the paper's ``ppl``, "
            "``ppl-parametric`` and ``es`` (:mod:`~prefpolicy.core.learn.methods`).")
    query_mode: str = setting(
        "pair", kind="choice", choices=QUERY_MODES, label="query mode",
        doc="What a query shows: the candidate against one policy (``pair``), against "
            "``ranking_size`` − 1 of the archive (``ranking``), or the whole archive.")
    ranking_size: int = setting(
        4, kind="integer", valid=(2, None), limit=(2, 20),
        doc="Policies shown by a ``ranking`` query (the candidate included).")
    rounds: int | None = setting(
        None, kind="integer", valid=(1, None), limit=(1, 4000), optional=True,
        doc="Self-training rounds; by default ``DEFAULT_ROUNDS[method]`` (20, and 400 for "
            "``ppl-ei``).")
    offspring: int = setting(
        11, kind="integer", valid=(1, None), limit=(1, 1000),
        doc="Offspring per round; for ``es``, λ of the (1+λ)-ES.")
    sigma0: float = setting(
        1.0, kind="number", valid=(0, None), open_low=True, limit=(1e-6, 100.0),
        doc="Initial mutation step σ_0.")
    alpha0: float = setting(
        1.0, kind="number", valid=(0, None), open_low=True, limit=(1e-6, 1e6),
        methods=("ppl", "ppl-parametric"),
        doc="Initial weight α_0 of the exploration term.")
    increase: float = setting(
        1.5, kind="number", valid=(1, None), open_low=True, limit=(1.0, 10.0),
        limit_open_low=True, doc="Factor c applied to σ (and α) on improvement.")
    sigma_failures: float = setting(
        4.0, kind="number", valid=(0, None), open_low=True, limit=(0.25, 100.0),
        doc="p such that p failures of σ (each dividing by c^(1/p)) cancel one success.")
    alpha_failures: float = setting(
        2.0, kind="number", valid=(0, None), open_low=True, limit=(0.25, 100.0),
        methods=("ppl", "ppl-parametric"), doc="The same p for α.")
    C: float | None = setting(
        None, kind="number", valid=(0, None), open_low=True, limit=(1e-6, 1e6),
        optional=True, methods=("ppl", "ppl-parametric"),
        doc="RankSVM trade-off of problem (P); by default ``DEFAULT_C[method]`` (1000 for "
            "``ppl``, 10 for ``ppl-parametric``).")
    gamma: float = setting(
        1e-3, kind="number", valid=(0, None), open_low=True, limit=(1e-9, 1e7),
        methods=("ppl-parametric",),
        doc="Gaussian kernel width of ``ppl-parametric`` (``PAPER_GAMMA`` = 5e5 is the "
            "paper's \"σ = 10⁻³\" read as a kernel width).")
    centre: str = setting(
        "fixed", kind="choice", choices=CENTRES, methods=("ppl", "ppl-parametric"),
        doc="``fixed``: all self-training offspring perturb the current best policy; "
            "``moving``: after each round the centre moves to the best offspring so far "
            "when it beats the centre on J_t + α·E_t.")
    placement: str = setting(
        "binary", kind="choice", choices=PLACEMENTS,
        doc="``pair`` mode: how a candidate is placed after its first comparison, against "
            "the best.  ``binary`` (SPEC §5, and every session stored before the setting): "
            "a winner is placed, a loser compared on, a binary insertion into the archive's "
            "order (up to 1 + ⌈log₂ n⌉ clicks).  ``best``: placed either way, one click a "
            "proposal (a loser is known only to be worse than the best).  ``confirm``: a "
            "loser is placed, a winner (the new best) compared once more, with the "
            "runner-up: every improvement then rests on two answers, and one wrong click "
            "that crowned a worse candidate is met by a second that contradicts it (the "
            "cycle they make is left out of J_t's constraints).  Other query modes place "
            "the candidate with one answer whatever this says.")
    ranking_members: str = setting(
        "spread", kind="choice", choices=RANKING_MEMBERS,
        doc="``ranking`` mode: the archive policies shown beside the candidate and the "
            "best.  ``spread`` (SPEC §5, and every session stored before the setting): "
            "evenly along the archive's order, its worst included; ``top``: the next best.")
    recommend: str = setting(
        "winner", kind="choice", choices=RECOMMENDS, methods=_PPL_EI,
        needs="ppl-ei's posterior utility", otherwise="recommends the winner",
        doc="Which archive policy is the best: the recommendation, the centre of the "
            "self-training and the first a candidate is compared with.  ``winner`` (the "
            "paper's, and every session stored before the setting): the candidate once it "
            "beats the best, else the policy the expert put first.  ``posterior``: after "
            "every refit of J_t, the archive policy of the highest posterior mean utility, "
            "which weighs every answer, so that one wrong click cannot crown a treatment "
            "the other answers rank lower.  ``evidence`` leaves the best to the comparisons "
            "won, as ``winner``, and recommends the placed policy every answer makes most "
            "likely the best (:mod:`~prefpolicy.core.model.evidence`), with that "
            "probability: the search moves on from the last win, the clinician is "
            "recommended what all the answers say.")
    reliability: str = setting(
        "fixed", kind="choice", choices=RELIABILITIES, methods=_PPL_EI,
        needs="ppl-ei's recommendation from evidence", otherwise="weighs every answer alike",
        doc="How the recommendation from evidence (``recommend=\"evidence\"``) weighs each "
            "expert's answers.  ``fixed`` (every session stored before the setting): as "
            "those of an expert who errs one time in ten, whoever gave them.  "
            "``estimated``: each expert's own rate of mistakes is estimated with the "
            "utilities (CrowdBT's likelihood, :mod:`~prefpolicy.core.model.evidence`), so "
            "that the answers of a panel member who errs more weigh less, and a single "
            "expert's are weighed by how well they hang together.")
    solver: str = setting(
        DEFAULT_SOLVER, kind="choice", choices=SOLVERS, stored=STORED_SOLVER,
        methods=("ppl", "ppl-parametric"),
        doc="How ``ppl`` and ``ppl-parametric`` solve the RankSVM problem (P): exactly, or "
            "with liblinear (the solver of sessions stored before this setting, which "
            ":meth:`from_dict` reads back with it).")
    solver_revision: int = setting(
        SOLVER_REVISION, kind="choice", choices=REVISIONS, stored=STORED_SOLVER_REVISION,
        methods=("ppl", "ppl-parametric"),
        doc="Revision of the exact solver (see "
            ":func:`prefpolicy.core.model.ranking.exact.solve_exact`): 2 also accepts an "
            "iterate whose duality gap is at most 1e-10 of the objective, and is several "
            "times faster on large, degenerate problems; 3 starts large problems from the "
            "squared hinge's solution, in fewer iterations; 1 is the first revision, which "
            ":meth:`from_dict` reads a config stored without this setting with, so that its "
            "session replays bit for bit (as sessions stored with 2 do with 2).")
    prior_scale: float = setting(
        3.0, kind="number", valid=(0, None), open_low=True, limit=(1e-3, 1e3),
        methods=_PPL_EI,
        doc="s, the prior standard deviation of J's weights (and of the recommendation "
            "from evidence).")
    restart_share: float = setting(
        0.5, kind="number", valid=(0, 1), limit=(0.0, 1.0), methods=_PPL_EI,
        doc="The share of the offspring drawn with the initial step σ0 instead of σ_t (a "
            "restart of the step size at every proposal, so that a shrunken σ cannot trap "
            "the search).")
    tie_scale: float | None = setting(
        None, kind="number", valid=(0, None), open_low=True, limit=(1e-3, 1e3),
        optional=True, methods=_PPL_EI,
        doc="τ of a Gaussian likelihood that two tied policies' utilities are close "
            "(⟨w, μ_i − μ_j⟩ ~ N(0, τ²)); None, the default, ignores ties as ``ppl`` does.")
    tolerance: float | None = setting(
        None, kind="number", valid=(0, MAX_TOLERANCE), limit=(0.0, MAX_TOLERANCE),
        optional=True, methods=_PPL_EI, needs="ppl-ei's proposals",
        otherwise="shows every treatment it proposes",
        doc="Treatments practically the same within it "
            "(:mod:`~prefpolicy.core.answers.sameness`: peaks and survival curves within "
            "this much) are not proposed again: of the self-training offspring, one "
            "practically the same as a policy shown already is left out, unless all are.  "
            "None, the default (and every session stored before the setting), proposes any.")
    features: str = setting(
        "visitation", kind="choice", choices=FEATURES, methods=_PPL_EI, needs="ppl-ei",
        otherwise="learns on the paper's features (μ; θ for ppl-parametric)",
        doc="What J_t is a linear function of.  ``visitation``: μ, the paper's (and every "
            "session's stored before the setting).  ``peaks``: each patient's peak of "
            "max(M, W) over the months, as the share of the patients whose peak exceeds "
            "each level 0.25, 0.5, … 10, counted linearly within a level "
            "(:func:`~prefpolicy.core.sim.features.peak_levels`), so that J_t can be any "
            "piecewise-linear function of a patient's peak, summed over the patients: a "
            "utility that a new patient's treatment can be scored with (docs/population.md).")
    simulate: int | None = setting(
        None, kind="integer", valid=(1, MAX_SIMULATED), limit=(1, MAX_SIMULATED),
        optional=True, methods=_PPL_EI, needs="ppl-ei's self-training",
        otherwise="scores its offspring on the cohort shown",
        doc="On a drawn cohort: the self-training scores its offspring on this many "
            "patients drawn from the cohort's distribution (a generator of their own, "
            "seeded from the run's seed), not on the cohort the expert is shown, so that "
            "the policy is learned for the distribution and not for the patients shown; "
            "J_t is still fitted on the shown cohort's treatments.  None, the default (and "
            "every session stored before the setting): the shown cohort.")
    rollout: str = setting(
        "exact", kind="choice", choices=ROLLOUTS, methods=_PPL_EI, needs="ppl-ei",
        otherwise="is exact",
        doc="How the self-training simulates offspring: numpy's bits (and every stored "
            "session's), or ``fast``, the MLP's tanh vectorised "
            "(:mod:`~prefpolicy.core.numerics.tanh`, within 4 ulp of numpy's); the "
            "treatments shown stay numpy's.")
    search: str = setting(
        "sample", kind="choice", choices=SEARCHES, methods=_PPL_EI,
        needs="ppl-ei's expected improvement", otherwise="samples its offspring",
        doc="How the self-training spends its ``budget`` offspring.  ``sample`` (the "
            "paper's way, and every stored session's): all drawn at once around the best, "
            "with steps σ_t and σ0 (``restart_share``).  ``cma``: a CMA-ES "
            "(:mod:`~prefpolicy.core.learn.cmaes`) from the best with step σ_t, "
            "``CMA_POPSIZE`` offspring a generation, that follows the expected improvement "
            "to a narrow optimum; the proposal is the offspring of the highest seen "
            "(docs/population.md).")
    numerics: str = setting(
        DEFAULT_NUMERICS, kind="choice", choices=NUMERICS, stored=STORED_NUMERICS,
        doc="The arithmetic of the run (:mod:`~prefpolicy.core.numerics.arithmetic`): "
            "``portable``, the same bits on every machine; ``native``, numpy's, scipy's and "
            "the BLAS's, whose last bits depend on the processor (what every session "
            "stored before the setting computed with, and what :meth:`from_dict` reads a "
            "config without it with).")
    initial_params: tuple[float, ...] | None = setting(
        None, kind="structure", type="sequence of 41 floats", optional=True,
        doc="θ of the first policy; by default a N(0, I) draw.  Zeros are the constant "
            "dose 0.5 (see :func:`constant_dose_params`).")
    patient: Mapping[str, Any] = setting(
        kind="structure", factory=dict, type="mapping",
        doc="Keyword arguments of :class:`~prefpolicy.core.sim.cancer.CancerTreatment`.")
    bins: Mapping[str, Any] = setting(
        kind="structure", factory=dict, type="mapping",
        doc="Keyword arguments of :class:`~prefpolicy.core.sim.features.BinLayout`.")
    cohort: Mapping[str, Any] = setting(
        kind="structure", factory=dict, type="mapping",
        doc="Empty: one patient, ``patient``.  Else a virtual cohort "
            "(:mod:`~prefpolicy.core.sim.cohort`) treated by every policy: ``size`` patients "
            "(1 … 64) drawn from ``distribution`` (default M_0, W_0 ~ U(0, 2), Zhao et al. "
            "2009) over the settings of ``patient``, with a generator of their own seeded "
            "from the run's seed; or the ``patients`` given, each a mapping of settings "
            "over those of ``patient``.")

    def __post_init__(self) -> None:
        validate(self, CROSS_CHECKS)
        if self.initial_params is not None:
            object.__setattr__(self, "initial_params", check_initial(self.initial_params))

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

    def cohort_patients(self, seed: int) -> list[dict[str, Any]] | None:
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

    def to_dict(self) -> dict[str, Any]:
        data = asdict(self)
        data["patient"], data["bins"] = dict(self.patient), dict(self.bins)
        data["cohort"] = plain(self.cohort)
        if self.initial_params is not None:
            data["initial_params"] = list(self.initial_params)
        return data

    @classmethod
    def from_dict(cls, data: Mapping[str, Any]) -> LearnerConfig:
        """The config of a stored dict (:meth:`to_dict`); a setting it lacks was added
        after it was stored, and is read with what the table says such a config computed
        with (``solver``: ``STORED_SOLVER``, ``solver_revision``:
        ``STORED_SOLVER_REVISION``, ``numerics``: ``STORED_NUMERICS``), else its
        default."""
        known = {f.name for f in fields(cls)}
        unknown = sorted(set(data) - known)
        if unknown:
            raise ValueError(f"unknown learner setting(s): {', '.join(unknown)}")
        return cls(**{**stored_values(cls), **data})


def _check_simulate_cohort(config: LearnerConfig) -> None:
    if config.simulate is not None and (not config.cohort or "patients" in config.cohort):
        raise ValueError("simulate needs a cohort drawn from a distribution "
                         "(cohort.size): it draws more patients from it")


def _check_initial(config: LearnerConfig) -> None:
    if config.initial_params is not None:
        check_initial(config.initial_params)


def _check_reliability(config: LearnerConfig) -> None:
    if config.reliability != "fixed" and config.recommend != "evidence":
        raise ValueError(f"reliability={config.reliability} weighs the answers of the "
                         f"recommendation from evidence: it needs recommend=evidence, not "
                         f"{config.recommend}")


def _check_structures(config: LearnerConfig) -> None:
    CancerTreatment(**config.patient)  # validates
    BinLayout(**config.bins)
    check_cohort(config.cohort, config.patient)


# The checks of the table's settings that read more than one (or a structure's own).
CROSS_CHECKS = (_check_simulate_cohort, _check_initial, _check_reliability,
                _check_structures)
LearnerConfig.__doc__ = docstring(LearnerConfig, INTRO)


# Seeds the cohort's own generator together with the run's seed.
COHORT_STREAM = 0xC0401
# Seeds the generator of the patients the self-training simulates (``simulate``).
SIMULATE_STREAM = 0x51A7
