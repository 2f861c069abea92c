"""C source of the plant FMU's FMI 3.0 life cycle: instantiation, initialization, FMU state and
co-simulation stepping.

Written from the FMI 3.0 standard (Modelica Association, 2022, https://fmi-standard.org/docs/3.0/):
the common functions and the life cycle of 2.3.1–2.3.3 (Figure 13, the co-simulation state
machine without Event Mode), FMU state of 2.2.6.4 and ``fmi3DoStep`` of 4.2.1 with its
out-arguments. A ``str.format`` template (braces doubled) that follows the variable access of
:mod:`fmus.fmi3_source` in :data:`fmus.fmi3_source.FMI3_FUNCTIONS`; it uses the shared model
part's ``Plant`` structure, ``initial_state`` and ``rk4_step``, and ``fail`` from the variable
access.
"""

FMI3_INSTANTIATION = r"""
FMI3_EXPORT fmi3Instance fmi3InstantiateCoSimulation(
    fmi3String instanceName, fmi3String instantiationToken, fmi3String resourcePath,
    fmi3Boolean visible, fmi3Boolean loggingOn, fmi3Boolean eventModeUsed,
    fmi3Boolean earlyReturnAllowed, const fmi3ValueReference requiredIntermediateVariables[],
    size_t nRequiredIntermediateVariables, fmi3InstanceEnvironment instanceEnvironment,
    fmi3LogMessageCallback logMessage, fmi3IntermediateUpdateCallback intermediateUpdate) {{
  (void)resourcePath; (void)visible; (void)earlyReturnAllowed; (void)intermediateUpdate;
  (void)requiredIntermediateVariables; (void)nRequiredIntermediateVariables;
  if (!instantiationToken || strcmp(instantiationToken, GUID) != 0 || eventModeUsed) {{
    if (logMessage)
      logMessage(instanceEnvironment, fmi3Error, "logStatusError",
                 "fmi3InstantiateCoSimulation: needs this FMU's instantiationToken and "
                 "eventModeUsed = false (the FMU has no Event Mode)");
    return NULL;
  }}
"""
"""``fmi3InstantiateCoSimulation`` up to its instance's allocation (4.3.1): the token checked,
no Event Mode (a template; the FMU's body follows and uses the arguments it needs)."""

_LIFE_CYCLE = r"""/* ---- common functions (FMI 3.0, 2.3.1) ---- */
FMI3_EXPORT const char* fmi3GetVersion(void) {{ return "3.0"; }}

FMI3_EXPORT fmi3Status fmi3SetDebugLogging(fmi3Instance instance, fmi3Boolean loggingOn,
                                           size_t nCategories, const fmi3String categories[]) {{
  (void)nCategories; (void)categories;
  ((Plant*)instance)->logging = loggingOn;
  return fmi3OK;
}}

static void reset_state(Plant* p) {{
  memset(&p->s, 0, sizeof(p->s));
  p->s.magic = STATE_MAGIC;
  p->s.mode = MODE_INSTANTIATED;
  p->s.substeps = DEFAULT_SUBSTEPS;
  p->s.fault_time = INFINITY;
  p->s.nan_time = INFINITY;
  p->s.fault_status = fmi3OK;
}}

"""

_AFTER_INSTANTIATION = r"""  Plant* p = (Plant*)calloc(1, sizeof(Plant));
  if (!p) return NULL;
  p->log_callback = logMessage;
  p->environment = instanceEnvironment;
  p->logging = loggingOn;
  snprintf(p->name, sizeof p->name, "%s", instanceName ? instanceName : "plant");
  reset_state(p);
  return p;
}}

FMI3_EXPORT void fmi3FreeInstance(fmi3Instance instance) {{ free(instance); }}

FMI3_EXPORT fmi3Status fmi3EnterInitializationMode(fmi3Instance instance,
                                                   fmi3Boolean toleranceDefined,
                                                   fmi3Float64 tolerance, fmi3Float64 startTime,
                                                   fmi3Boolean stopTimeDefined,
                                                   fmi3Float64 stopTime) {{
  Plant* p = (Plant*)instance;
  (void)toleranceDefined; (void)tolerance; (void)stopTimeDefined; (void)stopTime;
  if (p->s.mode != MODE_INSTANTIATED)
    return fail(p, fmi3Error, "fmi3EnterInitializationMode: not after instantiation");
  p->s.time = startTime;
  p->s.mode = MODE_INITIALIZATION;
  return fmi3OK;
}}

FMI3_EXPORT fmi3Status fmi3ExitInitializationMode(fmi3Instance instance) {{
  Plant* p = (Plant*)instance;
  if (p->s.mode != MODE_INITIALIZATION)
    return fail(p, fmi3Error, "fmi3ExitInitializationMode: not in Initialization Mode");
  if (initial_state(p)) return fail(p, fmi3Error, "initial state: model evaluation failed");
  p->s.mode = MODE_STEP;
  return fmi3OK;
}}

FMI3_EXPORT fmi3Status fmi3Terminate(fmi3Instance instance) {{
  ((Plant*)instance)->s.mode = MODE_TERMINATED;
  return fmi3OK;
}}

FMI3_EXPORT fmi3Status fmi3Reset(fmi3Instance instance) {{
  reset_state((Plant*)instance);
  return fmi3OK;
}}

/* ---- FMU state (FMI 3.0, 2.2.6.4): a copy of PlantState ---- */
FMI3_EXPORT fmi3Status fmi3GetFMUState(fmi3Instance instance, fmi3FMUState* FMUState) {{
  Plant* p = (Plant*)instance;
  if (!*FMUState) *FMUState = malloc(sizeof(PlantState));
  if (!*FMUState) return fail(p, fmi3Error, "fmi3GetFMUState: out of memory");
  memcpy(*FMUState, &p->s, sizeof(PlantState));
  return fmi3OK;
}}

FMI3_EXPORT fmi3Status fmi3SetFMUState(fmi3Instance instance, fmi3FMUState FMUState) {{
  Plant* p = (Plant*)instance;
  if (!FMUState || ((PlantState*)FMUState)->magic != STATE_MAGIC)
    return fail(p, fmi3Error, "fmi3SetFMUState: not a state of this FMU");
  memcpy(&p->s, FMUState, sizeof(PlantState));
  return fmi3OK;
}}

FMI3_EXPORT fmi3Status fmi3FreeFMUState(fmi3Instance instance, fmi3FMUState* FMUState) {{
  (void)instance;
  if (FMUState && *FMUState) {{
    free(*FMUState);
    *FMUState = NULL;
  }}
  return fmi3OK;
}}

FMI3_EXPORT fmi3Status fmi3SerializedFMUStateSize(fmi3Instance instance, fmi3FMUState FMUState,
                                                  size_t* size) {{
  (void)instance; (void)FMUState;
  *size = sizeof(PlantState);
  return fmi3OK;
}}

FMI3_EXPORT fmi3Status fmi3SerializeFMUState(fmi3Instance instance, fmi3FMUState FMUState,
                                             fmi3Byte serializedState[], size_t size) {{
  if (size < sizeof(PlantState))
    return fail((Plant*)instance, fmi3Error, "fmi3SerializeFMUState: buffer too small");
  memcpy(serializedState, FMUState, sizeof(PlantState));
  return fmi3OK;
}}

FMI3_EXPORT fmi3Status fmi3DeserializeFMUState(fmi3Instance instance,
                                               const fmi3Byte serializedState[], size_t size,
                                               fmi3FMUState* FMUState) {{
  Plant* p = (Plant*)instance;
  if (size != sizeof(PlantState) || ((const PlantState*)serializedState)->magic != STATE_MAGIC)
    return fail(p, fmi3Error, "fmi3DeserializeFMUState: not a serialized state of this FMU");
  if (!*FMUState) *FMUState = malloc(sizeof(PlantState));
  if (!*FMUState) return fail(p, fmi3Error, "fmi3DeserializeFMUState: out of memory");
  memcpy(*FMUState, serializedState, sizeof(PlantState));
  return fmi3OK;
}}

/* ---- co-simulation (FMI 3.0, 4.2.1): fmi3DoStep and its out-arguments ---- */
"""

_DO_STEP = r"""
FMI3_EXPORT fmi3Status fmi3DoStep(fmi3Instance instance, fmi3Float64 currentCommunicationPoint,
                                  fmi3Float64 communicationStepSize,
                                  fmi3Boolean noSetFMUStatePriorToCurrentPoint,
                                  fmi3Boolean* eventHandlingNeeded,
                                  fmi3Boolean* terminateSimulation, fmi3Boolean* earlyReturn,
                                  fmi3Float64* lastSuccessfulTime) {{
  Plant* p = (Plant*)instance;
  int i;
  double h;
  (void)noSetFMUStatePriorToCurrentPoint;
  step_results(eventHandlingNeeded, terminateSimulation, earlyReturn, lastSuccessfulTime,
               p->s.time);
  if (p->s.mode != MODE_STEP) return fail(p, fmi3Error, "fmi3DoStep: not in Step Mode");
  if (!(communicationStepSize > 0.0))
    return fail(p, fmi3Error, "fmi3DoStep: the communication step size must be positive");
#if FAULT_INJECTION
  if (currentCommunicationPoint >= p->s.fault_time && p->s.fault_status != fmi3OK)
    return fail(p, (fmi3Status)p->s.fault_status, "fmi3DoStep: injected fault");
#endif
  h = communicationStepSize / p->s.substeps;
  for (i = 0; i < p->s.substeps; ++i)
    if (rk4_step(p, h))
      return fail(p, fmi3Discard,
                  "fmi3DoStep: model not evaluable (state not finite or mass matrix not "
                  "positive definite); step discarded");
  p->s.time = currentCommunicationPoint + communicationStepSize;
  if (!state_is_finite(p))
    return fail(p, fmi3Discard, "fmi3DoStep: the state is no longer finite (step discarded)");
  if (lastSuccessfulTime) *lastSuccessfulTime = p->s.time;
  return fmi3OK;
}}
"""
FMI3_STEP_RESULTS = r"""
static void step_results(fmi3Boolean* eventHandlingNeeded, fmi3Boolean* terminateSimulation,
                         fmi3Boolean* earlyReturn, fmi3Float64* lastSuccessfulTime, double t) {{
  if (eventHandlingNeeded) *eventHandlingNeeded = false;
  if (terminateSimulation) *terminateSimulation = false;
  if (earlyReturn) *earlyReturn = false;
  if (lastSuccessfulTime) *lastSuccessfulTime = t;
}}

"""
"""``step_results``: the out-arguments of ``fmi3DoStep`` (4.2.1), set before any return."""

FMI3_LIFE_CYCLE = (
    _LIFE_CYCLE
    + FMI3_INSTANTIATION.lstrip("\n")
    + _AFTER_INSTANTIATION
    + FMI3_STEP_RESULTS.lstrip("\n")
    + _DO_STEP.lstrip("\n")
)
"""Common functions, instantiation and the life cycle, FMU state and ``fmi3DoStep``."""
