"""The detector FMU's FMI 3.0 co-simulation layer (FMI 3.0 standard, sections 2.2–2.3, 4.2).

Written from the FMI 3.0 standard (Modelica Association, 2022, https://fmi-standard.org/docs/3.0/).
Value references are unique across types (2.4.7): the Float64 ones of :mod:`fmus.detector_io`
(inputs, ``r[j]``, ``threshold[j]``, ``k`` = K), then the Int32 parameter ``persistence`` = K + 1,
the Boolean outputs ``alarm[j]`` = K + 1 + j and ``alarm`` = K + n + 2 (any axis), and the
independent ``time`` = K + n + 3. With array variables (2.4.7.4 "Dimension") each per-axis
Float64 block is one variable whose value reference is its first element's and stands for its n
values; the Boolean alarms stay scalars (an array ``alarm`` would take the name of the any-axis
output ``alarm``).
``fmi3DoStep`` at t_k takes the inputs set at t_k as sample k, as the FMI 2.0 layer does. The
platform types, the stubs of every function not provided (:mod:`fmus.fmi3_stubs`), their errors
and the out-arguments of ``fmi3DoStep`` are the plant FMU's (:mod:`fmus.fmi3_source`).
"""

from __future__ import annotations

from fmus.detector_io import DETECTOR_IO
from fmus.fmi3_life_cycle_source import FMI3_INSTANTIATION, FMI3_STEP_RESULTS
from fmus.fmi3_source import FMI3_TYPES, fmi3_unsupported
from fmus.fmi3_stubs import fmi3_stubs

PROVIDED = ("fmi3GetInt32", "fmi3SetInt32", "fmi3GetBoolean")
"""The stubbable functions the detector FMU defines itself."""

_INSTANCE = r"""
#define VR_PERSISTENCE (VR_K + 1)
#define VR_ALARM (VR_K + 2)
#define VR_ANY (VR_ALARM + N_AXES)
#define VR_TIME (VR_ANY + 1)
typedef struct {
  DetectorIO io;
  fmi3LogMessageCallback log_callback;
  fmi3InstanceEnvironment environment;
  int logging;
} Instance;

static fmi3Status fail(Instance* p, fmi3Status status, const char* text) {
  if (p->log_callback && (p->logging || status > fmi3Warning))
    p->log_callback(p->environment, status, "logStatusError", text);
  if (status >= fmi3Error) p->io.mode = MODE_ERROR;
  return status;
}

"""

_VARIABLES = r"""
/* Values behind a reference: n for a per-axis array variable (its first element's reference),
   0 for its other elements (not declared: refused), else 1. */
static size_t values_of(fmi3ValueReference vr, fmi3ValueReference first, fmi3ValueReference end) {
#if ARRAY_VARIABLES
  if (vr >= first && vr < end) return (vr - first) % N_AXES == 0 ? N_AXES : 0;
#endif
  (void)first; (void)end;
  return vr == VR_TIME || vr < VR_PERSISTENCE || (vr >= VR_ALARM && vr <= VR_ANY) ? 1 : 0;
}

static int counts_match(const fmi3ValueReference vr[], size_t nvr, size_t nValues,
                        fmi3ValueReference first, fmi3ValueReference end) {
  size_t i, total = 0;
  for (i = 0; i < nvr; ++i) {
    size_t count = values_of(vr[i], first, end);
    if (!count) return 0;
    total += count;
  }
  return total == nValues;
}

FMI3_EXPORT fmi3Status fmi3GetFloat64(fmi3Instance instance, const fmi3ValueReference vr[],
                                      size_t nvr, fmi3Float64 values[], size_t nValues) {
  Instance* p = (Instance*)instance;
  size_t i, e, k = 0;
  if (!counts_match(vr, nvr, nValues, 0, VR_K))
    return fail(p, fmi3Error, "fmi3GetFloat64: a reference of no Float64 variable, or nValues "
                              "is not the number of values referenced");
  for (i = 0; i < nvr; ++i)
    for (e = 0; e < values_of(vr[i], 0, VR_K); ++e, ++k)
      if (vr[i] == VR_TIME) values[k] = p->io.time;
      else if (io_get_real(&p->io, vr[i] + (fmi3ValueReference)e, &values[k]))
        return fail(p, fmi3Error, "fmi3GetFloat64: no Float64 variable of this reference");
  return fmi3OK;
}

FMI3_EXPORT fmi3Status fmi3SetFloat64(fmi3Instance instance, const fmi3ValueReference vr[],
                                      size_t nvr, const fmi3Float64 values[], size_t nValues) {
  Instance* p = (Instance*)instance;
  size_t i, e, k = 0;
  if (!counts_match(vr, nvr, nValues, 0, VR_K))
    return fail(p, fmi3Error, "fmi3SetFloat64: a reference of no Float64 variable, or nValues "
                              "is not the number of values referenced");
  for (i = 0; i < nvr; ++i)
    for (e = 0; e < values_of(vr[i], 0, VR_K); ++e, ++k)
      if (io_set_real(&p->io, vr[i] + (fmi3ValueReference)e, values[k]))
        return fail(p, fmi3Error,
                    "fmi3SetFloat64: not an input, or k (> 0) after initialization");
  return fmi3OK;
}

FMI3_EXPORT fmi3Status fmi3GetInt32(fmi3Instance instance, const fmi3ValueReference vr[],
                                    size_t nvr, fmi3Int32 values[], size_t nValues) {
  Instance* p = (Instance*)instance;
  size_t i;
  if (nValues != nvr) return fail(p, fmi3Error, "fmi3GetInt32: nValues != nValueReferences");
  for (i = 0; i < nvr; ++i) {
    if (vr[i] != VR_PERSISTENCE) return fail(p, fmi3Error, "fmi3GetInt32: only persistence");
    values[i] = p->io.d->persistence;
  }
  return fmi3OK;
}

FMI3_EXPORT fmi3Status fmi3SetInt32(fmi3Instance instance, const fmi3ValueReference vr[],
                                    size_t nvr, const fmi3Int32 values[], size_t nValues) {
  Instance* p = (Instance*)instance;
  size_t i;
  if (nValues != nvr) return fail(p, fmi3Error, "fmi3SetInt32: nValues != nValueReferences");
  for (i = 0; i < nvr; ++i)
    if (vr[i] != VR_PERSISTENCE || io_set_persistence(&p->io, values[i]))
      return fail(p, fmi3Error, "fmi3SetInt32: persistence (>= 1) before initialization only");
  return fmi3OK;
}

FMI3_EXPORT fmi3Status fmi3GetBoolean(fmi3Instance instance, const fmi3ValueReference vr[],
                                      size_t nvr, fmi3Boolean values[], size_t nValues) {
  Instance* p = (Instance*)instance;
  size_t i, k = 0;
  if (!counts_match(vr, nvr, nValues, VR_ALARM, VR_ALARM))
    return fail(p, fmi3Error, "fmi3GetBoolean: a reference of no Boolean variable, or nValues "
                              "is not the number of values referenced");
  for (i = 0; i < nvr; ++i)
    if (vr[i] < VR_ALARM || vr[i] > VR_ANY)
      return fail(p, fmi3Error, "fmi3GetBoolean: no Boolean variable of this reference");
    else
      values[k++] = vr[i] == VR_ANY ? p->io.any : p->io.alarm[vr[i] - VR_ALARM];
  return fmi3OK;
}
"""

_LIFE_CYCLE = r"""
/* ---- common functions and life cycle (FMI 3.0, 2.3.1-2.3.3) ---- */
FMI3_EXPORT const char* fmi3GetVersion(void) { return "3.0"; }

FMI3_EXPORT fmi3Status fmi3SetDebugLogging(fmi3Instance instance, fmi3Boolean loggingOn,
                                           size_t nCategories, const fmi3String categories[]) {
  (void)nCategories; (void)categories;
  ((Instance*)instance)->logging = loggingOn;
  return fmi3OK;
}

"""

_AFTER_INSTANTIATION = r"""  Instance* p = (Instance*)calloc(1, sizeof(Instance));
  (void)instanceName;
  if (!p) return NULL;
  if (!io_open(&p->io)) { free(p); return NULL; }
  p->log_callback = logMessage;
  p->environment = instanceEnvironment;
  p->logging = loggingOn;
  return p;
}

FMI3_EXPORT void fmi3FreeInstance(fmi3Instance instance) {
  Instance* p = (Instance*)instance;
  if (!p) return;
  io_close(&p->io);
  free(p);
}

FMI3_EXPORT fmi3Status fmi3EnterInitializationMode(fmi3Instance instance,
                                                   fmi3Boolean toleranceDefined,
                                                   fmi3Float64 tolerance, fmi3Float64 startTime,
                                                   fmi3Boolean stopTimeDefined,
                                                   fmi3Float64 stopTime) {
  Instance* p = (Instance*)instance;
  (void)toleranceDefined; (void)tolerance; (void)stopTimeDefined; (void)stopTime;
  if (p->io.mode != MODE_INSTANTIATED)
    return fail(p, fmi3Error, "fmi3EnterInitializationMode: not after instantiation");
  p->io.time = startTime;
  p->io.mode = MODE_INITIALIZATION;
  return fmi3OK;
}

FMI3_EXPORT fmi3Status fmi3ExitInitializationMode(fmi3Instance instance) {
  Instance* p = (Instance*)instance;
  if (p->io.mode != MODE_INITIALIZATION)
    return fail(p, fmi3Error, "fmi3ExitInitializationMode: not in Initialization Mode");
  p->io.mode = MODE_STEP;
  return fmi3OK;
}

FMI3_EXPORT fmi3Status fmi3Terminate(fmi3Instance instance) { (void)instance; return fmi3OK; }

FMI3_EXPORT fmi3Status fmi3Reset(fmi3Instance instance) {
  Instance* p = (Instance*)instance;
  io_close(&p->io);
  return io_open(&p->io) ? fmi3OK : fmi3Fatal;
}

"""

_DO_STEP = r"""
FMI3_EXPORT fmi3Status fmi3DoStep(fmi3Instance instance, fmi3Float64 currentCommunicationPoint,
                                  fmi3Float64 communicationStepSize,
                                  fmi3Boolean noSetFMUStatePriorToCurrentPoint,
                                  fmi3Boolean* eventHandlingNeeded,
                                  fmi3Boolean* terminateSimulation, fmi3Boolean* earlyReturn,
                                  fmi3Float64* lastSuccessfulTime) {
  Instance* p = (Instance*)instance;
  (void)noSetFMUStatePriorToCurrentPoint;
  step_results(eventHandlingNeeded, terminateSimulation, earlyReturn, lastSuccessfulTime,
               p->io.time);
  switch (io_step(&p->io, currentCommunicationPoint, communicationStepSize)) {
    case 1: return fail(p, fmi3Error, "fmi3DoStep: not in Step Mode");
    case 2: return fail(p, fmi3Discard, "fmi3DoStep: an input is not finite (step discarded)");
    default: break;
  }
  if (lastSuccessfulTime) *lastSuccessfulTime = p->io.time;
  return fmi3OK;
}
"""


def fmi3_types() -> str:
    """The FMI 3.0 platform types, to open the translation unit (the plant FMU's).

    Returns
    -------
    str
        C source.
    """
    return FMI3_TYPES.format()


def fmi3_layer(*, array_variables: bool) -> str:
    """The FMI 3.0 functions, to follow the wrapper (``detector_*``) in one translation unit.

    Parameters
    ----------
    array_variables : bool
        Each per-axis block is one array variable (its first element's reference).

    Returns
    -------
    str
        The C source: :data:`fmus.detector_io.DETECTOR_IO`, the FMI 3.0 functions, the stubs.
    """
    return (
        f"#define ARRAY_VARIABLES {int(array_variables)}\n"
        + DETECTOR_IO
        + _INSTANCE
        + fmi3_unsupported("Instance").format()
        + _VARIABLES
        + _LIFE_CYCLE
        + FMI3_INSTANTIATION.format().lstrip("\n")
        + _AFTER_INSTANTIATION
        + FMI3_STEP_RESULTS.format()
        + _DO_STEP
        + fmi3_stubs(PROVIDED)
    )
