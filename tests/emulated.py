"""Other machines, emulated in a subprocess's environment.

numpy's float64 loops for 256-bit vectors (AVX2: not AVX-512's) and for none beyond its
baseline; numba's code for any x86-64 (with a cache of its own: numba compiles again);
OpenBLAS on one thread and on two, and with the kernels of an old (Prescott) and a
mid-aged (Sandybridge) processor.  On the tests' 2-core machine, 2 BLAS threads are the
default's.
"""

import os
from pathlib import Path

import prefpolicy

MACHINES = {
    "default": {},
    "numpy AVX2": {"NPY_DISABLE_CPU_FEATURES": "X86_V4"},
    "numpy baseline": {"NPY_DISABLE_CPU_FEATURES": "X86_V3"},
    "numba generic": {"NUMBA_CPU_NAME": "generic"},
    "BLAS 1 thread": {"OPENBLAS_NUM_THREADS": "1"},
    "BLAS 2 threads": {"OPENBLAS_NUM_THREADS": "2"},
    "BLAS Prescott": {"OPENBLAS_CORETYPE": "Prescott"},
    "BLAS Sandybridge": {"OPENBLAS_CORETYPE": "Sandybridge"},
}

# The variables that choose the code numpy, numba, OpenBLAS and the compiled rollout run
# (those the machines set, and OpenBLAS's other thread count): none is passed on from the
# tests' own environment, so that "default" is this machine as it is.
VARIABLES = ("NPY_DISABLE_CPU_FEATURES", "NPY_ENABLE_CPU_FEATURES", "NUMBA_CPU_NAME",
             "NUMBA_CPU_FEATURES", "OPENBLAS_NUM_THREADS", "OPENBLAS_CORETYPE",
             "OMP_NUM_THREADS", "PREFPOLICY_KERNEL_THREADS")

BACKEND = Path(prefpolicy.__file__).resolve().parents[1]


def environment(extra: dict, numba_cache: Path | None = None) -> dict:
    """This process's environment without :data:`VARIABLES`, with ``extra`` and the
    package on the path; a machine with another numba target gets ``numba_cache``, a
    cache of its own."""
    env = {key: value for key, value in os.environ.items() if key not in VARIABLES}
    env.update(extra, PYTHONPATH=str(BACKEND))
    if "NUMBA_CPU_NAME" in extra and numba_cache is not None:
        env["NUMBA_CACHE_DIR"] = str(numba_cache)
    return env
