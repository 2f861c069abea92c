"""The Kalman filter's covariance and state passes in compiled C (the fast path of
:mod:`workbench.detection.kalman`).

In numpy each sample of the covariance recursion is a dozen calls on (b n)² matrices whose cost
is the calls', not the arithmetic's (about 100 µs per sample for b n = 18). The loops below run
the same equations (Joseph form; S⁻¹ through its LDLᵀ factors, no square root) on the transitions
and noises that numpy builds in batches; they agree with the numpy path to rounding (1e-12
relative, checked in the tests), not to the last bit (another order of the sums).
"""

from __future__ import annotations

import ctypes
import functools

import numpy as np

from filters.errors import DimensionError, ToolchainError
from identification.toolchain import build_library, compiler_available

SOURCE = r"""
#include <stdlib.h>
#include <string.h>

/* Covariance pass. f, q: (count-1, d, d) transitions and noises of samples 0 .. count-2;
 * r: (n); p: (d, d) P of sample 0 in, of the last sample out. Writes rows 1 .. count-1 of
 * gains (count, d, n), diag (count, d), innov (count, n, n) and, when not NULL, kept
 * (count, d, d). H = [I_n 0]. Returns 0, or k when S_k is not positive definite. */
int kalman_covariance(long long count, long long n, long long d, const double* f,
                      const double* q, const double* r, double* p, double* gains, double* diag,
                      double* innov, double* kept) {
  double *tmp = malloc(sizeof(double) * d * d), *prior = malloc(sizeof(double) * d * d);
  double *x = malloc(sizeof(double) * d * d), *s = malloc(sizeof(double) * n * n);
  double *kt = malloc(sizeof(double) * n * d);
  long long k, i, j, l;
  int status = 0;
  if (!tmp || !prior || !x || !s || !kt) { status = -1; goto done; }
  for (k = 1; k < count && status == 0; ++k) {
    const double *fk = f + (k - 1) * d * d, *qk = q + (k - 1) * d * d;
    double* gk = gains + k * d * n;
    /* F is the identity plus a few blocks: its zeros are skipped. */
    for (i = 0; i < d; ++i) {
      for (j = 0; j < d; ++j) tmp[i * d + j] = 0.0;
      for (l = 0; l < d; ++l) {
        const double fil = fk[i * d + l];
        if (fil == 0.0) continue;
        for (j = 0; j < d; ++j) tmp[i * d + j] += fil * p[l * d + j];
      }
    }
    for (i = 0; i < d; ++i)
      for (j = 0; j < d; ++j) prior[i * d + j] = qk[i * d + j];
    for (j = 0; j < d; ++j)
      for (l = 0; l < d; ++l) {
        const double fjl = fk[j * d + l];
        if (fjl == 0.0) continue;
        for (i = 0; i < d; ++i) prior[i * d + j] += tmp[i * d + l] * fjl;
      }
    for (i = 0; i < n; ++i)
      for (j = 0; j < n; ++j) s[i * n + j] = prior[i * d + j] + (i == j ? r[i] : 0.0);
    memcpy(innov + k * n * n, s, sizeof(double) * n * n);
    /* LDL^T of S in place: unit lower L below the diagonal, D on it. */
    for (j = 0; j < n && status == 0; ++j) {
      double dj = s[j * n + j];
      for (l = 0; l < j; ++l) dj -= s[j * n + l] * s[j * n + l] * s[l * n + l];
      if (!(dj > 0.0)) { status = (int)k; break; }
      s[j * n + j] = dj;
      for (i = j + 1; i < n; ++i) {
        double v = s[i * n + j];
        for (l = 0; l < j; ++l) v -= s[i * n + l] * s[j * n + l] * s[l * n + l];
        s[i * n + j] = v / dj;
      }
    }
    if (status) break;
    /* K^T = S^-1 prior[:n, :], column by column of prior[:n, :]. */
    for (j = 0; j < d; ++j) {
      for (i = 0; i < n; ++i) {
        double v = prior[i * d + j];
        for (l = 0; l < i; ++l) v -= s[i * n + l] * kt[l * d + j];
        kt[i * d + j] = v;
      }
      for (i = 0; i < n; ++i) kt[i * d + j] /= s[i * n + i];
      for (i = n - 1; i >= 0; --i) {
        double v = kt[i * d + j];
        for (l = i + 1; l < n; ++l) v -= s[l * n + i] * kt[l * d + j];
        kt[i * d + j] = v;
      }
    }
    for (i = 0; i < d; ++i)
      for (j = 0; j < n; ++j) gk[i * n + j] = kt[j * d + i];
    /* X = prior - K prior[:n, :]; P = X - X[:, :n] K^T + K R K^T, symmetrized. */
    for (i = 0; i < d; ++i)
      for (j = 0; j < d; ++j) {
        double acc = prior[i * d + j];
        for (l = 0; l < n; ++l) acc -= gk[i * n + l] * prior[l * d + j];
        x[i * d + j] = acc;
      }
    for (i = 0; i < d; ++i)
      for (j = 0; j < d; ++j) {
        double acc = x[i * d + j];
        for (l = 0; l < n; ++l) acc += gk[j * n + l] * (r[l] * gk[i * n + l] - x[i * d + l]);
        tmp[i * d + j] = acc;
      }
    for (i = 0; i < d; ++i)
      for (j = 0; j < d; ++j) p[i * d + j] = 0.5 * (tmp[i * d + j] + tmp[j * d + i]);
    for (i = 0; i < d; ++i) diag[k * d + i] = p[i * d + i];
    if (kept) memcpy(kept + k * d * d, p, sizeof(double) * d * d);
  }
done:
  free(tmp); free(prior); free(x); free(s); free(kt);
  return status;
}

/* State pass: x (count, d, cols) with row 0 given; minv (count, n, n); acc, y, nu
 * (count, n, cols); gains (count, d, n); blocks 3 or 4 (d = blocks n); t the sampling time. */
void kalman_states(long long count, long long n, long long blocks, long long cols, double t,
                   const double* minv, const double* acc, const double* y, const double* gains,
                   double* x, double* nu) {
  const long long d = blocks * n;
  long long k, i, j, c;
  for (k = 1; k < count; ++k) {
    const double *m = minv + (k - 1) * n * n, *a = acc + (k - 1) * n * cols;
    const double *xp = x + (k - 1) * d * cols, *g = gains + k * d * n, *yk = y + k * n * cols;
    double *xk = x + k * d * cols, *nk = nu + k * n * cols;
    for (c = 0; c < cols; ++c) {
      for (i = 0; i < n; ++i) {
        double drive = a[i * cols + c], rate = 0.0;
        for (j = 0; j < n; ++j) drive += m[i * n + j] * xp[(2 * n + j) * cols + c];
        if (blocks == 4)
          for (j = 0; j < n; ++j) rate += m[i * n + j] * xp[(3 * n + j) * cols + c];
        {
          const double dq = blocks == 4 ? drive + t / 3 * rate : drive;
          const double dv = blocks == 4 ? drive + t / 2 * rate : drive;
          const double v = xp[(n + i) * cols + c];
          xk[i * cols + c] = xp[i * cols + c] + (t * v + t * t / 2 * dq);
          xk[(n + i) * cols + c] = v + t * dv;
        }
        xk[(2 * n + i) * cols + c] = xp[(2 * n + i) * cols + c] +
                                     (blocks == 4 ? t * xp[(3 * n + i) * cols + c] : 0.0);
        if (blocks == 4) xk[(3 * n + i) * cols + c] = xp[(3 * n + i) * cols + c];
      }
      for (i = 0; i < n; ++i) nk[i * cols + c] = yk[i * cols + c] - xk[i * cols + c];
      for (i = 0; i < d; ++i) {
        double corr = 0.0;
        for (j = 0; j < n; ++j) corr += g[i * n + j] * nk[j * cols + c];
        xk[i * cols + c] += corr;
      }
    }
  }
}
"""


available = compiler_available
"""Whether a C compiler is there to build the kernel
(:func:`identification.toolchain.compiler_available`)."""


@functools.cache
def _library():
    library = ctypes.CDLL(str(build_library(SOURCE, label="kalman")))
    library.kalman_covariance.restype = ctypes.c_int
    library.kalman_covariance.argtypes = [ctypes.c_longlong] * 3 + [ctypes.c_void_p] * 8
    library.kalman_states.restype = None
    library.kalman_states.argtypes = (
        [ctypes.c_longlong] * 4 + [ctypes.c_double] + [ctypes.c_void_p] * 6
    )
    return library


def _pointer(array: np.ndarray | None):
    return None if array is None else array.ctypes.data


def covariance_pass(f, q, r, p, gains, diagonal, innovation, kept) -> None:
    """Rows 1 … of the covariance pass into the given arrays; ``p`` in, the last P out.

    Parameters
    ----------
    f, q : numpy.ndarray
        (N − 1, d, d) transitions and noises of samples 0 … N − 2.
    r : numpy.ndarray
        (n,) measurement variances.
    p : numpy.ndarray
        (d, d) P of sample 0, overwritten with the last sample's.
    gains, diagonal, innovation : numpy.ndarray
        (N, d, n), (N, d), (N, n, n) outputs, C-contiguous.
    kept : numpy.ndarray or None
        (N, d, d) every P, or None.

    Raises
    ------
    DimensionError
        An innovation covariance S_k that is not positive definite.
    ToolchainError
        When the kernel cannot be compiled or cannot allocate its scratch.
    """
    count, d, n = gains.shape
    arrays = [np.ascontiguousarray(a, dtype=float) for a in (f, q, r)]
    status = _library().kalman_covariance(
        count, n, d, *(a.ctypes.data for a in arrays), p.ctypes.data, gains.ctypes.data,
        diagonal.ctypes.data, innovation.ctypes.data, _pointer(kept),
    )  # fmt: skip
    if status < 0:
        raise ToolchainError("the Kalman covariance kernel could not allocate its scratch")
    if status > 0:
        raise DimensionError(f"the Kalman filter's S_{status} is not positive definite")


def state_pass(minv, acceleration, measurements, gains, states, innovations, *, blocks, ts):
    """Rows 1 … of the state pass into ``states`` (row 0 given) and ``innovations``.

    Parameters
    ----------
    minv : numpy.ndarray
        (N, n, n) M̂⁻¹.
    acceleration, measurements : numpy.ndarray
        (N, n, D) free accelerations and encoder positions.
    gains : numpy.ndarray
        (N, d, n) K_k.
    states, innovations : numpy.ndarray
        (N, d, D) and (N, n, D) outputs, C-contiguous.
    blocks : int
        3 or 4.
    ts : float
        Sampling time (s).
    """
    count, n, columns = acceleration.shape
    arrays = [np.ascontiguousarray(a, dtype=float) for a in (minv, acceleration, measurements)]
    _library().kalman_states(
        count, n, blocks, columns, ts, *(a.ctypes.data for a in arrays),
        np.ascontiguousarray(gains).ctypes.data, states.ctypes.data, innovations.ctypes.data,
    )  # fmt: skip
