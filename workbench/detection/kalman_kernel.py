"""The Kalman filter's covariance and state passes in compiled C (the fast path of
:mod:`workbench.detection.kalman`), and the per-sample M̂⁻¹ and Σ_u it is fed with.

In numpy each sample of the covariance recursion is a dozen calls on (b n)² matrices whose cost
is the calls', not the arithmetic's (about 100 µs per sample for b n = 18). The loops below run
the same equations (Joseph form; S⁻¹ through its LDLᵀ factors, no square root) on M̂⁻¹ and Σ_u
themselves: F_k and Q_k are never formed, their blocks being applied where they are (identity,
T, T²/2 M̂⁻¹ …), and only P's upper triangle is updated. They agree with the numpy path to
rounding (1e-10 of each array's scale over 5000 steps, checked in the tests), not to the last
bit (another order of the sums). Built with ``-O3``, which vectorizes the row loops (gcc's
-O2 does not at these sizes); the figures are ``workbench bench kalman``'s (README).

Numpy's batched ``inv`` and ``solve`` of 6 × 6 matrices cost about 1 µs per matrix in call
overhead: :func:`mass_inverse` makes M̂⁻¹ and a = M̂⁻¹ drive in one pass (Gauss–Jordan,
partial pivoting), :func:`diagonal_congruence` φ diag(w) φᵀ for Σ_u.
"""

from __future__ import annotations

import ctypes
import functools

import numpy as np

from filters.errors import DimensionError, ToolchainError
from identification.toolchain import COMPILE_FLAGS, build_library, compiler_available

SOURCE = r"""
#include <math.h>
#include <stdlib.h>
#include <string.h>

/* Covariance pass on the model's structure (module docstring): F_k = I + the blocks of
 * M = minv_k (T I, T²/2 M, T M; with blocks 4 also T³/6 M, T²/2 M, T I), Q_k = G Σ_k Gᵀ + the
 * random walk's block, G = [T²/2 M; T M; 0 …]. minv, sigma: (count-1, n, n) M̂⁻¹ and Σ_u of
 * samples 0 .. count-2; r: (n); p: (d, d) P of sample 0 in, of the last sample out. Writes rows
 * 1 .. count-1 of gains (count, d, n), diag (count, d), innov (count, n, n) and, when not NULL,
 * kept (count, d, d). H = [I_n 0]. Returns 0, -1 when out of memory, or k when S_k is not
 * positive definite. */
#if defined(__GNUC__)
#define SPECIALIZED static inline __attribute__((always_inline))
#else
#define SPECIALIZED static inline
#endif

SPECIALIZED int covariance_body(long long count, const long long n, const long long blocks,
                                double t, double qtau, const double* minv, const double* sigma,
                                const double* r, double* p, double* gains, double* diag,
                                double* innov, double* kept) {
  const long long d = blocks * n, driven = blocks - 2; /* blocks 2 (and 3) enter through M */
  const double c2 = t * t / 2, c3 = t * t * t / 6;
  /* cm[i][l - 2]: the coefficient of M in F's block (i, l), i = 0, 1. */
  const double cm[2][2] = {{c2, c3}, {t, c2}};
  double *a = malloc(sizeof(double) * d * d), *prior = malloc(sizeof(double) * d * d);
  double *x = malloc(sizeof(double) * d * d), *mp = malloc(sizeof(double) * 2 * n * d);
  double *am = malloc(sizeof(double) * 2 * d * n), *w = malloc(sizeof(double) * 2 * n * n);
  double *s = malloc(sizeof(double) * n * n), *kt = malloc(sizeof(double) * n * d);
  long long k, i, j, l, m, b;
  int status = 0;
  if (!a || !prior || !x || !mp || !am || !w || !s || !kt) { status = -1; goto done; }
  for (k = 1; k < count && status == 0; ++k) {
    const double *mk = minv + (k - 1) * n * n, *sk = sigma + (k - 1) * n * n;
    double* gk = gains + k * d * n;
    /* A = F P: row block i is P_i + (T P_1 | T P_3) + Σ_l cm[i][l] (M P_l), P_l row block l. */
    for (b = 0; b < driven; ++b)
      for (i = 0; i < n; ++i) {
        double* out = mp + (b * n + i) * d;
        for (j = 0; j < d; ++j) out[j] = 0.0;
        for (m = 0; m < n; ++m) {
          const double factor = mk[i * n + m], *row = p + ((2 + b) * n + m) * d;
          for (j = 0; j < d; ++j) out[j] += factor * row[j];
        }
      }
    for (i = 0; i < d; ++i) {
      const long long block = i / n, row = i % n;
      double* out = a + i * d;
      memcpy(out, p + i * d, sizeof(double) * d);
      if (block == 0) {
        const double* next = p + (n + row) * d;
        for (j = 0; j < d; ++j) out[j] += t * next[j];
      }
      if (block == 2 && blocks == 4) {
        const double* next = p + (3 * n + row) * d;
        for (j = 0; j < d; ++j) out[j] += t * next[j];
      }
      if (block < 2)
        for (b = 0; b < driven; ++b) {
          const double factor = cm[block][b], *driven_row = mp + (b * n + row) * d;
          for (j = 0; j < d; ++j) out[j] += factor * driven_row[j];
        }
    }
    /* P⁻ = A Fᵀ + Q: column block j is A_j + (T A_1 | T A_3) + Σ_l cm[j][l] (A_l Mᵀ). */
    for (b = 0; b < driven; ++b)
      for (i = 0; i < d; ++i)
        for (j = 0; j < n; ++j) {
          double acc = 0.0;
          for (m = 0; m < n; ++m) acc += a[i * d + (2 + b) * n + m] * mk[j * n + m];
          am[(b * d + i) * n + j] = acc;
        }
    for (i = 0; i < d; ++i) {
      double* out = prior + i * d;
      const double* in = a + i * d;
      memcpy(out, in, sizeof(double) * d);
      for (j = 0; j < n; ++j) out[j] += t * in[n + j];
      if (blocks == 4)
        for (j = 0; j < n; ++j) out[2 * n + j] += t * in[3 * n + j];
      for (b = 0; b < driven; ++b) {
        const double* product = am + (b * d + i) * n;
        for (j = 0; j < n; ++j) out[j] += cm[0][b] * product[j];
        for (j = 0; j < n; ++j) out[n + j] += cm[1][b] * product[j];
      }
    }
    /* Q: W = M Σ Mᵀ on blocks 0, 1 (times T²/2 or T each side), q_τ on the driven blocks. */
    for (i = 0; i < n; ++i)
      for (j = 0; j < n; ++j) {
        double acc = 0.0;
        for (m = 0; m < n; ++m) acc += mk[i * n + m] * sk[m * n + j];
        w[i * n + j] = acc;
      }
    for (i = 0; i < n; ++i)
      for (j = 0; j < n; ++j) {
        double acc = 0.0;
        for (m = 0; m < n; ++m) acc += w[i * n + m] * mk[j * n + m];
        w[n * n + i * n + j] = acc;
      }
    {
      const double c[2] = {c2, t};
      long long bi, bj;
      for (bi = 0; bi < 2; ++bi)
        for (bj = 0; bj < 2; ++bj)
          for (i = 0; i < n; ++i)
            for (j = 0; j < n; ++j)
              prior[(bi * n + i) * d + bj * n + j] += c[bi] * c[bj] * w[n * n + i * n + j];
    }
    for (i = 0; i < n; ++i) {
      if (blocks == 3) {
        prior[(2 * n + i) * d + 2 * n + i] += qtau * t;
      } else {
        prior[(2 * n + i) * d + 2 * n + i] += qtau * t * t * t / 3;
        prior[(2 * n + i) * d + 3 * n + i] += qtau * t * t / 2;
        prior[(3 * n + i) * d + 2 * n + i] += qtau * t * t / 2;
        prior[(3 * n + i) * d + 3 * n + i] += qtau * t;
      }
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
    /* K^T = S^-1 prior[:n, :]: L, D, then L^T solved row by row of K^T (n × d). */
    for (i = 0; i < n; ++i) {
      double* out = kt + i * d;
      memcpy(out, prior + i * d, sizeof(double) * d);
      for (l = 0; l < i; ++l) {
        const double factor = s[i * n + l], *done_row = kt + l * d;
        for (j = 0; j < d; ++j) out[j] -= factor * done_row[j];
      }
    }
    for (i = 0; i < n; ++i)
      for (j = 0; j < d; ++j) kt[i * d + j] /= s[i * n + i];
    for (i = n - 1; i >= 0; --i) {
      double* out = kt + i * d;
      for (l = i + 1; l < n; ++l) {
        const double factor = s[l * n + i], *done_row = kt + l * d;
        for (j = 0; j < d; ++j) out[j] -= factor * done_row[j];
      }
    }
    for (i = 0; i < d; ++i)
      for (j = 0; j < n; ++j) gk[i * n + j] = kt[j * d + i];
    /* Joseph form: X = P⁻ - K P⁻[:n, :] and P = X + U K^T with U = K R - X[:, :n]; X is made
     * where P needs it (columns j < n, and j >= i), P's upper triangle and its mirror. */
    for (i = 0; i < d; ++i) {
      const long long from = i < n ? n : i;
      double* out = x + i * d;
      for (j = 0; j < n; ++j) out[j] = prior[i * d + j];
      for (j = from; j < d; ++j) out[j] = prior[i * d + j];
      for (l = 0; l < n; ++l) {
        const double factor = gk[i * n + l], *row = prior + l * d;
        for (j = 0; j < n; ++j) out[j] -= factor * row[j];
        for (j = from; j < d; ++j) out[j] -= factor * row[j];
      }
    }
    for (i = 0; i < d; ++i) {
      double* out = p + i * d;
      for (j = i; j < d; ++j) out[j] = x[i * d + j];
      for (l = 0; l < n; ++l) {
        const double factor = gk[i * n + l] * r[l] - x[i * d + l], *row = kt + l * d;
        for (j = i; j < d; ++j) out[j] += factor * row[j];
      }
      for (j = i + 1; j < d; ++j) p[j * d + i] = out[j];
    }
    for (i = 0; i < d; ++i) diag[k * d + i] = p[i * d + i];
    if (kept) memcpy(kept + k * d * d, p, sizeof(double) * d * d);
  }
done:
  free(a); free(prior); free(x); free(mp); free(am); free(w); free(s); free(kt);
  return status;
}

/* The body with the arm sizes of most robots (6 and 7 axes) as constants, which the compiler
 * unrolls and vectorizes; any other size runs the general one. */
int kalman_covariance(long long count, long long n, long long blocks, double t, double qtau,
                      const double* minv, const double* sigma, const double* r, double* p,
                      double* gains, double* diag, double* innov, double* kept) {
#define KALMAN_SIZE(N, B)                                                                 \
  if (n == N && blocks == B)                                                              \
    return covariance_body(count, N, B, t, qtau, minv, sigma, r, p, gains, diag, innov, kept);
  KALMAN_SIZE(6, 3)
  KALMAN_SIZE(6, 4)
  KALMAN_SIZE(7, 3)
  KALMAN_SIZE(7, 4)
#undef KALMAN_SIZE
  return covariance_body(count, n, blocks, t, qtau, minv, sigma, r, p, gains, diag, innov, kept);
}

/* Inverse mass and free acceleration of each sample: minv = M⁻¹ by Gauss–Jordan elimination
 * of [M | I] with partial pivoting, each row's multiple of the pivot row taken as an LU
 * factorization takes it (a_ic / a_cc, exact for a row equal to the pivot row), the rows
 * divided by their pivots at the end; acc = minv drive. mass, minv: (count, n, n); drive, acc:
 * (count, n). Returns 0, -1 when out of memory, or k + 1 when M_k has a zero pivot. */
int mass_inverse(long long count, long long n, const double* mass, const double* drive,
                 double* minv, double* acc) {
  const long long width = 2 * n;
  double* aug = malloc(sizeof(double) * (n * width + 1));
  long long k, i, j, c;
  int status = 0;
  if (!aug) return -1;
  for (k = 0; k < count && status == 0; ++k) {
    const double *mk = mass + k * n * n, *dk = drive + k * n;
    double *ik = minv + k * n * n, *ak = acc + k * n;
    for (i = 0; i < n; ++i)
      for (j = 0; j < n; ++j) {
        aug[i * width + j] = mk[i * n + j];
        aug[i * width + n + j] = i == j ? 1.0 : 0.0;
      }
    for (c = 0; c < n; ++c) {
      long long pivot = c;
      for (i = c + 1; i < n; ++i)
        if (fabs(aug[i * width + c]) > fabs(aug[pivot * width + c])) pivot = i;
      if (aug[pivot * width + c] == 0.0) { status = (int)(k + 1); break; }
      if (pivot != c)
        for (j = 0; j < width; ++j) {
          const double swap = aug[c * width + j];
          aug[c * width + j] = aug[pivot * width + j];
          aug[pivot * width + j] = swap;
        }
      for (i = 0; i < n; ++i) {
        const double factor = aug[i * width + c] / aug[c * width + c];
        if (i == c || factor == 0.0) continue;
        for (j = c; j < width; ++j) aug[i * width + j] -= factor * aug[c * width + j];
      }
    }
    if (status) break;
    for (i = 0; i < n; ++i) {
      const double diagonal = aug[i * width + i];
      double total = 0.0;
      for (j = 0; j < n; ++j) {
        ik[i * n + j] = aug[i * width + n + j] / diagonal;
        total += ik[i * n + j] * dk[j];
      }
      ak[i] = total;
    }
  }
  free(aug);
  return status;
}

/* out_k = phi_k diag(w) phi_kᵀ of each sample; phi (count, n, nb), out (count, n, n). Each
 * entry is a dot product of (phi_i w) and phi_j in four interleaved partial sums, so that no
 * addition waits on the one before. Returns 0, or -1 when out of memory. */
int diagonal_congruence(long long count, long long n, long long nb, const double* phi,
                        const double* w, double* out) {
  double* scaled = malloc(sizeof(double) * (n * nb + 1));
  long long k, i, j, m;
  if (!scaled) return -1;
  for (k = 0; k < count; ++k) {
    const double* pk = phi + k * n * nb;
    double* ok = out + k * n * n;
    for (i = 0; i < n; ++i)
      for (m = 0; m < nb; ++m) scaled[i * nb + m] = pk[i * nb + m] * w[m];
    for (i = 0; i < n; ++i)
      for (j = i; j < n; ++j) {
        const double *left = scaled + i * nb, *right = pk + j * nb;
        double part[4] = {0.0, 0.0, 0.0, 0.0};
        for (m = 0; m + 3 < nb; m += 4) {
          part[0] += left[m] * right[m];
          part[1] += left[m + 1] * right[m + 1];
          part[2] += left[m + 2] * right[m + 2];
          part[3] += left[m + 3] * right[m + 3];
        }
        for (; m < nb; ++m) part[0] += left[m] * right[m];
        ok[i * n + j] = ok[j * n + i] = (part[0] + part[1]) + (part[2] + part[3]);
      }
  }
  free(scaled);
  return 0;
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
    library = ctypes.CDLL(str(build_library(SOURCE, label="kalman", flags=(*COMPILE_FLAGS, "-O3"))))
    library.kalman_covariance.restype = ctypes.c_int
    library.kalman_covariance.argtypes = (
        [ctypes.c_longlong] * 3 + [ctypes.c_double] * 2 + [ctypes.c_void_p] * 8
    )
    library.mass_inverse.restype = ctypes.c_int
    library.mass_inverse.argtypes = [ctypes.c_longlong] * 2 + [ctypes.c_void_p] * 4
    library.diagonal_congruence.restype = ctypes.c_int
    library.diagonal_congruence.argtypes = [ctypes.c_longlong] * 3 + [ctypes.c_void_p] * 3
    library.kalman_states.restype = None
    library.kalman_states.argtypes = (
        [ctypes.c_longlong] * 4 + [ctypes.c_double] + [ctypes.c_void_p] * 6
    )
    return library


def _pointer(array: np.ndarray | None):
    return None if array is None else array.ctypes.data


def covariance_pass(design, minv, sigma, r, p, gains, diagonal, innovation, kept) -> None:
    """Rows 1 … of the covariance pass into the given arrays; ``p`` in, the last P out.

    F_k and Q_k are not formed: the kernel applies their blocks of M̂⁻¹ (and Σ_u) directly, as
    :meth:`KalmanDesign.transition` and :meth:`KalmanDesign.process_noise` lay them out.

    Parameters
    ----------
    design : workbench.detection.kalman.KalmanDesign
        Blocks, T and q_τ.
    minv, sigma : numpy.ndarray
        (N − 1, n, n) M̂⁻¹ and Σ_u of samples 0 … N − 2.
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
    count, n = gains.shape[0], gains.shape[2]
    arrays = [np.ascontiguousarray(a, dtype=float) for a in (minv, sigma, r)]
    status = _library().kalman_covariance(
        count, n, design.blocks, design.ts, design.intensity, *(a.ctypes.data for a in arrays),
        p.ctypes.data, gains.ctypes.data, diagonal.ctypes.data, innovation.ctypes.data,
        _pointer(kept),
    )  # fmt: skip
    if status < 0:
        raise ToolchainError("the Kalman covariance kernel could not allocate its scratch")
    if status > 0:
        raise DimensionError(f"the Kalman filter's S_{status} is not positive definite")


def mass_inverse(mass: np.ndarray, drive: np.ndarray) -> tuple[np.ndarray, np.ndarray] | None:
    """M̂⁻¹ and a = M̂⁻¹ drive of each sample (Gauss–Jordan elimination, partial pivoting).

    Parameters
    ----------
    mass : numpy.ndarray
        (N, n, n) M̂.
    drive : numpy.ndarray
        (N, n) the torque that accelerates the arm (N·m).

    Returns
    -------
    tuple of numpy.ndarray or None
        (N, n, n) M̂⁻¹ and (N, n) a; None when some M̂_k has an exactly zero pivot (the caller
        then takes numpy's inverse, which raises where LAPACK's LU finds M̂_k singular too).

    Raises
    ------
    DimensionError
        When ``mass`` is not (N, n, n) beside an (N, n) ``drive``.
    ToolchainError
        When the kernel cannot be compiled or cannot allocate its scratch.
    """
    mass, drive = (np.ascontiguousarray(a, dtype=float) for a in (mass, drive))
    count, n = drive.shape if drive.ndim == 2 else (-1, -1)
    if mass.shape != (count, n, n):
        raise DimensionError(f"mass inverse: M {mass.shape} beside drive {drive.shape}")
    minv, acceleration = np.empty((count, n, n)), np.empty((count, n))
    status = _library().mass_inverse(
        count, n, mass.ctypes.data, drive.ctypes.data, minv.ctypes.data, acceleration.ctypes.data
    )
    if status < 0:
        raise ToolchainError("the mass-inverse kernel could not allocate its scratch")
    return None if status else (minv, acceleration)


def diagonal_congruence(phi: np.ndarray, weights: np.ndarray, out: np.ndarray) -> None:
    """φ_k diag(w) φ_kᵀ of each sample into ``out``, symmetric.

    Parameters
    ----------
    phi : numpy.ndarray
        (N, n, n_b) regressors.
    weights : numpy.ndarray
        (n_b,) the diagonal.
    out : numpy.ndarray
        (N, n, n), C-contiguous float64, written.

    Raises
    ------
    DimensionError
        When the shapes do not match, or ``out`` is not a writable C-contiguous float64 array.
    ToolchainError
        When the kernel cannot be compiled or cannot allocate its scratch.
    """
    phi, weights = (np.ascontiguousarray(a, dtype=float) for a in (phi, weights))
    count, n, width = phi.shape if phi.ndim == 3 else (-1, -1, -1)
    if weights.shape != (width,) or out.shape != (count, n, n):
        raise DimensionError(f"congruence: φ {phi.shape}, weights {weights.shape}, out {out.shape}")
    if out.dtype != float or not out.flags.c_contiguous or not out.flags.writeable:
        raise DimensionError("congruence: out must be a writable C-contiguous float64 array")
    status = _library().diagonal_congruence(
        count, n, width, phi.ctypes.data, weights.ctypes.data, out.ctypes.data
    )
    if status < 0:
        raise ToolchainError("the congruence kernel could not allocate its scratch")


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
