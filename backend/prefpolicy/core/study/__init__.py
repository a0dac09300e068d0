"""Experiments over many runs: the paper's Figure 1 and its curves (:mod:`.experiment`),
and the limits a cohort's policies are measured against (:mod:`.anchors`).

The top floor of the core.
"""

from .anchors import anchors
from .experiment import RunResult, curves, held_out_patients, run_batch, run_once

__all__ = ["RunResult", "anchors", "curves", "held_out_patients", "run_batch", "run_once"]
