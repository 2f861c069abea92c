"""The BLAS thread count of every computation whose numbers the workbench reports.

OpenBLAS splits products differently with more threads, which changes last bits (measured:
``env_d_max`` differs by 1 ulp between 1 and 2 threads, and the excitation optimization of an
identification amplifies such bits to 1e-3 in the estimate). A study's, a campaign run's and an
identification's numbers must not depend on the machine they run on, nor on what the process
ran before, so they are computed on :data:`BLAS_THREADS` threads in every BLAS the process
uses: numpy's, scipy's and CasADi's own (behind IPOPT and its linear solver), which
threadpoolctl does not know by name. Parallelism is across runs.
"""

from __future__ import annotations

import functools

from threadpoolctl import OpenBLASController, register, threadpool_limits

BLAS_THREADS = 1


class CasadiOpenBLASController(OpenBLASController):
    """threadpoolctl's OpenBLAS controller for the copy of OpenBLAS that CasADi ships.

    That copy, ``libcasadi-tp-openblas``, is the one IPOPT's linear solver calls. threadpoolctl
    builds the controller when it finds the library loaded.

    Parameters
    ----------
    filepath : str, optional
        Path of the loaded library.
    prefix : str, optional
        The filename prefix it matched.
    parent : threadpoolctl.ThreadpoolController, optional
        The controller that found it.
    """

    filename_prefixes = ("libcasadi-tp-openblas",)


@functools.cache
def _load_every_blas() -> None:
    """Load the BLAS libraries a computation may use, so that a limit set now covers them
    (a library loaded later would start with its own default thread count)."""
    import casadi
    import scipy.linalg  # noqa: F401  (scipy's own OpenBLAS)

    register(CasadiOpenBLASController)
    casadi.load_nlpsol("ipopt")


def fixed_blas_threads() -> threadpool_limits:
    """A context in which every BLAS of the process runs on :data:`BLAS_THREADS` threads.

    Returns
    -------
    threadpoolctl.threadpool_limits
        The limits, restored on leaving the context.
    """
    _load_every_blas()
    return threadpool_limits(limits=BLAS_THREADS)
