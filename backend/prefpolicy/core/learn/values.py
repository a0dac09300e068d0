"""The checks of :class:`~prefpolicy.core.learn.config.LearnerConfig`'s structured values
(the table of :mod:`.settings` checks the others), each raising a ValueError that names
the setting and what it accepts."""

from __future__ import annotations

import math
from collections.abc import Mapping
from typing import Any

import numpy as np

from ..sim.policy import N_PARAMS


def plain(value: Any) -> Any:
    """A mapping's nested tuples as lists, for JSON round trips."""
    if isinstance(value, Mapping):
        return {k: plain(v) for k, v in value.items()}
    if isinstance(value, (list, tuple)):
        return [plain(v) for v in value]
    return value


def check_initial(values: Any) -> tuple[float, ...]:
    if isinstance(values, (str, bytes, Mapping)):
        raise ValueError(f"initial_params must be a list of {N_PARAMS} numbers")
    try:
        items = list(values)
    except TypeError:
        raise ValueError(f"initial_params must be a list of {N_PARAMS} numbers") from None
    if len(items) != N_PARAMS:
        raise ValueError(f"initial_params must hold {N_PARAMS} numbers, got {len(items)}")
    out = []
    for k, v in enumerate(items):
        if isinstance(v, bool) or not isinstance(v, (int, float, np.integer, np.floating)):
            raise ValueError(f"initial_params[{k}] must be a number, got {v!r}")
        if not math.isfinite(float(v)):
            raise ValueError(f"initial_params[{k}] must be finite, got {v!r}")
        out.append(float(v))
    return tuple(out)
