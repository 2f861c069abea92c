"""C source of the plant FMU's FMI 2.0 functions: variable access, life cycle, FMU state,
co-simulation (FMI 2.0 standard, sections 2.1.6–2.1.8 and 4.2).

A ``str.format`` template (braces doubled) joined to :mod:`fmus.wrapper_source`'s model part,
whose ``Plant`` structure, value references and ``rk4_step`` it uses; the types, the common
functions and the accessors of the types the plant has none of are the skeleton's
(:mod:`fmus.fmi2_skeleton`).
"""

from fmus.fmi2_skeleton import FMI2_COMMON, empty_accessors

_VARIABLE_ACCESS = r"""
/* ---- variable access ---- */
static double* real_variable(Plant* p, fmi2ValueReference vr, int* is_output_derivative) {{
  unsigned int block = vr / N_AXES, j = vr % N_AXES;
  *is_output_derivative = 0;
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

static fmi2Status fail(Plant* p, fmi2Status status, const char* text) {{
  log_message(p, status, "logStatusError", text);
  if (status >= fmi2Error) p->s.mode = MODE_ERROR;
  return status;
}}

FMI2_EXPORT fmi2Status fmi2GetReal(fmi2Component c, const fmi2ValueReference vr[], size_t nvr,
                                   fmi2Real value[]) {{
  Plant* p = (Plant*)c;
  size_t i;
  int derivative;
  char text[96];
  for (i = 0; i < nvr; ++i) {{
    double* v = real_variable(p, vr[i], &derivative);
    if (!v) {{
      snprintf(text, sizeof text, "fmi2GetReal: no Real variable with value reference %u", vr[i]);
      return fail(p, fmi2Error, text);
    }}
    if (derivative && p->s.mode == MODE_STEP && current_derivatives(p))
      return fail(p, fmi2Error, "fmi2GetReal: the mass matrix is not positive definite");
    value[i] = (derivative && p->s.mode != MODE_STEP) ? 0.0 : *v;
#if FAULT_INJECTION
    if (p->s.mode == MODE_STEP && p->s.time >= p->s.nan_time && vr[i] == VR_Q * N_AXES)
      value[i] = NAN;
#endif
  }}
  return fmi2OK;
}}

FMI2_EXPORT fmi2Status fmi2SetReal(fmi2Component c, const fmi2ValueReference vr[], size_t nvr,
                                   const fmi2Real value[]) {{
  Plant* p = (Plant*)c;
  size_t i;
  int derivative;
  char text[112];
  for (i = 0; i < nvr; ++i) {{
    unsigned int block = vr[i] / N_AXES;
    double* v = real_variable(p, vr[i], &derivative);
    int tunable_now = block == VR_TAU_M || block == VR_TAU_EXT || p->s.mode <= MODE_INITIALIZATION;
    if (!v || !tunable_now || (block > VR_TAU_EXT && block < VR_Q0)) {{
      snprintf(text, sizeof text, "fmi2SetReal: value reference %u cannot be set now", vr[i]);
      return fail(p, fmi2Error, text);
    }}
    *v = value[i];
  }}
  p->s.xdot_valid = 0;
  return fmi2OK;
}}

FMI2_EXPORT fmi2Status fmi2GetInteger(fmi2Component c, const fmi2ValueReference vr[], size_t nvr,
                                      fmi2Integer value[]) {{
  Plant* p = (Plant*)c;
  size_t i;
  for (i = 0; i < nvr; ++i) {{
    if (vr[i] == VR_SUBSTEPS) value[i] = p->s.substeps;
#if FAULT_INJECTION
    else if (vr[i] == VR_FAULT_STATUS) value[i] = p->s.fault_status;
#endif
    else return fail(p, fmi2Error, "fmi2GetInteger: unknown value reference");
  }}
  return fmi2OK;
}}

FMI2_EXPORT fmi2Status fmi2SetInteger(fmi2Component c, const fmi2ValueReference vr[], size_t nvr,
                                      const fmi2Integer value[]) {{
  Plant* p = (Plant*)c;
  size_t i;
  if (p->s.mode > MODE_INITIALIZATION)
    return fail(p, fmi2Error, "fmi2SetInteger: parameters are fixed after initialization");
  for (i = 0; i < nvr; ++i) {{
    if (vr[i] == VR_SUBSTEPS && value[i] >= 1) p->s.substeps = value[i];
#if FAULT_INJECTION
    else if (vr[i] == VR_FAULT_STATUS) p->s.fault_status = value[i];
#endif
    else return fail(p, fmi2Error, "fmi2SetInteger: unknown value reference or substeps < 1");
  }}
  return fmi2OK;
}}

"""

_LIFE_CYCLE = r"""
FMI2_EXPORT fmi2Status fmi2SetDebugLogging(fmi2Component c, fmi2Boolean loggingOn,
                                           size_t nCategories, const fmi2String categories[]) {{
  (void)nCategories; (void)categories;
  ((Plant*)c)->logging = loggingOn;
  return fmi2OK;
}}

static void reset_state(Plant* p) {{
  memset(&p->s, 0, sizeof(p->s));
  p->s.magic = STATE_MAGIC;
  p->s.mode = MODE_INSTANTIATED;
  p->s.substeps = DEFAULT_SUBSTEPS;
  p->s.fault_time = INFINITY;
  p->s.nan_time = INFINITY;
  p->s.fault_status = fmi2OK;
}}

FMI2_EXPORT fmi2Component fmi2Instantiate(fmi2String instanceName, fmi2Type fmuType,
                                          fmi2String fmuGUID, fmi2String fmuResourceLocation,
                                          const fmi2CallbackFunctions* functions,
                                          fmi2Boolean visible, fmi2Boolean loggingOn) {{
  Plant* p;
  (void)fmuResourceLocation; (void)visible;
  if (!functions || !functions->allocateMemory || !functions->freeMemory) return NULL;
  if (fmuType != fmi2CoSimulation || !fmuGUID || strcmp(fmuGUID, GUID) != 0) {{
    if (functions->logger)
      functions->logger(functions->componentEnvironment, instanceName, fmi2Error,
                        "logStatusError", "%s",
                        "fmi2Instantiate: only co-simulation, with this FMU's GUID");
    return NULL;
  }}
  p = (Plant*)functions->allocateMemory(1, sizeof(Plant));
  if (!p) return NULL;
  p->callbacks = functions;
  p->logging = loggingOn;
  snprintf(p->name, sizeof p->name, "%s", instanceName ? instanceName : "plant");
  reset_state(p);
  return p;
}}

FMI2_EXPORT void fmi2FreeInstance(fmi2Component c) {{
  Plant* p = (Plant*)c;
  if (p) p->callbacks->freeMemory(p);
}}

FMI2_EXPORT fmi2Status fmi2SetupExperiment(fmi2Component c, fmi2Boolean toleranceDefined,
                                           fmi2Real tolerance, fmi2Real startTime,
                                           fmi2Boolean stopTimeDefined, fmi2Real stopTime) {{
  (void)toleranceDefined; (void)tolerance; (void)stopTimeDefined; (void)stopTime;
  ((Plant*)c)->s.time = startTime;
  return fmi2OK;
}}

FMI2_EXPORT fmi2Status fmi2EnterInitializationMode(fmi2Component c) {{
  Plant* p = (Plant*)c;
  if (p->s.mode != MODE_INSTANTIATED)
    return fail(p, fmi2Error, "fmi2EnterInitializationMode: not after fmi2Instantiate");
  p->s.mode = MODE_INITIALIZATION;
  return fmi2OK;
}}

FMI2_EXPORT fmi2Status fmi2ExitInitializationMode(fmi2Component c) {{
  Plant* p = (Plant*)c;
  if (p->s.mode != MODE_INITIALIZATION)
    return fail(p, fmi2Error, "fmi2ExitInitializationMode: not in initialization mode");
  if (initial_state(p)) return fail(p, fmi2Error, "initial state: model evaluation failed");
  p->s.mode = MODE_STEP;
  return fmi2OK;
}}

FMI2_EXPORT fmi2Status fmi2Terminate(fmi2Component c) {{
  ((Plant*)c)->s.mode = MODE_TERMINATED;
  return fmi2OK;
}}

FMI2_EXPORT fmi2Status fmi2Reset(fmi2Component c) {{
  reset_state((Plant*)c);
  return fmi2OK;
}}

/* ---- FMU state (FMI 2.0, 2.1.8): a copy of PlantState ---- */
FMI2_EXPORT fmi2Status fmi2GetFMUstate(fmi2Component c, fmi2FMUstate* state) {{
  Plant* p = (Plant*)c;
  if (!*state) *state = p->callbacks->allocateMemory(1, sizeof(PlantState));
  if (!*state) return fail(p, fmi2Error, "fmi2GetFMUstate: out of memory");
  memcpy(*state, &p->s, sizeof(PlantState));
  return fmi2OK;
}}

FMI2_EXPORT fmi2Status fmi2SetFMUstate(fmi2Component c, fmi2FMUstate state) {{
  Plant* p = (Plant*)c;
  if (!state || ((PlantState*)state)->magic != STATE_MAGIC)
    return fail(p, fmi2Error, "fmi2SetFMUstate: not a state of this FMU");
  memcpy(&p->s, state, sizeof(PlantState));
  return fmi2OK;
}}

FMI2_EXPORT fmi2Status fmi2FreeFMUstate(fmi2Component c, fmi2FMUstate* state) {{
  if (state && *state) {{
    ((Plant*)c)->callbacks->freeMemory(*state);
    *state = NULL;
  }}
  return fmi2OK;
}}

FMI2_EXPORT fmi2Status fmi2SerializedFMUstateSize(fmi2Component c, fmi2FMUstate state,
                                                  size_t* size) {{
  (void)c; (void)state;
  *size = sizeof(PlantState);
  return fmi2OK;
}}

FMI2_EXPORT fmi2Status fmi2SerializeFMUstate(fmi2Component c, fmi2FMUstate state,
                                             fmi2Byte serializedState[], size_t size) {{
  if (size < sizeof(PlantState))
    return fail((Plant*)c, fmi2Error, "fmi2SerializeFMUstate: buffer too small");
  memcpy(serializedState, state, sizeof(PlantState));
  return fmi2OK;
}}

FMI2_EXPORT fmi2Status fmi2DeSerializeFMUstate(fmi2Component c, const fmi2Byte serializedState[],
                                               size_t size, fmi2FMUstate* state) {{
  Plant* p = (Plant*)c;
  if (size != sizeof(PlantState) || ((const PlantState*)serializedState)->magic != STATE_MAGIC)
    return fail(p, fmi2Error, "fmi2DeSerializeFMUstate: not a serialized state of this FMU");
  if (!*state) *state = p->callbacks->allocateMemory(1, sizeof(PlantState));
  if (!*state) return fail(p, fmi2Error, "fmi2DeSerializeFMUstate: out of memory");
  memcpy(*state, serializedState, sizeof(PlantState));
  return fmi2OK;
}}

FMI2_EXPORT fmi2Status fmi2GetDirectionalDerivative(
    fmi2Component c, const fmi2ValueReference vUnknown_ref[], size_t nUnknown,
    const fmi2ValueReference vKnown_ref[], size_t nKnown, const fmi2Real dvKnown[],
    fmi2Real dvUnknown[]) {{
  (void)vUnknown_ref; (void)nUnknown; (void)vKnown_ref; (void)nKnown; (void)dvKnown;
  (void)dvUnknown;
  return fail((Plant*)c, fmi2Error, "fmi2GetDirectionalDerivative: not provided");
}}

/* ---- co-simulation functions (FMI 2.0, 4.2) ---- */
FMI2_EXPORT fmi2Status fmi2SetRealInputDerivatives(fmi2Component c, const fmi2ValueReference vr[],
                                                   size_t nvr, const fmi2Integer order[],
                                                   const fmi2Real value[]) {{
  (void)vr; (void)nvr; (void)order; (void)value;
  return fail((Plant*)c, fmi2Error, "fmi2SetRealInputDerivatives: canInterpolateInputs is false");
}}

FMI2_EXPORT fmi2Status fmi2GetRealOutputDerivatives(fmi2Component c,
                                                    const fmi2ValueReference vr[], size_t nvr,
                                                    const fmi2Integer order[], fmi2Real value[]) {{
  (void)vr; (void)nvr; (void)order; (void)value;
  return fail((Plant*)c, fmi2Error, "fmi2GetRealOutputDerivatives: maxOutputDerivativeOrder is 0");
}}

FMI2_EXPORT fmi2Status fmi2DoStep(fmi2Component c, fmi2Real currentCommunicationPoint,
                                  fmi2Real communicationStepSize,
                                  fmi2Boolean noSetFMUStatePriorToCurrentPoint) {{
  Plant* p = (Plant*)c;
  int i;
  double h;
  (void)noSetFMUStatePriorToCurrentPoint;
  if (p->s.mode != MODE_STEP) return fail(p, fmi2Error, "fmi2DoStep: not initialized");
  if (!(communicationStepSize > 0.0))
    return fail(p, fmi2Error, "fmi2DoStep: the communication step size must be positive");
#if FAULT_INJECTION
  if (currentCommunicationPoint >= p->s.fault_time && p->s.fault_status != fmi2OK)
    return fail(p, (fmi2Status)p->s.fault_status, "fmi2DoStep: injected fault");
#endif
  h = communicationStepSize / p->s.substeps;
  for (i = 0; i < p->s.substeps; ++i)
    if (rk4_step(p, h))
      return fail(p, fmi2Discard,
                  "fmi2DoStep: model not evaluable (state not finite or mass matrix not "
                  "positive definite); step discarded");
  p->s.time = currentCommunicationPoint + communicationStepSize;
  if (!state_is_finite(p))
    return fail(p, fmi2Discard, "fmi2DoStep: the state is no longer finite (step discarded)");
  return fmi2OK;
}}

FMI2_EXPORT fmi2Status fmi2CancelStep(fmi2Component c) {{
  return fail((Plant*)c, fmi2Error, "fmi2CancelStep: steps are never asynchronous");
}}

FMI2_EXPORT fmi2Status fmi2GetStatus(fmi2Component c, const fmi2StatusKind s, fmi2Status* value) {{
  (void)s; (void)value;
  return fail((Plant*)c, fmi2Discard, "fmi2GetStatus: steps are never asynchronous");
}}

FMI2_EXPORT fmi2Status fmi2GetRealStatus(fmi2Component c, const fmi2StatusKind s,
                                         fmi2Real* value) {{
  Plant* p = (Plant*)c;
  if (s != fmi2LastSuccessfulTime) return fail(p, fmi2Discard, "fmi2GetRealStatus: unknown kind");
  *value = p->s.time;
  return fmi2OK;
}}

FMI2_EXPORT fmi2Status fmi2GetIntegerStatus(fmi2Component c, const fmi2StatusKind s,
                                            fmi2Integer* value) {{
  (void)s; (void)value;
  return fail((Plant*)c, fmi2Discard, "fmi2GetIntegerStatus: no integer status");
}}

FMI2_EXPORT fmi2Status fmi2GetBooleanStatus(fmi2Component c, const fmi2StatusKind s,
                                            fmi2Boolean* value) {{
  Plant* p = (Plant*)c;
  if (s != fmi2Terminated) return fail(p, fmi2Discard, "fmi2GetBooleanStatus: unknown kind");
  *value = fmi2False;
  return fmi2OK;
}}

FMI2_EXPORT fmi2Status fmi2GetStringStatus(fmi2Component c, const fmi2StatusKind s,
                                           fmi2String* value) {{
  (void)s; (void)value;
  return fail((Plant*)c, fmi2Discard, "fmi2GetStringStatus: no string status");
}}
"""

FMI2_FUNCTIONS = (
    _VARIABLE_ACCESS
    + empty_accessors("Plant", ("GetBoolean", "SetBoolean", "GetString", "SetString"))
    + "\n"
    + FMI2_COMMON
    + _LIFE_CYCLE
)
"""Every FMI 2.0 function of the plant FMU (a template)."""
