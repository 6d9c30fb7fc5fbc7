"""The BLAS libraries' threads while sphfem steps.

The linear algebra of a step is small: the contact's dense systems of tens of rows
(coupling/passes.py, through Numba's np.linalg, which calls SciPy's LAPACK and BLAS)
and the solid's few hundred unknowns. BLAS threads never pay there, and OpenBLAS's,
which spin for a while after each call, take the cores from Numba's workers (measured
with benchmarks/bench_time_step.py --blas both: docs/performance.md, "BLAS threads").
"""

import scipy.linalg.cython_blas  # noqa: F401  loads SciPy's BLAS, so that the limit reaches it
import scipy.linalg.cython_lapack  # noqa: F401
from threadpoolctl import threadpool_limits


def one_blas_thread():
    """One thread for every BLAS library loaded (NumPy's and SciPy's copies of
    OpenBLAS, or MKL): a context manager that restores their thread counts on exit;
    called alone, the limit holds for the rest of the process."""
    return threadpool_limits(limits=1, user_api="blas")
