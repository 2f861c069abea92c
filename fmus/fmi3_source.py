"""C source of the plant FMU's FMI 3.0 layer: types, callbacks and variable access.

Written from the FMI 3.0 standard (Modelica Association, 2022, https://fmi-standard.org/docs/3.0/):
the platform types of section 2.2.2 (``fmi3PlatformTypes.h``), the status codes of 2.2.3, the
logging callback of 2.2.4 and variable access of 2.2.6.2; the life cycle, FMU state and
``fmi3DoStep`` follow in :mod:`fmus.fmi3_life_cycle_source`. ``str.format`` templates (braces
doubled) joined by :func:`fmus.wrapper_source.wrapper_source` to the shared model part, whose
``Plant`` structure, value references and ``rk4_step`` they use. Every other function of the
FMI 3.0 API is a stub (:mod:`fmus.fmi3_stubs`).

Value references are unique across types in FMI 3.0 (section 2.4.7): the Float64 blocks keep the
FMI 2.0 layout, then come ``time`` and the Int32 parameters (:data:`VR3_OFFSETS`).
"""

from fmus.fmi3_life_cycle_source import FMI3_LIFE_CYCLE

VR3_OFFSETS = {"time": 2, "substeps": 3, "fault_status": 4}
"""Value references of the FMI 3.0 extras, as offsets from the first fault-injection Float64
(``(q0_block + 1)·n``, which is reserved even without fault injection)."""

FMI3_TYPES = r"""
/* ---- FMI 3.0 platform types and callbacks (FMI 3.0 standard, 2.2.2–2.2.4) ---- */
#include <math.h>
#include <stdbool.h>
#include <stddef.h>
#include <stdint.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

typedef void* fmi3Instance;
typedef void* fmi3InstanceEnvironment;
typedef void* fmi3FMUState;
typedef uint32_t fmi3ValueReference;
typedef float fmi3Float32;
typedef double fmi3Float64;
typedef int8_t fmi3Int8;
typedef uint8_t fmi3UInt8;
typedef int16_t fmi3Int16;
typedef uint16_t fmi3UInt16;
typedef int32_t fmi3Int32;
typedef uint32_t fmi3UInt32;
typedef int64_t fmi3Int64;
typedef uint64_t fmi3UInt64;
typedef bool fmi3Boolean;
typedef char fmi3Char;
typedef const fmi3Char* fmi3String;
typedef uint8_t fmi3Byte;
typedef const fmi3Byte* fmi3Binary;
typedef bool fmi3Clock;
typedef enum {{ fmi3OK, fmi3Warning, fmi3Discard, fmi3Error, fmi3Fatal }} fmi3Status;
typedef enum {{ fmi3Independent, fmi3Constant, fmi3Fixed, fmi3Tunable, fmi3Discrete,
               fmi3Dependent }} fmi3DependencyKind;
typedef enum {{ fmi3IntervalNotYetKnown, fmi3IntervalUnchanged, fmi3IntervalChanged }}
  fmi3IntervalQualifier;
typedef void (*fmi3LogMessageCallback)(fmi3InstanceEnvironment, fmi3Status, fmi3String,
                                       fmi3String);
typedef void (*fmi3IntermediateUpdateCallback)(fmi3InstanceEnvironment, fmi3Float64, fmi3Boolean,
                                               fmi3Boolean, fmi3Boolean, fmi3Boolean,
                                               fmi3Boolean*, fmi3Float64*);
typedef void (*fmi3ClockUpdateCallback)(fmi3InstanceEnvironment);
typedef void (*fmi3LockPreemptionCallback)(void);
typedef void (*fmi3UnlockPreemptionCallback)(void);
#define FMI3_EXPORT __attribute__((visibility("default")))
"""

FMI3_CALLBACKS = r"""  fmi3LogMessageCallback log_callback;
  fmi3InstanceEnvironment environment;
"""

FMI3_LOG = r"""static void log_message(Plant* p, fmi3Status status, const char* category,
                        const char* text) {{
  if (p->log_callback && (p->logging || status > fmi3Warning))
    p->log_callback(p->environment, status, category, text);
}}

"""

_FAIL = r"""
/* ---- FMI 3.0 value references beyond the Float64 blocks (fmus.fmi3_source.VR3_OFFSETS) ---- */
#define ARRAY_VARIABLES {array_variables}
#define VR3_TIME (VR_FAULT_TIME + 2)
#define VR3_SUBSTEPS (VR_FAULT_TIME + 3)
#define VR3_FAULT_STATUS (VR_FAULT_TIME + 4)

static fmi3Status fail(Plant* p, fmi3Status status, const char* text) {{
  log_message(p, status, "logStatusError", text);
  if (status >= fmi3Error) p->s.mode = MODE_ERROR;
  return status;
}}

"""

_VARIABLE_ACCESS = r"""/* ---- variable access (FMI 3.0, 2.2.6.2) ---- */
static double* float64_variable(Plant* p, fmi3ValueReference vr, int* is_output_derivative) {{
  unsigned int block = vr / N_AXES, j = vr % N_AXES;
  *is_output_derivative = 0;
  if (vr == VR3_TIME) return &p->s.time;
#if FAULT_INJECTION
  if (vr == VR_FAULT_TIME) return &p->s.fault_time;
  if (vr == VR_NAN_TIME) return &p->s.nan_time;
#endif
  switch (block) {{
    case VR_TAU_M: return &p->s.tau_m[j];
    case VR_TAU_EXT: return &p->s.tau_ext[j];
    case VR_Q: return &p->s.x[j];
    case VR_QD: return &p->s.x[N_AXES + j];
    case VR_QDD: *is_output_derivative = 1; return &p->s.xdot[N_AXES + j];
#if ELASTIC
    case VR_THETA: return &p->s.x[2 * N_AXES + j];
    case VR_THETAD: return &p->s.x[3 * N_AXES + j];
    case VR_THETADD: *is_output_derivative = 1; return &p->s.xdot[3 * N_AXES + j];
#endif
    case VR_Q0: return &p->s.q0[j];
    default: return NULL;
  }}
}}

/* Values behind a Float64 value reference: N_AXES for a block's array variable (ARRAY_VARIABLES,
   whose reference is its first element's, 2.4.7.4 "Dimension"), 0 for the other references of
   such a block (not declared: refused), else 1. */
static size_t float64_count(fmi3ValueReference vr) {{
#if ARRAY_VARIABLES
  if (vr / N_AXES <= VR_Q0) return vr % N_AXES == 0 ? N_AXES : 0;
#endif
  (void)vr;
  return 1;
}}

static int values_match(const fmi3ValueReference vr[], size_t nvr, size_t nValues) {{
  size_t i, total = 0;
  for (i = 0; i < nvr; ++i) total += float64_count(vr[i]);
  return total == nValues;
}}

FMI3_EXPORT fmi3Status fmi3GetFloat64(fmi3Instance instance, const fmi3ValueReference vr[],
                                      size_t nvr, fmi3Float64 values[], size_t nValues) {{
  Plant* p = (Plant*)instance;
  size_t i, e, k = 0;
  int derivative;
  char text[112];
  if (!values_match(vr, nvr, nValues))
    return fail(p, fmi3Error, "fmi3GetFloat64: nValues is not the number of values referenced");
  for (i = 0; i < nvr; ++i) {{
    if (!float64_count(vr[i])) {{
      snprintf(text, sizeof text,
               "fmi3GetFloat64: no Float64 variable with value reference %u", (unsigned)vr[i]);
      return fail(p, fmi3Error, text);
    }}
    for (e = 0; e < float64_count(vr[i]); ++e, ++k) {{
      fmi3ValueReference r = vr[i] + (fmi3ValueReference)e;
      double* v = float64_variable(p, r, &derivative);
      if (!v) {{
        snprintf(text, sizeof text,
                 "fmi3GetFloat64: no Float64 variable with value reference %u", (unsigned)r);
        return fail(p, fmi3Error, text);
      }}
      if (derivative && p->s.mode == MODE_STEP && current_derivatives(p))
        return fail(p, fmi3Error, "fmi3GetFloat64: the mass matrix is not positive definite");
      values[k] = (derivative && p->s.mode != MODE_STEP) ? 0.0 : *v;
#if FAULT_INJECTION
      if (p->s.mode == MODE_STEP && p->s.time >= p->s.nan_time && r == VR_Q * N_AXES)
        values[k] = NAN;
#endif
    }}
  }}
  return fmi3OK;
}}

FMI3_EXPORT fmi3Status fmi3SetFloat64(fmi3Instance instance, const fmi3ValueReference vr[],
                                      size_t nvr, const fmi3Float64 values[], size_t nValues) {{
  Plant* p = (Plant*)instance;
  size_t i, e, k = 0;
  int derivative;
  char text[112];
  if (!values_match(vr, nvr, nValues))
    return fail(p, fmi3Error, "fmi3SetFloat64: nValues is not the number of values referenced");
  for (i = 0; i < nvr; ++i) {{
    if (!float64_count(vr[i])) {{
      snprintf(text, sizeof text, "fmi3SetFloat64: value reference %u cannot be set now",
               (unsigned)vr[i]);
      return fail(p, fmi3Error, text);
    }}
    for (e = 0; e < float64_count(vr[i]); ++e, ++k) {{
      fmi3ValueReference r = vr[i] + (fmi3ValueReference)e;
      unsigned int block = r / N_AXES;
      double* v = r == VR3_TIME ? NULL : float64_variable(p, r, &derivative);
      int tunable_now =
          block == VR_TAU_M || block == VR_TAU_EXT || p->s.mode <= MODE_INITIALIZATION;
      if (!v || !tunable_now || (block > VR_TAU_EXT && block < VR_Q0)) {{
        snprintf(text, sizeof text, "fmi3SetFloat64: value reference %u cannot be set now",
                 (unsigned)r);
        return fail(p, fmi3Error, text);
      }}
      *v = values[k];
    }}
  }}
  p->s.xdot_valid = 0;
  return fmi3OK;
}}

FMI3_EXPORT fmi3Status fmi3GetInt32(fmi3Instance instance, const fmi3ValueReference vr[],
                                    size_t nvr, fmi3Int32 values[], size_t nValues) {{
  Plant* p = (Plant*)instance;
  size_t i;
  if (nValues < nvr) return fail(p, fmi3Error, "fmi3GetInt32: nValues < nValueReferences");
  for (i = 0; i < nvr; ++i) {{
    if (vr[i] == VR3_SUBSTEPS) values[i] = p->s.substeps;
#if FAULT_INJECTION
    else if (vr[i] == VR3_FAULT_STATUS) values[i] = p->s.fault_status;
#endif
    else return fail(p, fmi3Error, "fmi3GetInt32: unknown value reference");
  }}
  return fmi3OK;
}}

FMI3_EXPORT fmi3Status fmi3SetInt32(fmi3Instance instance, const fmi3ValueReference vr[],
                                    size_t nvr, const fmi3Int32 values[], size_t nValues) {{
  Plant* p = (Plant*)instance;
  size_t i;
  if (nValues < nvr) return fail(p, fmi3Error, "fmi3SetInt32: nValues < nValueReferences");
  if (p->s.mode > MODE_INITIALIZATION)
    return fail(p, fmi3Error, "fmi3SetInt32: parameters are fixed after initialization");
  for (i = 0; i < nvr; ++i) {{
    if (vr[i] == VR3_SUBSTEPS && values[i] >= 1) p->s.substeps = values[i];
#if FAULT_INJECTION
    else if (vr[i] == VR3_FAULT_STATUS) p->s.fault_status = values[i];
#endif
    else return fail(p, fmi3Error, "fmi3SetInt32: unknown value reference or substeps < 1");
  }}
  return fmi3OK;
}}

"""
_UNSUPPORTED = r"""/* Stubs of the functions this FMU does not provide (fmus.fmi3_stubs). */
static fmi3Status unsupported(fmi3Instance instance, const char* function) {{
  char text[160];
  if (!instance) return fmi3Error;
  snprintf(text, sizeof text, "%s: not provided by this co-simulation FMU", function);
  return fail((INSTANCE*)instance, fmi3Error, text);
}}

static fmi3Status no_variables(fmi3Instance instance, size_t nvr, const char* function) {{
  return nvr ? unsupported(instance, function) : fmi3OK;
}}

"""


def fmi3_unsupported(instance: str) -> str:
    """``unsupported`` and ``no_variables``, the errors of the stubs (:mod:`fmus.fmi3_stubs`).

    Parameters
    ----------
    instance : str
        The C type of the layer's instance (``Plant``, ``Instance``), whose ``fail`` they call.

    Returns
    -------
    str
        A ``str.format`` template (braces doubled).
    """
    return _UNSUPPORTED.replace("INSTANCE", instance)


FMI3_VARIABLE_ACCESS = _FAIL + fmi3_unsupported("Plant") + _VARIABLE_ACCESS
"""Value references beyond the Float64 blocks, errors and stubs, and variable access (2.2.6.2):
the ``{array_variables}`` template of the functions that read and write the plant's variables."""

FMI3_FUNCTIONS = FMI3_VARIABLE_ACCESS + FMI3_LIFE_CYCLE
"""Every FMI 3.0 function the plant FMU provides: variable access, then the life cycle
(:data:`fmus.fmi3_life_cycle_source.FMI3_LIFE_CYCLE`)."""
