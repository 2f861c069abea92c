"""The BLAS thread count of every computation whose numbers the workbench reports.

OpenBLAS splits products differently with more threads, which changes last bits (measured:
``env_d_max`` differs by 1 ulp between 1 and 2 threads, and the excitation optimization of an
identification amplifies such bits to 1e-3 in the estimate). A study's, a campaign run's and an
identification's numbers must not depend on the machine they run on, so they are computed on
:data:`BLAS_THREADS` threads; parallelism is across runs.
"""

from __future__ import annotations

from threadpoolctl import threadpool_limits

BLAS_THREADS = 1


def fixed_blas_threads() -> threadpool_limits:
    """A context in which BLAS runs on :data:`BLAS_THREADS` threads.

    Returns
    -------
    threadpoolctl.threadpool_limits
    """
    return threadpool_limits(limits=BLAS_THREADS)
