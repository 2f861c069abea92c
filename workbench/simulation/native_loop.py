"""The closed loop's per-step work in C: quantize, PID, noise, then the FMU's compiled step.

From Python, a step of the closed loop costs the encoder quantization, the PID update of
:class:`workbench.simulation.controller.PIDController` and the driver's step, each a few numpy
or ctypes calls of 1–3 µs, together three to four times the plant's own ``fmi2DoStep``. This
module runs blocks of steps in one C call: for each step k of the block, the same arithmetic
as the Python loop (module docstrings of :mod:`workbench.simulation.controller` and
:mod:`workbench.simulation.sensors`) written per axis,

    q_meas = κ·rint(q/κ),  e = q_ref − q_meas,
    D = a D_prev + c (e − e_prev),   v = k_p e + I + k_d D,   τ = clip(v, ±τ_max),
    I ← I + k_i ts e + (ts/T_t)(τ − v),   τ ← τ + noise,

then the FMU step through the driver's compiled stepper
(:attr:`fmus.driver.FMUDriver.native_step`). A step whose FMU call does not return OK ends the
block with its code, which the driver turns into a warning or an error. The sums are written in
the order of the formulas (no fused multiply-add: ISO C99, as compiled), so the loop gives the
same numbers on every x86-64 machine, where the numpy path's matrix product depends on the BLAS
kernel. Each step agrees with the numpy path to rounding; on a whole run with ideal encoders the
torques agree to ~3e-14 relative (a test), while with quantized encoders a rounding difference
can, after thousands of steps, move one reading by one encoder step, and the runs then differ
by what a one-count change makes of a closed loop.
"""

from __future__ import annotations

import ctypes
import functools

import numpy as np

from filters.errors import DimensionError
from identification.toolchain import build_library, c_compiler
from workbench.simulation.controller import PIDGains, derivative_coefficients

SOURCE = r"""
#include <math.h>
typedef int (*Step)(const void*, long);
typedef struct {
  long n;
  const double *kp, *ki, *kd, *tau_max, *aw;  /* per axis; aw = ts/T_t */
  double a, c, ts;                            /* derivative filter D = a D_prev + c Δe */
  int saturated, started;
  double *integral, *derivative, *error;      /* state per axis: I, D_prev, e_prev */
  const double* reference; long reference_stride;
  const double* measured_all; long measured_all_stride;  /* the plant's position outputs */
  double* measured;                           /* (N, n) q_meas, written */
  double resolution;
  double* torques; long torque_stride;        /* the driver's input rows, τ written */
  const double* noise;                        /* (N, n) or NULL */
} Loop;

__attribute__((visibility("default")))
long loop_steps(Loop* L, long k0, long k1, const void* step_address, const void* stepper) {
  Step step = (Step)step_address;
  long k, j, n = L->n;
  for (k = k0; k < k1; ++k) {
    const double* plant = L->measured_all + k * L->measured_all_stride;
    const double* reference = L->reference + k * L->reference_stride;
    double* measured = L->measured + k * n;
    double* torque = L->torques + k * L->torque_stride;
    int code;
    for (j = 0; j < n; ++j) {
      double e, d, v, tau;
      measured[j] = L->resolution > 0 ? L->resolution * rint(plant[j] / L->resolution)
                                      : plant[j];
      e = reference[j] - measured[j];
      if (!L->started) L->error[j] = e;
      d = L->a * L->derivative[j] + L->c * (e - L->error[j]);
      v = L->kp[j] * e + L->integral[j] + L->kd[j] * d;
      tau = v;
      if (L->saturated) tau = v > L->tau_max[j] ? L->tau_max[j]
                            : (v < -L->tau_max[j] ? -L->tau_max[j] : v);
      L->integral[j] += L->ki[j] * L->ts * e;
      if (L->saturated) L->integral[j] += L->aw[j] * (tau - v);
      L->derivative[j] = d;
      L->error[j] = e;
      torque[j] = L->noise ? tau + L->noise[k * n + j] : tau;
    }
    L->started = 1;
    code = step(stepper, k);
    if (code) return (long)code * (1L << 32) + k;  /* the code and the step it stopped at */
  }
  return -1;
}
"""

FLAGS = ("-O2", "-shared", "-fPIC", "-std=c99", "-fvisibility=hidden")


class _LoopState(ctypes.Structure):
    _fields_ = [
        ("n", ctypes.c_long),
        *[(name, ctypes.c_void_p) for name in ("kp", "ki", "kd", "tau_max", "aw")],
        ("a", ctypes.c_double),
        ("c", ctypes.c_double),
        ("ts", ctypes.c_double),
        ("saturated", ctypes.c_int),
        ("started", ctypes.c_int),
        *[(name, ctypes.c_void_p) for name in ("integral", "derivative", "error")],
        ("reference", ctypes.c_void_p),
        ("reference_stride", ctypes.c_long),
        ("measured_all", ctypes.c_void_p),
        ("measured_all_stride", ctypes.c_long),
        ("measured", ctypes.c_void_p),
        ("resolution", ctypes.c_double),
        ("torques", ctypes.c_void_p),
        ("torque_stride", ctypes.c_long),
        ("noise", ctypes.c_void_p),
    ]


@functools.cache
def _function():
    compiler = c_compiler()
    if compiler is None:
        return None
    library = ctypes.CDLL(str(build_library(SOURCE, label="closed_loop", flags=FLAGS)))
    function = library.loop_steps
    function.restype = ctypes.c_long
    function.argtypes = [ctypes.c_void_p, ctypes.c_long, ctypes.c_long] + [ctypes.c_void_p] * 2
    return function


class NativeLoop:
    """Blocks of closed-loop steps in one C call each (module docstring).

    Parameters
    ----------
    gains : PIDGains
        Gains and limits.
    ts : float
        Sampling time (s).
    arrays : dict of numpy.ndarray
        ``reference`` (N, n) q_ref; ``measured_all`` (N + 1, ·) view of the plant's position
        outputs; ``measured`` (N, n) receiving q_meas; ``torques`` (N, ·) view of the driver's
        torque inputs; ``noise`` (N, n) or None. Row strides may exceed n; columns are unit-strided.
    resolution : float
        κ of the fed-back encoder (rad).
    """

    def __init__(self, gains: PIDGains, *, ts: float, arrays: dict, resolution: float):
        self._function = _function()
        n = gains.n
        a, c = derivative_coefficients(gains, ts)
        self._keep = {  # the buffers the C structure points into, alive with it
            "kp": np.ascontiguousarray(gains.kp, dtype=float),
            "ki": np.ascontiguousarray(gains.ki, dtype=float),
            "kd": np.ascontiguousarray(gains.kd, dtype=float),
            "tau_max": np.ascontiguousarray(gains.tau_max, dtype=float),
            "aw": np.ascontiguousarray(ts / gains.tracking_time, dtype=float),
            "integral": np.zeros(n),
            "derivative": np.zeros(n),
            "error": np.zeros(n),
            **arrays,
        }
        for name in ("reference", "measured_all", "torques", "measured", "noise"):
            array = self._keep.get(name)
            if array is not None and (array.dtype != float or array.strides[1] != 8):
                raise DimensionError(f"{name}: float64 rows with unit-strided columns expected")
        keep = self._keep
        self._state = _LoopState(
            n=n,
            **{name: keep[name].ctypes.data for name in ("kp", "ki", "kd", "tau_max", "aw")},
            a=a,
            c=c,
            ts=ts,
            saturated=int(np.any(np.isfinite(gains.tau_max))),
            started=0,
            **{name: keep[name].ctypes.data for name in ("integral", "derivative", "error")},
            reference=keep["reference"].ctypes.data,
            reference_stride=keep["reference"].strides[0] // 8,
            measured_all=keep["measured_all"].ctypes.data,
            measured_all_stride=keep["measured_all"].strides[0] // 8,
            measured=keep["measured"].ctypes.data,
            resolution=float(resolution),
            torques=keep["torques"].ctypes.data,
            torque_stride=keep["torques"].strides[0] // 8,
            noise=None if keep.get("noise") is None else keep["noise"].ctypes.data,
        )

    @staticmethod
    def available() -> bool:
        """Whether a C compiler can build the loop.

        Returns
        -------
        bool
            True when the library is (or can be) compiled.
        """
        return _function() is not None

    def steps(self, k0: int, k1: int, step: tuple[int, int]) -> tuple[int, int] | None:
        """Run steps k0 … k1 − 1; stop at the first FMU call that does not return OK.

        Parameters
        ----------
        k0, k1 : int
            The block of steps.
        step : tuple of int
            :attr:`fmus.driver.FMUDriver.native_step`.

        Returns
        -------
        tuple of int or None
            (code, k) of the step that stopped the block (its torque was sent), or None.
        """
        stopped = self._function(ctypes.addressof(self._state), k0, k1, *step)
        if stopped < 0:
            return None
        return stopped >> 32, stopped & 0xFFFFFFFF
