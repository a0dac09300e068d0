"""The range of every number the service accepts in a session's settings, and the work
one request may cost.

The core takes any valid value (a researcher may simulate 500 months or a million
offspring in Python); the service must not let one request cost minutes or give a
500, so creation, import and every other entry point check a config here first,
before the learner runs.  A refusal names the field and its range.

The ranges are wide enough for every use we know of (the paper's kernel width
γ = 5·10⁵, a budget of 5,000 offspring, 120 months) and narrow enough that no
arithmetic of the learner overflows: σ and α grow by ``increase`` per success and
shrink by ``increase ** (1 / failures)`` per failure, so both stay finite for
thousands of answers.
"""

from __future__ import annotations

import math
from collections.abc import Callable, Mapping

from ..core.learn.config import MAX_DOSE, MIN_DOSE, LearnerConfig
from ..core.learn.improvement import cma_generations
from ..core.learn.methods import parts_of
from ..core.learn.table import reads, session_ranges
from ..core.model.evidence import EM_ROUNDS
from ..core.sim.cohort import MAX_PATIENTS
from ..core.sim.features import BinLayout
from .errors import brief

# name: (low, high) of every number of a session's settings, from the settings' table
# (core/learn/config.py declares each with its range); a low bound in OPEN_LOW is
# excluded (the value must exceed it).
SETTINGS = {name: (low, high) for name, low, high, _ in session_ranges(LearnerConfig)}
OPEN_LOW = {name for name, _, _, open_low in session_ranges(LearnerConfig) if open_low}
PATIENT = {
    "tumor0": (0.0, 100.0), "toxicity0": (0.0, 100.0), "horizon": (1, 120),
    "a1": (-10.0, 10.0), "a2": (-10.0, 10.0), "b1": (-10.0, 10.0), "b2": (-10.0, 10.0),
    "d1": (-10.0, 10.0), "d2": (-10.0, 10.0),
    "mu0": (-100.0, 100.0), "mu1": (-100.0, 100.0), "mu2": (-100.0, 100.0),
}
BINS = {
    "tumor_width": (1e-3, 1e3), "toxicity_width": (1e-3, 1e3),
    "tumor_bins": (1, 50), "toxicity_bins": (1, 50), "dose_bins": (1, 100),
}
PARAMETER = (-1e3, 1e3)  # each of the 41 numbers of initial_params
MAX_FEATURES = 5000       # tumor bins × toxicity bins × dose bins
MAX_BUDGET = 40_000       # rounds × offspring: policies simulated per proposal
# One request may cost about 5 s of one core, counted (not timed) before the work
# starts: the policy-months it simulates (a proposal is budget × horizon of them; an
# import re-runs one proposal per answer, ``auto`` one per query) at SIM_NS each, a
# moving centre's rounds at ROUND_NS each, plus every refit of J_t as FIT_NS models it
# (see FitMeter).
MAX_REQUEST_NS = 5_000_000_000
# Replays and imports run as jobs, outside the request, unless their whole re-run is
# modelled (rerun_ns) within IMMEDIATE_NS: then the request does it at once.
IMMEDIATE_NS = 1_000_000_000
# A job re-runs a log one answer after another, each as an answer did when it was
# given (its proposal and refits within a request's MAX_REQUEST_NS; twice that here, so
# that a session stored under older prices still imports), for as many answers as a
# session can grow to (exchange.MAX_IMPORT_ANSWERS): every proposal fits in a request.
JOB_ANSWER_NS = 2 * MAX_REQUEST_NS
# The answers a session may hold: an import takes as many, so that every export imports
# back (a session's refits stop most methods sooner: docs/service.md#export).
MAX_SESSION_ANSWERS = 10_000
MAX_IMPORT_ANSWERS = MAX_SESSION_ANSWERS
MAX_IMPORT_SIMULATION_NS = (MAX_IMPORT_ANSWERS + 1) * MAX_REQUEST_NS
# One policy-month of a proposal with what the method computes of it, in nanoseconds of
# one core, measured with the compiled rollout (docs/service.md): ppl-ei takes only the
# offspring's cells and the sums of its expected improvement (the offspring's normal
# draws included); ppl builds every offspring's visitation features.
SIM_NS = {"ppl-ei": 300, "ppl": 1200, "ppl-parametric": 400, "es": 400}
# A self-training round's own cost where the centre moves: a rollout call of its own.
ROUND_NS = 600_000
# A generation's own cost of ppl-ei's search="cma" (CMA_POPSIZE offspring): its rollout
# calls, expected improvement and the CMA-ES's update (docs/service.md).
GENERATION_NS = 2_000_000
DOSE = (MIN_DOSE, MAX_DOSE)
# A refit of J_t, in nanoseconds of one core, as measured on archives of up to 300
# policies that the learner grew itself under the oracle's and under a random
# consistent order (the model's sum over a run is above the measured sum): ppl's
# liblinear costs FIT_NS × pairs × features, the kernel solver FIT_NS × pairs ×
# policies, ppl-ei's Newton steps FIT_NS × policies³; each refit adds FIT_NS_FIXED.
FIT_NS = {"ppl": 150, "ppl-parametric": 300, "ppl-ei": 15}
# What a refit's units are: pairs × features (ppl), pairs × policies (ppl-parametric),
# policies³ (ppl-ei's Newton steps); the arguments are the config, the archive, the pairs.
FIT_UNITS: dict[str, Callable[[LearnerConfig, int, int], int]] = {
    "ppl": lambda config, archive, pairs: pairs * BinLayout(**config.bins).n_features,
    "ppl-parametric": lambda config, archive, pairs: pairs * archive,
    "ppl-ei": lambda config, archive, pairs: archive ** 3,
}
FIT_NS_FIXED = 10_000_000
# recommend="evidence" (core/model/evidence.py): the utilities of the policies shown, n × n
# solves of a Fisher-scoring fit, measured at 13 ms for 100 policies, 48 ms for 300,
# 0.48 s for 1,000 and 2.4 s for 2,000 (1.3, 1.8, 0.48 and 0.30 ns × n³).
EVIDENCE_NS_CUBE = 2
# The exact solver (``solver="exact"``, new sessions' default), measured the same way
# (learner-grown archives up to 400, the oracle's and a random total order, every fit
# certified): an interior point of some 50 steps, each a rank × rank system and a pass
# over the pairs, so FIT_NS_EXACT_PAIR × pairs + FIT_NS_EXACT_CUBE[revision][method] ×
# policies³.  Revision 2 measured 13.5-14.8 ns × policies³ for PPL-Parametric from
# 100 to 200 policies and 8.5-9.6 from 300 to 400 (shrunk working sets, the duality
# gap as certificate), revision 1 up to 120; revision 3 (new sessions' default: the
# squared hinge's start) 12.5-13.4 at 200 and 10.6-12.0 at 400.
# Above EXACT_CERTAIN_C a full order may not certify and falls back to liblinear within
# its max_iter, so such a refit is priced as both.
FIT_NS_EXACT_PAIR = 2_000
FIT_NS_EXACT_CUBE = {1: {"ppl": 2, "ppl-parametric": 120}, 2: {"ppl": 2, "ppl-parametric": 20},
                     3: {"ppl": 2, "ppl-parametric": 20}, 4: {"ppl": 2, "ppl-parametric": 20}}
EXACT_CERTAIN_C = 1e4
# What every answer of an ``auto`` or an import costs beyond the learner: the
# learner's restore, the rows it writes and the views it renders, measured at about
# 24 ms for one patient and 46 ms for 64 (the cohort's courses are stored and drawn).
ANSWER_NS = 25_000_000
PATIENT_ANSWER_NS = 400_000


class OutOfBounds(ValueError):
    """A setting outside its range; ``field`` is its path in the config."""

    def __init__(self, field: str, message: str):
        super().__init__(message)
        self.field = field


def _range(low: float, high: float, open_low: bool = False) -> str:
    return f"{'(' if open_low else '['}{low:g}, {high:g}]"


def check_number(field: str, value: object, low: float, high: float, *,
                 integer: bool = False, open_low: bool = False) -> None:
    kind = "an integer" if integer else "a number"
    where = _range(low, high, open_low)
    if isinstance(value, bool) or not isinstance(value, (int, float)) or (
            integer and not isinstance(value, int)):
        raise OutOfBounds(field, f"must be {kind} in {where}, got {brief(value)}")
    inside = (value > low if open_low else value >= low) and value <= high
    if not (math.isfinite(value) and inside):
        raise OutOfBounds(field, f"must be {kind} in {where}, got {brief(value)}")


def check_config(config: LearnerConfig) -> LearnerConfig:
    """``config`` if every number lies in its range and the work per proposal is
    bounded; else :class:`OutOfBounds` naming the field (a path such as
    ``sigma0``, ``patient.a1``, ``bins.dose_bins``)."""
    for name, (low, high) in SETTINGS.items():
        value = getattr(config, name)
        if value is None:  # a method default, always inside
            continue
        check_number(name, value, low, high,
                     integer=name in ("ranking_size", "rounds", "offspring", "simulate"),
                     open_low=name in OPEN_LOW)
    for name, value in config.patient.items():
        if name in PATIENT:
            check_number(f"patient.{name}", value, *PATIENT[name], integer=name == "horizon")
    for name, value in config.bins.items():
        if name in BINS:
            check_number(f"bins.{name}", value, *BINS[name], integer=name.endswith("_bins"))
    layout = BinLayout(**config.bins)
    if layout.n_features > MAX_FEATURES:
        raise OutOfBounds("bins", f"gives {layout.n_features} features (tumor × toxicity × dose "
                                  f"bins); the limit is {MAX_FEATURES}")
    if config.initial_params is not None:
        for k, value in enumerate(config.initial_params):
            check_number(f"initial_params[{k}]", value, *PARAMETER)
    if config.budget > MAX_BUDGET:
        raise OutOfBounds("rounds", f"× offspring is {config.budget}; the limit is {MAX_BUDGET}")
    _check_cohort(config.cohort)
    work = proposal_work(config)
    if proposal_ns(config) > MAX_REQUEST_NS:  # a cohort multiplies it by its patients
        field, who = "cohort.size", f"{n_patients(config)} patients"
        if config.simulate is not None:
            shown = (f" and the {n_patients(config)} shown (the tolerance's check)"
                     if config.tolerance is not None else "")
            field, who = "simulate", f"({config.simulate} simulated patients{shown})"
        raise OutOfBounds(field, (
            f"{who} × rounds × offspring × horizon is {work:,} "
            f"policy-months per proposal; the limit for one request is {max_work(config):,}: "
            "choose fewer patients, a smaller self-training budget or a shorter horizon"))
    return config


def _check_cohort(cohort: Mapping) -> None:
    """A drawn cohort's ranges, and a given cohort's patients, inside the patient's ranges."""
    for name, (low, high) in dict(cohort.get("distribution") or {}).items():
        for end, value in (("low", low), ("high", high)):
            check_number(f"cohort.distribution.{name} ({end})", value, *PATIENT[name])
    for k, patient in enumerate(cohort.get("patients") or ()):
        for name, value in patient.items():
            if name in PATIENT:
                check_number(f"cohort.patients[{k}].{name}", value, *PATIENT[name])


def n_patients(config: LearnerConfig) -> int:
    """Patients each policy treats: the cohort's size, or 1."""
    cohort = config.cohort
    if not cohort:
        return 1
    return len(cohort["patients"]) if "patients" in cohort else int(cohort["size"])


def simulated_patients(config: LearnerConfig) -> int:
    """Patients each offspring of a proposal is simulated on: the cohort's, or the
    ``simulate`` ones and, to keep a treatment shown already from being asked again
    (``tolerance``), the shown cohort's too."""
    if config.simulate is None:
        return n_patients(config)
    return config.simulate + (n_patients(config) if config.tolerance is not None else 0)


def proposal_work(config: LearnerConfig) -> int:
    """Policy-months one proposal simulates (one for ``es``: offspring are shown, not
    searched), each patient of a cohort counted apart."""
    horizon = int(config.patient.get("horizon", 12))
    per_proposal = parts_of(config).proposer.per_proposal(config)
    return per_proposal * horizon * simulated_patients(config)


def proposal_ns(config: LearnerConfig) -> int:
    """The modelled cost of one proposal, in nanoseconds of one core."""
    ns = proposal_work(config) * SIM_NS[config.method]
    if reads(config, "centre") and config.centre == "moving":
        ns += config.n_rounds * ROUND_NS
    if config.search == "cma":  # ppl-ei's only
        ns += cma_generations(config.budget) * GENERATION_NS
    return ns


def max_work(config: LearnerConfig, limit_ns: int = MAX_REQUEST_NS) -> int:
    """The policy-months one request (of ``limit_ns``) may simulate in proposals of
    ``config``."""
    return limit_ns * proposal_work(config) // proposal_ns(config)


def max_proposals(config: LearnerConfig) -> int:
    """The proposals of ``config`` one request may simulate (at least 1: a config whose
    one proposal is beyond a request is refused when the session is created)."""
    return max(1, MAX_REQUEST_NS // proposal_ns(config))


def check_work(config: LearnerConfig, proposals: int, what: str,
               limit_ns: int = MAX_REQUEST_NS) -> int:
    """The nanoseconds of simulation a request of ``proposals`` proposals reserves;
    refused when they exceed the request's (:func:`max_work` policy-months)."""
    proposals = max(int(proposals), 1)
    if proposal_ns(config) * proposals > limit_ns:
        raise OutOfBounds(what, f"would simulate {proposal_work(config) * proposals:,} "
                                f"policy-months ({proposals} proposals of "
                                f"{proposal_work(config):,}); the limit for one request is "
                                f"{max_work(config, limit_ns):,}")
    return proposal_ns(config) * proposals


def rerun_ns(config: LearnerConfig, answers: int, policies: int, pairs: int, *,
             stored: bool = True) -> int:
    """The modelled cost of re-running a log of ``answers`` answers (an import, a
    replay), in nanoseconds of one core: a proposal per query, a refit per answer on the
    whole archive of ``policies`` and ``pairs`` (an upper bound: the archive grows to
    that) and, when the answers are ``stored`` (an import), each one's own cost
    (:data:`ANSWER_NS`)."""
    own = ANSWER_NS + PATIENT_ANSWER_NS * n_patients(config) if stored else 0
    per_answer = own + fit_ns(config, policies, pairs)
    return proposal_ns(config) * (answers + 1) + answers * per_answer


def fit_ns(config: LearnerConfig, archive: int, pairs: int) -> int:
    """The modelled cost of one refit of J_t, in nanoseconds (0 for ``es``, which has none)."""
    per_unit = FIT_NS.get(config.method)
    if per_unit is None:
        return 0
    liblinear = per_unit * FIT_UNITS[config.method](config, archive, pairs)
    if config.recommend == "evidence":  # ppl-ei's only
        # The recommendation's own fit, after every answer: up to twice a refit; with each
        # expert's reliability estimated, up to EM_ROUNDS + 1 fits each (measured: a
        # median of 28 on a panel's 100 clicks, often all 51).
        fits = 1 + (EM_ROUNDS if config.reliability == "estimated" else 0)
        liblinear += 2 * fits * EVIDENCE_NS_CUBE * archive ** 3
    if not reads(config, "solver") or config.solver != "exact":
        return FIT_NS_FIXED + liblinear
    cube = FIT_NS_EXACT_CUBE[config.solver_revision][config.method]
    exact = FIT_NS_EXACT_PAIR * pairs + cube * archive ** 3
    return FIT_NS_FIXED + exact + (liblinear if config.svm_C > EXACT_CERTAIN_C else 0)


class FitMeter:
    """The refits of one request, counted as the learner is told answers
    (``learner.tell(r, before_fit=meter)``) on top of the simulation the request
    reserved (:func:`check_work`); a refit that would take the request past
    ``limit_ns`` (``MAX_REQUEST_NS``; an import's simulation and that) is refused before
    it starts."""

    def __init__(self, config: LearnerConfig, what: str, reserved_ns: int = 0,
                 limit_ns: int = MAX_REQUEST_NS):
        self.config, self.what, self.ns, self.fits = config, what, reserved_ns, 0
        self.limit_ns = limit_ns

    def answer(self) -> None:
        """Count one more answer's own cost (:func:`answer_ns`), or refuse it."""
        self._reserve(answer_ns(self.config), 0)

    def _reserve(self, own_ns: int, simulation_ns: int) -> None:
        """Count an answer's own cost and the simulation of its proposal, or refuse both."""
        if self.ns + own_ns + simulation_ns <= self.limit_ns:
            self.ns += own_ns + simulation_ns
            return
        costs = []
        if own_ns:
            costs.append(f"each answer costs about {own_ns / 1e6:.0f} ms of storage and views "
                         "beside the learner's work")
        if simulation_ns:
            costs.append(f"its proposal simulates {proposal_work(self.config):,} policy-months "
                         f"(about {simulation_ns / 1e9:.2f} s)")
        raise OutOfBounds(self.what, (
            f"would take the request past the {self.limit_ns / 1e9:g} s it may take "
            f"({self.ns / 1e9:.2f} s of it spent): {', and '.join(costs)}"))

    def __call__(self, archive: int, pairs: int) -> None:
        cost = fit_ns(self.config, archive, pairs)
        if self.ns + cost > self.limit_ns:
            size = f"{archive} policies and {pairs:,} pairs"
            which = (f"on {size}" if self.fits == 0 else
                     f"for the {self.fits + 1}th time in this request, on {size}")
            raise OutOfBounds(self.what, (
                f"would refit the utility J_t {which}: about {(self.ns + cost) / 1e9:.1f} s "
                f"of work, beyond the {self.limit_ns / 1e9:g} s one request may take"))
        self.ns += cost
        self.fits += 1


class AnswerMeter(FitMeter):
    """The work of a run of answers in one request (``auto``), counted answer by answer:
    just before each answer is given, its proposal and its own cost are checked against
    what remains of the request, and its refits as the learner is told it; the run
    stops where the next answer would not fit, however many were asked for, so that
    asking for more never gives fewer.  The first answer is held to what one ranking
    through ``/answers`` is (its proposal and its refits, whose storage and views are
    not counted either): whatever an expert may answer, the emulated one may too."""

    def __init__(self, config: LearnerConfig, what: str, limit_ns: int = MAX_REQUEST_NS):
        super().__init__(config, what, 0, limit_ns)
        self.answers = 0

    def next_answer(self) -> None:
        """Reserve the next answer's proposal and own cost, or refuse the answer."""
        self._reserve(answer_ns(self.config) if self.answers else 0, proposal_ns(self.config))
        self.answers += 1


def answer_ns(config: LearnerConfig) -> int:
    """What an answer costs beyond the learner: :data:`ANSWER_NS`, and its patients'."""
    return ANSWER_NS + PATIENT_ANSWER_NS * n_patients(config)


def table() -> list[tuple[str, str]]:
    """(setting, range) rows for the README, in the order above."""
    rows = [(f"settings.{k}", _range(*v, k in OPEN_LOW)) for k, v in SETTINGS.items()]
    rows += [("settings.initial_params[k]", _range(*PARAMETER))]
    rows += [(f"settings.bins.{k}", _range(*v)) for k, v in BINS.items()]
    rows += [("horizon" if k == "horizon" else f"patient.{k}", _range(*v))
             for k, v in PATIENT.items()]
    rows += [("cohort.size", _range(1, MAX_PATIENTS))]
    rows += [("start.dose", _range(*DOSE))]
    return rows
