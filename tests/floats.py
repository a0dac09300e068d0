"""Comparing floats with a fixture recorded on some machine.

BLAS kernels and numpy's vector loops are chosen by the CPU they run on, and
sum in different orders: the same code gives results that differ in their
last bits from one CPU (or library build) to another.  A fixture records the
environment it was made in (:func:`environment`); its floats must be equal to the
last bit there, and within ``RTOL`` of their largest elsewhere.  Fixtures recorded
without an environment are compared to ``RTOL`` everywhere.
"""

import numpy as np
from numpy.lib.introspect import opt_func_info

from prefpolicy.server.threads import kernels

# The largest difference seen between two CPUs' replays of the recorded runs
# was 1.5e-13 of the largest value.
RTOL = 1e-11


def numpy_loops() -> str:
    """The vector loops numpy's float64 exp, log and tanh run here (AVX-512's give
    other last bits than AVX2's): numpy's public introspection."""
    info = opt_func_info(func_name="^(exp|log|tanh)$", signature="^float64")
    loops = {name: next(iter(sigs.values()))["current"] for name, sigs in info.items()}
    return ", ".join(f"{name} {loops[name]}" for name in ("exp", "log", "tanh"))


def environment() -> str:
    """What a fixture's last bits depend on, besides the code: BLAS and numpy's loops."""
    return f"{kernels()}; numpy loops {numpy_loops()}"


def assert_replayed(values, recorded_hex, recorded_environment=None):
    """``values`` equal the recorded floats: bit for bit in the recording's environment."""
    got = [float(x).hex() for x in values]
    if recorded_environment == environment():
        assert got == recorded_hex
        return
    want = np.array([float.fromhex(x) for x in recorded_hex])
    np.testing.assert_allclose(np.asarray(values, dtype=float), want, rtol=0,
                               atol=RTOL * max(np.abs(want).max(initial=0.0), 1e-300))
