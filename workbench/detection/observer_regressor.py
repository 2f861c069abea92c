"""The observer regressor Φ_O in one compiled pass (the fast path of
:meth:`workbench.detection.observer.MomentumObserver.filter_regressor` and
:meth:`~workbench.detection.observer.MomentumObserver.filter_terms`).

Φ_O = L[g ΔY_p − c0 Y_u,k − c1 Y_u,k−1] takes, per axis i and base column c, the drive
g_i (Y_p,k − Y_p,k−1) − c0_i Y_u,k − c1_i Y_u,k−1 through the recursion Φ_k = a_i Φ_k−1 + drive_k
from Φ_0 = 0 (:mod:`workbench.detection.momentum`). In numpy that is a drive array, a copy to put
time last for ``scipy.signal.lfilter`` and the filter itself: several passes over (N, n, n_b) arrays
of tens of megabytes. The loop below reads Y_p and Y_u once and writes Φ_O once. It reads them
through an index per entry of Φ_O: into whole (N, n, n_b) regressors, or into their structural
non-zeros alone (:class:`identification.momentum.RegressorPattern`; an entry that is zero at
every state has the index −1 and reads 0.0), which is less than half the memory traffic for a
6-axis arm. It evaluates the same expressions in the same order as the numpy path (ISO C, no
contraction into fused multiply–adds), so that every form agrees to the last bit.
"""

from __future__ import annotations

import ctypes
import functools

import numpy as np

from filters.errors import DimensionError
from identification.momentum import MomentumTerms
from identification.toolchain import COMPILE_FLAGS, build_library, compiler_available

SOURCE = r"""
/* Observer regressor: phi[k,e] = a[i] phi[k-1,e] + g[i] (yp[k,sp] - yp[k-1,sp]) - c0[i] yu[k,su]
 * - c1[i] yu[k-1,su] for the entry e = i n_columns + c of axis i, sp = index_p[e], su =
 * index_u[e]; an index -1 reads the value 0.0. phi[0] = initial (0 if NULL: a record's first
 * sample; a chunk's first row is the previous chunk's last). yp, yu: rows of stride_p, stride_u
 * values. */
int observer_filtered_regressor(long long n_samples, long long n_axes, long long n_columns,
                                long long stride_p, long long stride_u,
                                const long long* index_p, const long long* index_u,
                                const double* momentum, const double* input, const double* a,
                                const double* g, const double* c0, const double* c1,
                                const double* initial, double* phi) {
  const long long out_row = n_axes * n_columns;
  long long k, i, c, e;
  for (e = 0; e < out_row; ++e)
    if (index_p[e] < -1 || index_p[e] >= stride_p || index_u[e] < -1 || index_u[e] >= stride_u)
      return 1;
  for (e = 0; e < out_row && n_samples > 0; ++e) phi[e] = initial ? initial[e] : 0.0;
  for (k = 1; k < n_samples; ++k) {
    const double* p = momentum + k * stride_p;
    const double* p_prev = p - stride_p;
    const double* u = input + k * stride_u;
    const double* u_prev = u - stride_u;
    double* out = phi + k * out_row;
    const double* out_prev = out - out_row;
    for (i = 0; i < n_axes; ++i)
      for (c = 0; c < n_columns; ++c) {
        const long long at = i * n_columns + c, sp = index_p[at], su = index_u[at];
        const double pk = sp >= 0 ? p[sp] : 0.0, pk_prev = sp >= 0 ? p_prev[sp] : 0.0;
        const double uk = su >= 0 ? u[su] : 0.0, uk_prev = su >= 0 ? u_prev[su] : 0.0;
        const double drive = g[i] * (pk - pk_prev) - c0[i] * uk - c1[i] * uk_prev;
        out[at] = drive + a[i] * out_prev[at];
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
    entry.argtypes = [ctypes.c_longlong] * 5 + [ctypes.c_void_p] * 10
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
    picked = _checked_columns(columns, width)
    index = np.arange(axes)[:, None] * width + picked[None, :]
    flat = (array.reshape(samples, axes * width) for array in (yp, yu))
    return _filtered(*flat, index, index, (a, g, c0, c1), initial)


def filtered_terms(
    terms: MomentumTerms,
    columns: np.ndarray,
    *,
    a: np.ndarray,
    g: np.ndarray,
    c0: np.ndarray,
    c1: np.ndarray,
    initial: np.ndarray | None = None,
) -> np.ndarray:
    """Φ_O (N, n, m) of the columns ``columns`` from Y_p's and Y_u's non-zeros alone.

    Equal to :func:`filtered_regressor` of the whole regressors to the last bit.

    Parameters
    ----------
    terms : identification.momentum.MomentumTerms
        The non-zeros of Y_p and Y_u and their pattern.
    columns : numpy.ndarray
        (m,) base columns.
    a, g, c0, c1, initial
        As :func:`filtered_regressor`.

    Returns
    -------
    numpy.ndarray
        (N, n, m) Φ_O.

    Raises
    ------
    ToolchainError, DimensionError
        As :func:`filtered_regressor`.
    """
    pattern = terms.pattern
    picked = _checked_columns(columns, pattern.n_b)
    wanted = np.arange(pattern.n)[:, None] * pattern.n_b + picked[None, :]
    indices = []
    for flat in (pattern.momentum, pattern.input):  # where each wanted entry is, or −1
        if flat.size == 0:
            indices.append(np.full(wanted.shape, -1))
            continue
        found = np.minimum(np.searchsorted(flat, wanted), flat.size - 1)
        indices.append(np.where(flat[found] == wanted, found, -1))
    return _filtered(terms.momentum_values, terms.input_values, *indices, (a, g, c0, c1), initial)


def _checked_columns(columns, width: int) -> np.ndarray:
    """The base columns as int64, refused (DimensionError) outside 0 … width − 1."""
    picked = np.asarray(columns, dtype=np.int64).reshape(-1)
    if picked.size and (picked.min() < 0 or picked.max() >= width):
        raise DimensionError(
            f"observer regressor columns {picked.tolist()}: outside 0 … {width - 1}"
        )
    return picked


def _filtered(momentum, inputs, index_p, index_u, coefficients, initial) -> np.ndarray:
    """The kernel on (N, ·) rows of Y_p and Y_u values and (n, m) indices into them."""
    yp, yu = (np.ascontiguousarray(array, dtype=float) for array in (momentum, inputs))
    if yp.ndim != 2 or yu.ndim != 2 or len(yp) != len(yu):
        raise DimensionError(f"observer regressor values: shapes {yp.shape} and {yu.shape}")
    axes, picked = index_p.shape
    coefficients = [np.ascontiguousarray(v, dtype=float) for v in coefficients]
    if any(v.shape != (axes,) for v in coefficients):
        raise DimensionError(f"observer coefficients: expected {axes} per axis")
    if initial is not None:
        initial = np.ascontiguousarray(initial, dtype=float)
        if initial.shape != (axes, picked):
            raise DimensionError(f"observer regressor initial row: shape {initial.shape}")
    index_p, index_u = (np.ascontiguousarray(i, dtype=np.int64) for i in (index_p, index_u))
    phi = np.empty((len(yp), axes, picked))
    status = _kernel()(
        len(yp), axes, picked, yp.shape[1], yu.shape[1], index_p.ctypes.data,
        index_u.ctypes.data, yp.ctypes.data, yu.ctypes.data,
        *(v.ctypes.data for v in coefficients),
        None if initial is None else initial.ctypes.data, phi.ctypes.data,
    )  # fmt: skip
    if status != 0:
        raise DimensionError("observer regressor: an index outside the regressors' rows")
    return phi
