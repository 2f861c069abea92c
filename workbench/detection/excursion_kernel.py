"""Counting the Monte Carlo excursions in compiled C (the fast path of
:func:`workbench.detection.coverage.chunked_excursion_rates`).

For a block of draws the errors φ δχ of every sample, axis and draw come from single-precision
products, one per axis; what is left is a comparison of each |error| with two envelopes, a count
per axis and a flag per draw and axis. In numpy that is a dozen passes over the (axes × samples ×
draws) block (abs, two comparisons, their counts and their any over the samples) and costs more
than the products themselves; the loop below makes one pass. It compares the same
single-precision numbers, so its counts and flags are those of the numpy passes exactly (checked
in the tests).
"""

from __future__ import annotations

import ctypes
import functools

import numpy as np

from identification.toolchain import COMPILE_FLAGS, build_library, compiler_available

KERNEL_FLAGS = ("-O3", *(flag for flag in COMPILE_FLAGS if not flag.startswith("-O")))
"""-O3: the loop over the draws is vectorized (at -O2 it is not; 4× slower, measured)."""

SOURCE = r"""
#include <math.h>

/* errors: (n, m, d) signed errors of d draws at m samples on n axes, axis by axis; online,
 * truth: (m, n) envelopes. counts: (2, n) incremented by the samples-and-draws outside each
 * envelope; ever: (2, n, draws) set to 1 where draw first + k is outside somewhere on axis j. */
void excursion_counts(long long m, long long n, long long d, const float* restrict errors,
                      const float* restrict online, const float* restrict truth,
                      long long* restrict counts, unsigned char* restrict ever, long long draws,
                      long long first) {
  long long i, j, k;
  for (j = 0; j < n; ++j) {  /* in memory order: one pass over the block */
    unsigned char* restrict ever_online = ever + j * draws + first;
    unsigned char* restrict ever_truth = ever + (n + j) * draws + first;
    for (i = 0; i < m; ++i) {
      const float* restrict row = errors + (j * m + i) * d;
      const float limit_online = online[i * n + j], limit_truth = truth[i * n + j];
      int outside_online = 0, outside_truth = 0;
      for (k = 0; k < d; ++k) {
        const float size = fabsf(row[k]);
        const int out_online = size > limit_online, out_truth = size > limit_truth;
        outside_online += out_online;
        outside_truth += out_truth;
        ever_online[k] |= (unsigned char)out_online;
        ever_truth[k] |= (unsigned char)out_truth;
      }
      counts[j] += outside_online;
      counts[n + j] += outside_truth;
    }
  }
}
"""


available = compiler_available
"""Whether a C compiler is there to build the kernel
(:func:`identification.toolchain.compiler_available`)."""


@functools.cache
def _library():
    library = ctypes.CDLL(str(build_library(SOURCE, label="excursions", flags=KERNEL_FLAGS)))
    library.excursion_counts.restype = None
    library.excursion_counts.argtypes = (
        [ctypes.c_longlong] * 3 + [ctypes.c_void_p] * 5 + [ctypes.c_longlong] * 2
    )
    return library


def count_excursions(
    errors: np.ndarray,
    online: np.ndarray,
    truth: np.ndarray,
    counts: np.ndarray,
    ever: np.ndarray,
    first: int,
) -> None:
    """Add one block of draws to the excursion counts and flags, in place.

    Parameters
    ----------
    errors : numpy.ndarray
        (n, m, d) C-contiguous float32 errors φ δχ of d draws at m samples, axis by axis (their
        sign is ignored).
    online, truth : numpy.ndarray
        (m, n) C-contiguous float32 envelope half-widths.
    counts : numpy.ndarray
        (2, n) int64, incremented by the numbers of (sample, draw) pairs with |error| above the
        online envelope (row 0) and above the true-state one (row 1).
    ever : numpy.ndarray
        (2, n, draws) uint8, set to 1 where draw ``first + k`` is outside on that axis.
    first : int
        Index of the block's first draw.
    """
    n, m, d = errors.shape
    _library().excursion_counts(
        m, n, d, errors.ctypes.data, online.ctypes.data, truth.ctypes.data, counts.ctypes.data,
        ever.ctypes.data, ever.shape[2], first,
    )  # fmt: skip
