"""Comparing floats with a fixture recorded on some machine.

BLAS kernels and numpy's vector loops are chosen by the CPU they run on, and
sum in different orders: the same code gives results that differ in their
last bits from one CPU (or library build) to another.  A fixture records the
environment it was made in (:func:`prefpolicy.server.threads.kernels`); its floats must be equal to the last bit there,
and within ``RTOL`` of their largest elsewhere.  Fixtures recorded without an
environment are compared to ``RTOL`` everywhere.
"""

import numpy as np

from prefpolicy.server.threads import kernels

# The largest difference seen between two CPUs' replays of the recorded runs
# was 1.5e-13 of the largest value.
RTOL = 1e-11


def assert_replayed(values, recorded_hex, recorded_environment=None):
    """``values`` equal the recorded floats: bit for bit in the recording's environment."""
    got = [float(x).hex() for x in values]
    if recorded_environment == kernels():
        assert got == recorded_hex
        return
    want = np.array([float.fromhex(x) for x in recorded_hex])
    np.testing.assert_allclose(np.asarray(values, dtype=float), want, rtol=0,
                               atol=RTOL * max(np.abs(want).max(initial=0.0), 1e-300))
