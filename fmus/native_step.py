"""One compiled call per communication step: set inputs, get outputs, doStep, get outputs.

The four FMI 2.0 calls of :meth:`fmus.driver.FMUDriver.step` cost about 0.5 µs each from Python
through ctypes, more than the plant's own RK4 step. This helper, a few lines of C compiled once
with the system compiler and cached by the hash of its source, compiler and flags
(:func:`identification.compiled.build_library`), makes the same calls through the FMU's
function pointers in one ctypes call. It returns 0, or ``8·call + status`` for the first call
that did not return fmi2OK (calls 1…4 as above); it stops at Discard or worse and finishes the
step on Warning. Without a C compiler the driver keeps its four ctypes calls. A cached library
whose ELF headers do not fit its file (:mod:`fmus.shared_library`) is rebuilt before loading.

``stepper_step3`` makes the same four calls on an FMI 3.0 FMU (``fmi3SetFloat64``,
``fmi3GetFloat64`` with their ``nValues`` argument, ``fmi3DoStep`` with its out-arguments,
FMI 3.0 standard 2.2.6.2 and 4.2.1); a step that asks to terminate the simulation returns
``8·3 + TERMINATE_SIMULATION``.
"""

from __future__ import annotations

import ctypes
import logging

from identification.toolchain import build_library, c_compiler

logger = logging.getLogger(__name__)

SOURCE = r"""
#include <stdbool.h>
#include <stddef.h>
typedef int (*SetGet)(void*, const unsigned int*, size_t, double*);
typedef int (*DoStep)(void*, double, double, int);
typedef int (*SetGet3)(void*, const unsigned int*, size_t, double*, size_t);
typedef int (*DoStep3)(void*, double, double, bool, bool*, bool*, bool*, double*);
typedef struct {
  void* component;
  SetGet set_real, get_real;
  DoStep do_step;
  const unsigned int* input_refs;
  size_t n_inputs, n_input_values;  /* references, and the values behind them (FMI 3 arrays) */
  const unsigned int* output_refs;
  size_t n_outputs, n_output_values;
  double t0, ts;
  double* inputs;
  size_t input_stride;
  double* outputs;
  size_t output_stride;
  int add_external;  /* send tau_m + tau_ext to an FMU without tau_ext inputs */
  double* scratch;
} Stepper;

#define CALL(index, expression)        \
  do {                                  \
    int s = (expression);               \
    if (s) {                            \
      if (!first) first = 8 * (index) + s; \
      if (s > 1) return first;          \
    }                                   \
  } while (0)

__attribute__((visibility("default"))) int stepper_step(const Stepper* p, long k) {
  int first = 0;
  double* in = p->inputs + k * p->input_stride;
  double* out = p->outputs + k * p->output_stride;
  if (p->add_external) {
    size_t j;
    for (j = 0; j < p->n_inputs; ++j) p->scratch[j] = in[j] + in[p->n_inputs + j];
    in = p->scratch;
  }
  CALL(1, p->set_real(p->component, p->input_refs, p->n_inputs, in));
  CALL(2, p->get_real(p->component, p->output_refs, p->n_outputs, out));
  CALL(3, p->do_step(p->component, p->t0 + k * p->ts, p->ts, 1));
  CALL(4, p->get_real(p->component, p->output_refs, p->n_outputs, out + p->output_stride));
  return first;
}

/* The same for FMI 3.0; the Stepper's pointers are then fmi3SetFloat64, fmi3GetFloat64 and
   fmi3DoStep (cast back to their own types before each call). */
__attribute__((visibility("default"))) int stepper_step3(const Stepper* p, long k) {
  int first = 0;
  bool event_needed = false, terminate = false, early_return = false;
  double last_time = 0.0;
  double* in = p->inputs + k * p->input_stride;
  double* out = p->outputs + k * p->output_stride;
  SetGet3 set_float64 = (SetGet3)p->set_real, get_float64 = (SetGet3)p->get_real;
  if (p->add_external) {
    size_t j;
    for (j = 0; j < p->n_input_values; ++j) p->scratch[j] = in[j] + in[p->n_input_values + j];
    in = p->scratch;
  }
  CALL(1, set_float64(p->component, p->input_refs, p->n_inputs, in, p->n_input_values));
  CALL(2, get_float64(p->component, p->output_refs, p->n_outputs, out, p->n_output_values));
  CALL(3, ((DoStep3)p->do_step)(p->component, p->t0 + k * p->ts, p->ts, true, &event_needed,
                                &terminate, &early_return, &last_time));
  if (terminate) return 8 * 3 + 6;
  CALL(4, get_float64(p->component, p->output_refs, p->n_outputs, out + p->output_stride,
                      p->n_output_values));
  return first;
}
"""

CALL_NAMES = {1: "fmi2SetReal", 2: "fmi2GetReal", 3: "fmi2DoStep", 4: "fmi2GetReal"}
CALL_NAMES3 = {1: "fmi3SetFloat64", 2: "fmi3GetFloat64", 3: "fmi3DoStep", 4: "fmi3GetFloat64"}
TERMINATE_SIMULATION = 6
"""Pseudo status of a step after which the FMU set ``terminateSimulation`` (FMI 3.0, 4.2.1)."""
FLAGS = ("-O2", "-shared", "-fPIC", "-std=c99", "-fvisibility=hidden")


class Stepper(ctypes.Structure):
    """The C ``Stepper`` structure of :data:`SOURCE`."""

    _fields_ = [
        ("component", ctypes.c_void_p),
        ("set_real", ctypes.c_void_p),
        ("get_real", ctypes.c_void_p),
        ("do_step", ctypes.c_void_p),
        ("input_refs", ctypes.c_void_p),
        ("n_inputs", ctypes.c_size_t),
        ("n_input_values", ctypes.c_size_t),
        ("output_refs", ctypes.c_void_p),
        ("n_outputs", ctypes.c_size_t),
        ("n_output_values", ctypes.c_size_t),
        ("t0", ctypes.c_double),
        ("ts", ctypes.c_double),
        ("inputs", ctypes.c_void_p),
        ("input_stride", ctypes.c_size_t),
        ("outputs", ctypes.c_void_p),
        ("output_stride", ctypes.c_size_t),
        ("add_external", ctypes.c_int),
        ("scratch", ctypes.c_void_p),
    ]


_LIBRARY: ctypes.CDLL | None = None


def stepper_function():
    """The native FMI 2.0 stepping loop ``stepper_step(const Stepper*, long) -> int``.

    The library is compiled on the first call, never at import, and cached.

    Returns
    -------
    ctypes._CFuncPtr or None
        The function from the cached library, or None when no C compiler is available.
    """
    return _library_function("stepper_step")


def stepper3_function():
    """The native FMI 3.0 stepping loop ``stepper_step3(const Stepper*, long) -> int``.

    Returns
    -------
    ctypes._CFuncPtr or None
        The function from the cached library, or None when no C compiler is available.
    """
    return _library_function("stepper_step3")


def _library_function(name: str):
    global _LIBRARY
    if _LIBRARY is None:
        compiler = c_compiler()
        if compiler is None:
            logger.info("no C compiler: the FMU driver makes four ctypes calls per step")
            return None
        path = build_library(SOURCE, label="fmu_stepper", compiler=compiler, flags=FLAGS)
        _LIBRARY = ctypes.CDLL(str(path))
    function = getattr(_LIBRARY, name)
    function.restype = ctypes.c_int
    function.argtypes = [ctypes.c_void_p, ctypes.c_long]
    return function
