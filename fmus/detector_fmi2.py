"""The detector FMU's FMI 2.0 co-simulation layer (FMI 2.0 standard, sections 2.1.6–2.1.8, 4.2).

Value references: the Real ones of :mod:`fmus.detector_io`; Boolean outputs ``alarm[j]`` = j − 1
and ``alarm`` = n (any axis); the Integer parameter ``persistence`` = 0. ``fmi2DoStep`` at t_k
takes the inputs set at t_k as sample k and computes its outputs (the detector has no
continuous state: the step size only advances the time). The types, the common functions and
the String accessors are the skeleton's (:mod:`fmus.fmi2_skeleton`).
"""

from __future__ import annotations

from fmus.detector_io import DETECTOR_IO
from fmus.fmi2_skeleton import FMI2_COMMON, empty_accessors

_INSTANCE = r"""
typedef struct {
  DetectorIO io;
  const fmi2CallbackFunctions* callbacks;
  char name[128];
} Instance;

static fmi2Status fail(Instance* p, fmi2Status status, const char* text) {
  if (p->callbacks && p->callbacks->logger)
    p->callbacks->logger(p->callbacks->componentEnvironment, p->name, status, "logStatusError",
                         "%s", text);
  if (status >= fmi2Error) p->io.mode = MODE_ERROR;
  return status;
}

"""

_LIFE_CYCLE = r"""
FMI2_EXPORT fmi2Status fmi2SetDebugLogging(fmi2Component c, fmi2Boolean on, size_t n,
                                           const fmi2String categories[]) {
  (void)c; (void)on; (void)n; (void)categories;
  return fmi2OK;
}

FMI2_EXPORT fmi2Component fmi2Instantiate(fmi2String instanceName, fmi2Type fmuType,
                                          fmi2String fmuGUID, fmi2String location,
                                          const fmi2CallbackFunctions* functions,
                                          fmi2Boolean visible, fmi2Boolean loggingOn) {
  Instance* p;
  (void)location; (void)visible; (void)loggingOn;
  if (!functions || !functions->allocateMemory || !functions->freeMemory) return NULL;
  if (fmuType != fmi2CoSimulation || !fmuGUID || strcmp(fmuGUID, GUID) != 0) return NULL;
  p = (Instance*)functions->allocateMemory(1, sizeof(Instance));
  if (!p) return NULL;
  p->callbacks = functions;
  if (!io_open(&p->io)) { functions->freeMemory(p); return NULL; }
  snprintf(p->name, sizeof p->name, "%s", instanceName ? instanceName : "detector");
  return p;
}

FMI2_EXPORT void fmi2FreeInstance(fmi2Component c) {
  Instance* p = (Instance*)c;
  if (!p) return;
  io_close(&p->io);
  p->callbacks->freeMemory(p);
}

FMI2_EXPORT fmi2Status fmi2SetupExperiment(fmi2Component c, fmi2Boolean a, fmi2Real b,
                                           fmi2Real start, fmi2Boolean e, fmi2Real f) {
  (void)a; (void)b; (void)e; (void)f;
  ((Instance*)c)->io.time = start;
  return fmi2OK;
}

FMI2_EXPORT fmi2Status fmi2EnterInitializationMode(fmi2Component c) {
  ((Instance*)c)->io.mode = MODE_INITIALIZATION;
  return fmi2OK;
}
FMI2_EXPORT fmi2Status fmi2ExitInitializationMode(fmi2Component c) {
  ((Instance*)c)->io.mode = MODE_STEP;
  return fmi2OK;
}
FMI2_EXPORT fmi2Status fmi2Terminate(fmi2Component c) { (void)c; return fmi2OK; }
FMI2_EXPORT fmi2Status fmi2Reset(fmi2Component c) {
  Instance* p = (Instance*)c;
  io_close(&p->io);
  return io_open(&p->io) ? fmi2OK : fmi2Fatal;
}
"""

_VARIABLES = r"""
FMI2_EXPORT fmi2Status fmi2GetReal(fmi2Component c, const fmi2ValueReference vr[], size_t nvr,
                                   fmi2Real value[]) {
  Instance* p = (Instance*)c;
  size_t i;
  for (i = 0; i < nvr; ++i)
    if (io_get_real(&p->io, vr[i], &value[i]))
      return fail(p, fmi2Error, "fmi2GetReal: no Real variable of this value reference");
  return fmi2OK;
}

FMI2_EXPORT fmi2Status fmi2SetReal(fmi2Component c, const fmi2ValueReference vr[], size_t nvr,
                                   const fmi2Real value[]) {
  Instance* p = (Instance*)c;
  size_t i;
  for (i = 0; i < nvr; ++i)
    if (io_set_real(&p->io, vr[i], value[i]))
      return fail(p, fmi2Error, "fmi2SetReal: not an input, or k (> 0) after initialization");
  return fmi2OK;
}

FMI2_EXPORT fmi2Status fmi2GetInteger(fmi2Component c, const fmi2ValueReference vr[], size_t nvr,
                                      fmi2Integer value[]) {
  Instance* p = (Instance*)c;
  size_t i;
  for (i = 0; i < nvr; ++i) {
    if (vr[i] != 0) return fail(p, fmi2Error, "fmi2GetInteger: only persistence (0)");
    value[i] = p->io.d->persistence;
  }
  return fmi2OK;
}

FMI2_EXPORT fmi2Status fmi2SetInteger(fmi2Component c, const fmi2ValueReference vr[], size_t nvr,
                                      const fmi2Integer value[]) {
  Instance* p = (Instance*)c;
  size_t i;
  for (i = 0; i < nvr; ++i)
    if (vr[i] != 0 || io_set_persistence(&p->io, value[i]))
      return fail(p, fmi2Error, "fmi2SetInteger: persistence (>= 1) before initialization only");
  return fmi2OK;
}

FMI2_EXPORT fmi2Status fmi2GetBoolean(fmi2Component c, const fmi2ValueReference vr[], size_t nvr,
                                      fmi2Boolean value[]) {
  Instance* p = (Instance*)c;
  size_t i;
  for (i = 0; i < nvr; ++i) {
    if (vr[i] < N_AXES) value[i] = p->io.alarm[vr[i]];
    else if (vr[i] == N_AXES) value[i] = p->io.any;
    else return fail(p, fmi2Error, "fmi2GetBoolean: no Boolean variable of this reference");
  }
  return fmi2OK;
}

FMI2_EXPORT fmi2Status fmi2SetBoolean(fmi2Component c, const fmi2ValueReference vr[], size_t nvr,
                                      const fmi2Boolean value[]) {
  (void)vr; (void)value;
  return nvr ? fail((Instance*)c, fmi2Error, "fmi2SetBoolean: no Boolean input") : fmi2OK;
}
"""

_STEPPING = r"""
#define UNSUPPORTED(name, args)                                     \
  FMI2_EXPORT fmi2Status name args {                                 \
    return fail((Instance*)c, fmi2Error, #name ": not supported"); \
  }
UNSUPPORTED(fmi2GetFMUstate, (fmi2Component c, fmi2FMUstate* s))
UNSUPPORTED(fmi2SetFMUstate, (fmi2Component c, fmi2FMUstate s))
UNSUPPORTED(fmi2FreeFMUstate, (fmi2Component c, fmi2FMUstate* s))
UNSUPPORTED(fmi2SerializedFMUstateSize, (fmi2Component c, fmi2FMUstate s, size_t* z))
UNSUPPORTED(fmi2SerializeFMUstate, (fmi2Component c, fmi2FMUstate s, fmi2Byte b[], size_t z))
UNSUPPORTED(fmi2DeSerializeFMUstate,
            (fmi2Component c, const fmi2Byte b[], size_t z, fmi2FMUstate* s))
UNSUPPORTED(fmi2GetDirectionalDerivative,
            (fmi2Component c, const fmi2ValueReference u[], size_t nu,
             const fmi2ValueReference k[], size_t nk, const fmi2Real dv[], fmi2Real df[]))
UNSUPPORTED(fmi2SetRealInputDerivatives,
            (fmi2Component c, const fmi2ValueReference v[], size_t n, const fmi2Integer o[],
             const fmi2Real x[]))
UNSUPPORTED(fmi2GetRealOutputDerivatives,
            (fmi2Component c, const fmi2ValueReference v[], size_t n, const fmi2Integer o[],
             fmi2Real x[]))
UNSUPPORTED(fmi2CancelStep, (fmi2Component c))
UNSUPPORTED(fmi2GetStatus, (fmi2Component c, const fmi2StatusKind s, fmi2Status* v))
UNSUPPORTED(fmi2GetIntegerStatus, (fmi2Component c, const fmi2StatusKind s, fmi2Integer* v))
UNSUPPORTED(fmi2GetBooleanStatus, (fmi2Component c, const fmi2StatusKind s, fmi2Boolean* v))
UNSUPPORTED(fmi2GetStringStatus, (fmi2Component c, const fmi2StatusKind s, fmi2String* v))

FMI2_EXPORT fmi2Status fmi2GetRealStatus(fmi2Component c, const fmi2StatusKind s,
                                         fmi2Real* value) {
  Instance* p = (Instance*)c;
  if (s != fmi2LastSuccessfulTime) return fail(p, fmi2Discard, "fmi2GetRealStatus: unknown");
  *value = p->io.time;
  return fmi2OK;
}

FMI2_EXPORT fmi2Status fmi2DoStep(fmi2Component c, fmi2Real t, fmi2Real h, fmi2Boolean keep) {
  Instance* p = (Instance*)c;
  (void)keep;
  switch (io_step(&p->io, t, h)) {
    case 1: return fail(p, fmi2Error, "fmi2DoStep: not initialized");
    case 2: return fail(p, fmi2Discard, "fmi2DoStep: an input is not finite (step discarded)");
    default: return fmi2OK;
  }
}
"""


def fmi2_layer() -> str:
    """The FMI 2.0 functions, to follow the wrapper (``detector_*``) in one translation unit.

    Returns
    -------
    str
        The C source: :data:`fmus.detector_io.DETECTOR_IO`, then the FMI 2.0 functions.
    """
    return (
        DETECTOR_IO
        + _INSTANCE
        + FMI2_COMMON.format()
        + _LIFE_CYCLE
        + _VARIABLES
        + empty_accessors("Instance", ("GetString", "SetString")).format()
        + _STEPPING
    )
