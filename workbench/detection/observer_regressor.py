"""The observer regressor Φ_O in one compiled pass (the fast path of
:meth:`workbench.detection.observer.MomentumObserver.filter_regressor`).

Φ_O = L[g ΔY_p − c0 Y_u,k − c1 Y_u,k−1] takes, per axis i and base column c, the drive
g_i (Y_p,k − Y_p,k−1) − c0_i Y_u,k − c1_i Y_u,k−1 through the recursion Φ_k = a_i Φ_k−1 + drive_k
from Φ_0 = 0 (:mod:`workbench.detection.momentum`). In numpy that is a drive array, a copy to put
time last for ``scipy.signal.lfilter`` and the filter itself: several passes over (N, n, n_b) arrays
of tens of megabytes. The loop below reads Y_p and Y_u once, in their natural (N, n, n_b) layout,
picks the wanted columns on the way and writes Φ_O once. It evaluates the same expressions in
the same order as the numpy path (ISO C, no contraction into fused multiply–adds), so the two
agree to the last bit.
"""

from __future__ import annotations

import ctypes
import functools

import numpy as np

from filters.errors import DimensionError
from identification.toolchain import COMPILE_FLAGS, build_library, compiler_available

SOURCE = r"""
/* Observer regressor: phi[k,i,c] = a[i] phi[k-1,i,c] + g[i] (yp[k,i,col] - yp[k-1,i,col])
 * - c0[i] yu[k,i,col] - c1[i] yu[k-1,i,col], col = columns[c], phi[0] = initial (0 if NULL: a
 * record's first sample; a chunk's first row is the previous chunk's last). Row-major arrays. */
int observer_filtered_regressor(long long n_samples, long long n_axes, long long width,
                                long long n_columns, const long long* columns,
                                const double* momentum, const double* input, const double* a,
                                const double* g, const double* c0, const double* c1,
                                const double* initial, double* phi) {
  const long long row = n_axes * width, out_row = n_axes * n_columns;
  long long k, i, c, e;
  for (c = 0; c < n_columns; ++c)
    if (columns[c] < 0 || columns[c] >= width) return 1;
  for (e = 0; e < out_row && n_samples > 0; ++e) phi[e] = initial ? initial[e] : 0.0;
  for (k = 1; k < n_samples; ++k) {
    const double* p = momentum + k * row;
    const double* p_prev = p - row;
    const double* u = input + k * row;
    const double* u_prev = u - row;
    double* out = phi + k * out_row;
    const double* out_prev = out - out_row;
    for (i = 0; i < n_axes; ++i) {
      const long long base = i * width, at = i * n_columns;
      for (c = 0; c < n_columns; ++c) {
        const long long s = base + columns[c];
        const double drive = g[i] * (p[s] - p_prev[s]) - c0[i] * u[s] - c1[i] * u_prev[s];
        out[at + c] = drive + a[i] * out_prev[at + c];
      }
    }
  }
  return 0;
}
"""


KERNEL_FLAGS = (*COMPILE_FLAGS, "-ffp-contract=off")
"""No contraction into fused multiply–adds whatever the compiler's default (clang's contracts
within a statement on a CPU with FMA), so that the sums are the numpy path's to the last bit."""


available = compiler_available
"""Whether a C compiler is there to build the kernel
(:func:`identification.toolchain.compiler_available`)."""


@functools.cache
def _kernel():
    library = ctypes.CDLL(
        str(build_library(SOURCE, label="observer_regressor", flags=KERNEL_FLAGS))
    )
    entry = library.observer_filtered_regressor
    entry.restype = ctypes.c_int
    entry.argtypes = [ctypes.c_longlong] * 4 + [ctypes.c_void_p] * 9
    return entry


def filtered_regressor(
    momentum_reg: np.ndarray,
    input_reg: np.ndarray,
    columns: np.ndarray,
    *,
    a: np.ndarray,
    g: np.ndarray,
    c0: np.ndarray,
    c1: np.ndarray,
    initial: np.ndarray | None = None,
) -> np.ndarray:
    """Φ_O (N, n, m) of the columns ``columns`` of Y_p, Y_u (each (N, n, n_b)).

    Over a record in chunks, each chunk starts one sample early, at the previous chunk's last
    sample, whose Φ_O row is ``initial``: the chunks then join exactly.

    Parameters
    ----------
    momentum_reg, input_reg : numpy.ndarray
        Y_p and Y_u, (N, n, n_b).
    columns : numpy.ndarray
        (m,) indices into the last axis of Y_p, Y_u.
    a, g, c0, c1 : numpy.ndarray
        (n,) the observer's coefficients per axis
        (:class:`workbench.detection.observer.ObserverCoefficients`).
    initial : numpy.ndarray, optional
        (n, m) Φ_O of the first sample (default zeros: a record's start).

    Returns
    -------
    numpy.ndarray
        (N, n, m) Φ_O.

    Raises
    ------
    ToolchainError
        When the kernel cannot be compiled.
    DimensionError
        On mismatched shapes or a column outside ``0 … n_b − 1``.
    """
    yp = np.ascontiguousarray(momentum_reg, dtype=float)
    yu = np.ascontiguousarray(input_reg, dtype=float)
    if yp.ndim != 3 or yp.shape != yu.shape:
        raise DimensionError(
            f"observer regressors: shapes {yp.shape} and {yu.shape}, expected equal (N, n, n_b)"
        )
    samples, axes, width = yp.shape
    picked = np.ascontiguousarray(columns, dtype=np.int64)
    coefficients = [np.ascontiguousarray(v, dtype=float) for v in (a, g, c0, c1)]
    if any(v.shape != (axes,) for v in coefficients):
        raise DimensionError(f"observer coefficients: expected {axes} per axis")
    phi = np.empty((samples, axes, picked.size))
    if initial is not None:
        initial = np.ascontiguousarray(initial, dtype=float)
        if initial.shape != (axes, picked.size):
            raise DimensionError(f"observer regressor initial row: shape {initial.shape}")
    status = _kernel()(
        samples,
        axes,
        width,
        picked.size,
        picked.ctypes.data,
        yp.ctypes.data,
        yu.ctypes.data,
        *(v.ctypes.data for v in coefficients),
        None if initial is None else initial.ctypes.data,
        phi.ctypes.data,
    )
    if status != 0:
        raise DimensionError(
            f"observer regressor columns {picked.tolist()}: outside 0 … {width - 1}"
        )
    return phi
