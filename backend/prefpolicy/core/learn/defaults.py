"""The learner's choices and defaults: the methods and the values each setting may take,
the defaults the paper leaves open with the sweeps that chose them, and what a stored
config without a setting is read with (see :class:`~prefpolicy.core.learn.config.LearnerConfig`;
what a new session of the service gets is the service's: ``service/session_settings.py``)."""

from __future__ import annotations

METHODS = ("ppl-ei", "ppl", "ppl-parametric", "es")
DEFAULT_METHOD = "ppl-ei"
CENTRES = ("fixed", "moving")
# How pair mode places a candidate after its first comparison (LearnerConfig.placement).
PLACEMENTS = ("binary", "best", "confirm")
# Which policy is the best (the recommendation, the centre of self-training, the one a
# candidate is compared with first): see LearnerConfig.recommend.
RECOMMENDS = ("winner", "posterior", "evidence")
# Which archive policies a ranking query shows beside the best (LearnerConfig.ranking_members).
RANKING_MEMBERS = ("spread", "top")
# What J_t is a function of (LearnerConfig.features): the paper's visitation μ, or each
# patient's peak (features.peak_levels).
FEATURES = ("visitation", "peaks")
# How ppl-ei's self-training simulates its offspring (LearnerConfig.rollout): numpy's
# bits, or the MLP's tanh vectorised (core/numerics/tanh.py, within 4 ulp of numpy's).
ROLLOUTS = ("exact", "fast")
# How ppl-ei's self-training spends its offspring (LearnerConfig.search): all drawn
# around the best at once, or a CMA-ES from the best that follows the expected improvement.
SEARCHES = ("sample", "cma")
# Candidates per generation of search="cma": 4,400 offspring are 100 generations.
CMA_POPSIZE = 44
# The most patients a session's self-training may simulate (LearnerConfig.simulate).
MAX_SIMULATED = 256
# The arithmetic of a run (LearnerConfig.numerics, core/numerics/arithmetic.py): the same bits on
# every machine for every new config; numpy's and the BLAS's, whose last bits depend on
# the processor, for every config stored before the setting existed (they replay bit
# for bit on the kind of machine they were recorded on).
DEFAULT_NUMERICS = "portable"
STORED_NUMERICS = "native"
# Solvers of the RankSVM problem (P) of ppl and ppl-parametric: the same problem,
# solved exactly (certified by the optimality conditions of every pair), or by
# liblinear's dual coordinate descent, which may stop at max_iter short of the optimum.
DEFAULT_SOLVER = "exact"
# The solver of every config stored before the setting existed: read back with it,
# such a session replays exactly as it was recorded.
STORED_SOLVER = "liblinear"
# Revision of the exact solver for new configs, and for every config stored
# before revisions were recorded (those replay bit for bit with revision 1).
SOLVER_REVISION = 4
STORED_SOLVER_REVISION = 1
# RankSVM C by method, chosen on 41-run sweeps of C over 0.01 … 1e5 (see
# docs/figure1.md): PPL improves steadily with C up to about 1e3 and then
# levels off; PPL-Parametric shows no trend and does best, by a little, at 10.
DEFAULT_C = {"ppl": 1000.0, "ppl-parametric": 10.0, "es": 1.0, "ppl-ei": 1.0}
# Self-training rounds (of ``offspring`` each) by method: the paper's 20 × 11,
# and for ppl-ei 400 × 11, chosen on 41-run sweeps (docs/figure1.md): a larger
# search helps EI, which, unlike J + α·E, does not reward J's own errors.
DEFAULT_ROUNDS = {"ppl": 20, "ppl-parametric": 20, "es": 20, "ppl-ei": 400}
# The paper's "σ = 10⁻³" for PPL-Parametric read as a kernel width:
# γ = 1/(2σ²).  A documented setting (``gamma=PAPER_GAMMA``), not the default.
PAPER_GAMMA = 5e5
