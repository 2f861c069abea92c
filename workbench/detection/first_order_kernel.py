"""First-order filters on every axis of a record in one compiled pass (the fast path of the
observer's recursion and of its envelopes' worst cases).

Axis j of x (N, n) goes through (b0_j + b1_j z⁻¹)/(1 + a1_j z⁻¹). ``scipy.signal.lfilter``
takes one axis per call, and the observer's envelopes ask for four such filters per axis and
chunk (:mod:`workbench.detection.momentum_envelopes`): 24 calls of a few hundred microseconds
each for a 6-axis arm, most of it the calls themselves. The loop below filters every axis at
once with lfilter's own arithmetic, its transposed direct form II
(y_k = z + b0 x_k; z = x_k b1 − y_k a1, in this order; ISO C, no contraction into fused
multiply–adds), so the two agree to the last bit (checked in the tests).
"""

from __future__ import annotations

import ctypes
import functools

import numpy as np
import scipy.signal

from filters.errors import DimensionError
from identification.toolchain import COMPILE_FLAGS, build_library, compiler_available

SOURCE = r"""
/* Per axis j of the row-major (m, n) x: y[k,j] = z[j] + b0[j] x[k,j];
 * z[j] = x[k,j] b1[j] - y[k,j] a1[j]. z holds the state in and out. */
void first_order_filters(long long m, long long n, const double* b0, const double* b1,
                         const double* a1, const double* x, double* z, double* y) {
  long long k, j;
  for (k = 0; k < m; ++k) {
    const double* row = x + k * n;
    double* out = y + k * n;
    for (j = 0; j < n; ++j) {
      const double value = z[j] + b0[j] * row[j];
      z[j] = row[j] * b1[j] - value * a1[j];
      out[j] = value;
    }
  }
}
"""


KERNEL_FLAGS = (*COMPILE_FLAGS, "-ffp-contract=off")
"""No contraction into fused multiply–adds whatever the compiler's default (clang's contracts
within a statement on a CPU with FMA), so that the sums are lfilter's to the last bit."""


available = compiler_available
"""Whether a C compiler is there to build the kernel
(:func:`identification.toolchain.compiler_available`)."""


@functools.cache
def _kernel():
    library = ctypes.CDLL(str(build_library(SOURCE, label="first_order", flags=KERNEL_FLAGS)))
    entry = library.first_order_filters
    entry.restype = None
    entry.argtypes = [ctypes.c_longlong] * 2 + [ctypes.c_void_p] * 6
    return entry


def first_order_filters(
    b0: np.ndarray, b1: np.ndarray, a1: np.ndarray, x: np.ndarray, state: np.ndarray
) -> np.ndarray:
    """Axis j of ``x`` through (b0_j + b1_j z⁻¹)/(1 + a1_j z⁻¹), from ``state``, updated in place.

    Equal to the last bit to ``scipy.signal.lfilter([b0_j, b1_j], [1, a1_j], x[:, j],
    zi=state[j:j + 1])`` axis by axis, which it runs where no C compiler is found.

    Parameters
    ----------
    b0, b1, a1 : numpy.ndarray
        (n,) the coefficients per axis.
    x : numpy.ndarray
        (N, n) the signals, one axis per column.
    state : numpy.ndarray
        (n,) float64 C-contiguous: each filter's state before the first sample (zeros: from
        rest); on return, after the last (what the next chunk starts from).

    Returns
    -------
    numpy.ndarray
        (N, n) the filtered signals.

    Raises
    ------
    DimensionError
        On mismatched shapes, or a state that cannot be updated in place.
    """
    signal = np.ascontiguousarray(x, dtype=float)
    coefficients = [np.ascontiguousarray(v, dtype=float) for v in (b0, b1, a1)]
    if signal.ndim != 2 or any(v.shape != signal.shape[1:] for v in (*coefficients, state)):
        raise DimensionError(
            f"first-order filters: signals {signal.shape}, state {state.shape}, coefficients "
            f"{[v.shape for v in coefficients]}: expected (N, n), then (n,) each"
        )
    if state.dtype != np.float64 or not state.flags.c_contiguous or not state.flags.writeable:
        raise DimensionError("first-order filters: the state must be a writeable float64 array")
    out = np.empty_like(signal)
    if not available():
        b0, b1, a1 = coefficients
        for j in range(signal.shape[1]):
            out[:, j], state[j : j + 1] = scipy.signal.lfilter(
                [b0[j], b1[j]], [1.0, a1[j]], signal[:, j], zi=state[j : j + 1]
            )
        return out
    _kernel()(
        signal.shape[0], signal.shape[1], *(v.ctypes.data for v in coefficients),
        signal.ctypes.data, state.ctypes.data, out.ctypes.data,
    )  # fmt: skip
    return out
