"""The detector FMU's FMI 2.0 co-simulation layer (FMI 2.0 standard, sections 2.1.6–2.1.8, 4.2).

Value references: Real inputs ``q_meas[j]`` = j − 1, ``tau_m[j]`` = n + j − 1 and, elastic,
``theta_meas[j]`` = 2n + j − 1; Real outputs ``r[j]`` = B + j − 1, ``threshold[j]`` = B + n + j − 1
with B = (sides + 1)·n; the Real parameter ``k`` = B + 2n; Boolean outputs ``alarm[j]`` = j − 1
and ``alarm`` = n (any axis); the Integer parameter ``persistence`` = 0. ``fmi2DoStep`` at t_k
takes the inputs set at t_k as sample k and computes its outputs (the detector has no
continuous state: the step size only advances the time).
"""

from __future__ import annotations

FMI2_LAYER = r"""
#define N_IN ((SIDES + 1) * N_AXES)
#define VR_R N_IN
#define VR_THRESHOLD (N_IN + N_AXES)
#define VR_K (N_IN + 2 * N_AXES)
typedef struct {{
  const fmi2CallbackFunctions* callbacks;
  detector_t* d;
  char name[128];
  int mode;  /* 0 instantiated, 1 initialization, 2 step, 3 error */
  double time, inputs[N_IN], r[N_AXES], threshold[N_AXES];
  int alarm[N_AXES], any;
}} Instance;

static fmi2Status fail(Instance* p, fmi2Status status, const char* text) {{
  if (p->callbacks && p->callbacks->logger)
    p->callbacks->logger(p->callbacks->componentEnvironment, p->name, status, "logStatusError",
                         "%s", text);
  if (status >= fmi2Error) p->mode = 3;
  return status;
}}

FMI2_EXPORT const char* fmi2GetTypesPlatform(void) {{ return "default"; }}
FMI2_EXPORT const char* fmi2GetVersion(void) {{ return "2.0"; }}
FMI2_EXPORT fmi2Status fmi2SetDebugLogging(fmi2Component c, fmi2Boolean on, size_t n,
                                           const fmi2String categories[]) {{
  (void)c; (void)on; (void)n; (void)categories;
  return fmi2OK;
}}

FMI2_EXPORT fmi2Component fmi2Instantiate(fmi2String instanceName, fmi2Type fmuType,
                                          fmi2String fmuGUID, fmi2String location,
                                          const fmi2CallbackFunctions* functions,
                                          fmi2Boolean visible, fmi2Boolean loggingOn) {{
  Instance* p;
  (void)location; (void)visible; (void)loggingOn;
  if (!functions || !functions->allocateMemory || !functions->freeMemory) return NULL;
  if (fmuType != fmi2CoSimulation || !fmuGUID || strcmp(fmuGUID, GUID) != 0) return NULL;
  p = (Instance*)functions->allocateMemory(1, sizeof(Instance));
  if (!p) return NULL;
  p->callbacks = functions;
  p->d = detector_new();
  if (!p->d) {{ functions->freeMemory(p); return NULL; }}
  snprintf(p->name, sizeof p->name, "%s", instanceName ? instanceName : "detector");
  return p;
}}

FMI2_EXPORT void fmi2FreeInstance(fmi2Component c) {{
  Instance* p = (Instance*)c;
  if (!p) return;
  detector_free(p->d);
  p->callbacks->freeMemory(p);
}}

FMI2_EXPORT fmi2Status fmi2SetupExperiment(fmi2Component c, fmi2Boolean a, fmi2Real b,
                                           fmi2Real start, fmi2Boolean e, fmi2Real f) {{
  (void)a; (void)b; (void)e; (void)f;
  ((Instance*)c)->time = start;
  return fmi2OK;
}}

FMI2_EXPORT fmi2Status fmi2EnterInitializationMode(fmi2Component c) {{
  ((Instance*)c)->mode = 1;
  return fmi2OK;
}}
FMI2_EXPORT fmi2Status fmi2ExitInitializationMode(fmi2Component c) {{
  ((Instance*)c)->mode = 2;
  return fmi2OK;
}}
FMI2_EXPORT fmi2Status fmi2Terminate(fmi2Component c) {{ (void)c; return fmi2OK; }}
FMI2_EXPORT fmi2Status fmi2Reset(fmi2Component c) {{
  Instance* p = (Instance*)c;
  detector_t* d = p->d;
  const fmi2CallbackFunctions* callbacks = p->callbacks;
  char name[128];
  memcpy(name, p->name, sizeof name);
  memset(p, 0, sizeof *p);
  p->callbacks = callbacks; p->d = d;
  memcpy(p->name, name, sizeof name);
  detector_free(d);
  p->d = detector_new();
  return p->d ? fmi2OK : fmi2Fatal;
}}

static double* real_of(Instance* p, fmi2ValueReference vr) {{
  if (vr < N_IN) return &p->inputs[vr];
  if (vr < VR_THRESHOLD) return &p->r[vr - VR_R];
  if (vr < VR_K) return &p->threshold[vr - VR_THRESHOLD];
  return NULL;
}}

FMI2_EXPORT fmi2Status fmi2GetReal(fmi2Component c, const fmi2ValueReference vr[], size_t nvr,
                                   fmi2Real value[]) {{
  Instance* p = (Instance*)c;
  size_t i;
  for (i = 0; i < nvr; ++i) {{
    double* v = real_of(p, vr[i]);
    if (vr[i] == VR_K) value[i] = p->d->k;
    else if (v) value[i] = *v;
    else return fail(p, fmi2Error, "fmi2GetReal: no Real variable of this value reference");
  }}
  return fmi2OK;
}}

FMI2_EXPORT fmi2Status fmi2SetReal(fmi2Component c, const fmi2ValueReference vr[], size_t nvr,
                                   const fmi2Real value[]) {{
  Instance* p = (Instance*)c;
  size_t i;
  for (i = 0; i < nvr; ++i) {{
    if (vr[i] < N_IN) p->inputs[vr[i]] = value[i];
    else if (vr[i] == VR_K && p->mode < 2 && value[i] > 0.0) detector_set_k(p->d, value[i]);
    else return fail(p, fmi2Error, "fmi2SetReal: not an input, or k (> 0) after initialization");
  }}
  return fmi2OK;
}}

FMI2_EXPORT fmi2Status fmi2GetInteger(fmi2Component c, const fmi2ValueReference vr[], size_t nvr,
                                      fmi2Integer value[]) {{
  Instance* p = (Instance*)c;
  size_t i;
  for (i = 0; i < nvr; ++i) {{
    if (vr[i] != 0) return fail(p, fmi2Error, "fmi2GetInteger: only persistence (0)");
    value[i] = p->d->persistence;
  }}
  return fmi2OK;
}}

FMI2_EXPORT fmi2Status fmi2SetInteger(fmi2Component c, const fmi2ValueReference vr[], size_t nvr,
                                      const fmi2Integer value[]) {{
  Instance* p = (Instance*)c;
  size_t i;
  for (i = 0; i < nvr; ++i) {{
    if (vr[i] != 0 || p->mode >= 2 || value[i] < 1)
      return fail(p, fmi2Error, "fmi2SetInteger: persistence (>= 1) before initialization only");
    detector_set_persistence(p->d, value[i]);
  }}
  return fmi2OK;
}}

FMI2_EXPORT fmi2Status fmi2GetBoolean(fmi2Component c, const fmi2ValueReference vr[], size_t nvr,
                                      fmi2Boolean value[]) {{
  Instance* p = (Instance*)c;
  size_t i;
  for (i = 0; i < nvr; ++i) {{
    if (vr[i] < N_AXES) value[i] = p->alarm[vr[i]];
    else if (vr[i] == N_AXES) value[i] = p->any;
    else return fail(p, fmi2Error, "fmi2GetBoolean: no Boolean variable of this reference");
  }}
  return fmi2OK;
}}

FMI2_EXPORT fmi2Status fmi2SetBoolean(fmi2Component c, const fmi2ValueReference vr[], size_t nvr,
                                      const fmi2Boolean value[]) {{
  (void)vr; (void)value;
  return nvr ? fail((Instance*)c, fmi2Error, "fmi2SetBoolean: no Boolean input") : fmi2OK;
}}
FMI2_EXPORT fmi2Status fmi2GetString(fmi2Component c, const fmi2ValueReference vr[], size_t nvr,
                                     fmi2String value[]) {{
  (void)vr; (void)value;
  return nvr ? fail((Instance*)c, fmi2Error, "fmi2GetString: no String variable") : fmi2OK;
}}
FMI2_EXPORT fmi2Status fmi2SetString(fmi2Component c, const fmi2ValueReference vr[], size_t nvr,
                                     const fmi2String value[]) {{
  (void)vr; (void)value;
  return nvr ? fail((Instance*)c, fmi2Error, "fmi2SetString: no String variable") : fmi2OK;
}}

#define UNSUPPORTED(name, args)                                     \
  FMI2_EXPORT fmi2Status name args {{                                 \
    return fail((Instance*)c, fmi2Error, #name ": not supported"); \
  }}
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
                                         fmi2Real* value) {{
  Instance* p = (Instance*)c;
  if (s != fmi2LastSuccessfulTime) return fail(p, fmi2Discard, "fmi2GetRealStatus: unknown");
  *value = p->time;
  return fmi2OK;
}}

FMI2_EXPORT fmi2Status fmi2DoStep(fmi2Component c, fmi2Real t, fmi2Real h, fmi2Boolean keep) {{
  Instance* p = (Instance*)c;
  int j, status;
  (void)keep;
  if (p->mode != 2) return fail(p, fmi2Error, "fmi2DoStep: not initialized");
  status = detector_step(p->d, p->inputs, p->inputs + N_AXES,
                         SIDES == 2 ? p->inputs + 2 * N_AXES : NULL, p->r, p->threshold,
                         p->alarm);
  if (status) return fail(p, fmi2Discard, "fmi2DoStep: an input is not finite (step discarded)");
  p->any = 0;
  for (j = 0; j < N_AXES; ++j) p->any = p->any || p->alarm[j];
  p->time = t + h;
  return fmi2OK;
}}
"""


def fmi2_layer() -> str:
    """The FMI 2.0 functions, to follow the wrapper (``detector_*``) in one translation unit.

    Returns
    -------
    str
        The C source (braces unescaped).
    """
    return FMI2_LAYER.format()
