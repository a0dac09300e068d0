"""One BLAS and OpenMP thread per process, as the server and the benches run.

The problems solved here are small: with several BLAS threads per process they
run many times slower (thread start-up and spinning dominate), and parallelism
comes from processes instead (joblib workers, server workers).
"""

from threadpoolctl import threadpool_info, threadpool_limits

__all__ = ["one_thread", "kernels"]


def one_thread() -> threadpool_limits:
    """A context in which every thread pool of the process has one thread.

    A limit reaches only the libraries loaded when it is set, and numpy and
    scipy each bring their own OpenBLAS (scikit-learn its OpenMP) on first
    import: the learner's modules are imported first, so that it reaches them all.
    """
    from ..core.model import ranking  # noqa: F401  numpy, scipy.linalg, scikit-learn

    return threadpool_limits(limits=1)


def kernels() -> str:
    """numpy's and scipy's versions and their BLAS libraries with the CPU kernel
    each chose: what the last bits of a result depend on, besides the code."""
    import numpy
    import scipy

    from ..core.model import ranking  # noqa: F401  the BLAS libraries loaded

    blas = sorted({f"{i['internal_api']} {i['version']} ({i.get('architecture')})"
                   for i in threadpool_info() if i["user_api"] == "blas"})
    return f"numpy {numpy.__version__}, scipy {scipy.__version__}, {', '.join(blas)}"
