"""C stubs of the FMI 3.0 functions the plant FMU does not provide.

An FMI 3.0 binary exports the whole API of the standard (FMI 3.0, section 2.2: ``fmi3Functions.h``
declares every function, whatever interfaces the FMU implements), and fmpy's ``FMU3Slave`` binds
all of them, Model Exchange (chapter 3) and Scheduled Execution (chapter 5) ones included. The
prototypes below are written from the standard's function declarations. Each stub logs
"<function>: not provided by this co-simulation FMU" and returns ``fmi3Error`` (the instance is
then in its error state); getters and setters of variable types the FMU has none of return
``fmi3OK`` when asked for zero variables, as a call with ``nValueReferences = 0`` is legal; the
two other instantiation functions return NULL.
"""

from __future__ import annotations

_TYPED = ("Float32", "Int8", "UInt8", "Int16", "UInt16", "Int32", "UInt32", "Int64", "UInt64")
_TYPED += ("Boolean", "String")

_VR = "fmi3Instance instance, const fmi3ValueReference valueReferences[], size_t nValueReferences"

_STATUS_STUBS = (
    ("fmi3EnterEventMode", "fmi3Instance instance"),
    ("fmi3EnterConfigurationMode", "fmi3Instance instance"),
    ("fmi3ExitConfigurationMode", "fmi3Instance instance"),
    ("fmi3EvaluateDiscreteStates", "fmi3Instance instance"),
    (
        "fmi3UpdateDiscreteStates",
        "fmi3Instance instance, fmi3Boolean* discreteStatesNeedUpdate, "
        "fmi3Boolean* terminateSimulation, fmi3Boolean* nominalsOfContinuousStatesChanged, "
        "fmi3Boolean* valuesOfContinuousStatesChanged, fmi3Boolean* nextEventTimeDefined, "
        "fmi3Float64* nextEventTime",
    ),
    (
        "fmi3GetNumberOfVariableDependencies",
        "fmi3Instance instance, fmi3ValueReference valueReference, size_t* nDependencies",
    ),
    (
        "fmi3GetVariableDependencies",
        "fmi3Instance instance, fmi3ValueReference dependent, "
        "size_t elementIndicesOfDependent[], fmi3ValueReference independents[], "
        "size_t elementIndicesOfIndependents[], fmi3DependencyKind dependencyKinds[], "
        "size_t nDependencies",
    ),
    (
        "fmi3GetDirectionalDerivative",
        "fmi3Instance instance, const fmi3ValueReference unknowns[], size_t nUnknowns, "
        "const fmi3ValueReference knowns[], size_t nKnowns, const fmi3Float64 seed[], "
        "size_t nSeed, fmi3Float64 sensitivity[], size_t nSensitivity",
    ),
    (
        "fmi3GetAdjointDerivative",
        "fmi3Instance instance, const fmi3ValueReference unknowns[], size_t nUnknowns, "
        "const fmi3ValueReference knowns[], size_t nKnowns, const fmi3Float64 seed[], "
        "size_t nSeed, fmi3Float64 sensitivity[], size_t nSensitivity",
    ),
    ("fmi3EnterContinuousTimeMode", "fmi3Instance instance"),
    (
        "fmi3CompletedIntegratorStep",
        "fmi3Instance instance, fmi3Boolean noSetFMUStatePriorToCurrentPoint, "
        "fmi3Boolean* enterEventMode, fmi3Boolean* terminateSimulation",
    ),
    ("fmi3SetTime", "fmi3Instance instance, fmi3Float64 time"),
    (
        "fmi3SetContinuousStates",
        "fmi3Instance instance, const fmi3Float64 continuousStates[], size_t nContinuousStates",
    ),
    (
        "fmi3GetContinuousStateDerivatives",
        "fmi3Instance instance, fmi3Float64 derivatives[], size_t nContinuousStates",
    ),
    (
        "fmi3GetEventIndicators",
        "fmi3Instance instance, fmi3Float64 eventIndicators[], size_t nEventIndicators",
    ),
    (
        "fmi3GetContinuousStates",
        "fmi3Instance instance, fmi3Float64 continuousStates[], size_t nContinuousStates",
    ),
    (
        "fmi3GetNominalsOfContinuousStates",
        "fmi3Instance instance, fmi3Float64 nominals[], size_t nContinuousStates",
    ),
    ("fmi3GetNumberOfEventIndicators", "fmi3Instance instance, size_t* nEventIndicators"),
    ("fmi3GetNumberOfContinuousStates", "fmi3Instance instance, size_t* nContinuousStates"),
    ("fmi3EnterStepMode", "fmi3Instance instance"),
    (
        "fmi3GetOutputDerivatives",
        f"{_VR}, const fmi3Int32 orders[], fmi3Float64 values[], size_t nValues",
    ),
    (
        "fmi3ActivateModelPartition",
        "fmi3Instance instance, fmi3ValueReference clockReference, fmi3Float64 activationTime",
    ),
)

_STATE_STUBS = (
    ("fmi3GetFMUState", "fmi3Instance instance, fmi3FMUState* FMUState"),
    ("fmi3SetFMUState", "fmi3Instance instance, fmi3FMUState FMUState"),
    ("fmi3FreeFMUState", "fmi3Instance instance, fmi3FMUState* FMUState"),
    (
        "fmi3SerializedFMUStateSize",
        "fmi3Instance instance, fmi3FMUState FMUState, size_t* size",
    ),
    (
        "fmi3SerializeFMUState",
        "fmi3Instance instance, fmi3FMUState FMUState, fmi3Byte serializedState[], size_t size",
    ),
    (
        "fmi3DeserializeFMUState",
        "fmi3Instance instance, const fmi3Byte serializedState[], size_t size, "
        "fmi3FMUState* FMUState",
    ),
)

_NO_VARIABLE_STUBS = (
    ("fmi3GetBinary", f"{_VR}, size_t valueSizes[], fmi3Binary values[], size_t nValues"),
    (
        "fmi3SetBinary",
        f"{_VR}, const size_t valueSizes[], const fmi3Binary values[], size_t nValues",
    ),
    ("fmi3GetClock", f"{_VR}, fmi3Clock values[]"),
    ("fmi3SetClock", f"{_VR}, const fmi3Clock values[]"),
    (
        "fmi3GetIntervalDecimal",
        f"{_VR}, fmi3Float64 intervals[], fmi3IntervalQualifier qualifiers[]",
    ),
    (
        "fmi3GetIntervalFraction",
        f"{_VR}, fmi3UInt64 counters[], fmi3UInt64 resolutions[], "
        "fmi3IntervalQualifier qualifiers[]",
    ),
    ("fmi3GetShiftDecimal", f"{_VR}, fmi3Float64 shifts[]"),
    ("fmi3GetShiftFraction", f"{_VR}, fmi3UInt64 counters[], fmi3UInt64 resolutions[]"),
    ("fmi3SetIntervalDecimal", f"{_VR}, const fmi3Float64 intervals[]"),
    (
        "fmi3SetIntervalFraction",
        f"{_VR}, const fmi3UInt64 counters[], const fmi3UInt64 resolutions[]",
    ),
    ("fmi3SetShiftDecimal", f"{_VR}, const fmi3Float64 shifts[]"),
    (
        "fmi3SetShiftFraction",
        f"{_VR}, const fmi3UInt64 counters[], const fmi3UInt64 resolutions[]",
    ),
)

_OTHER_INSTANTIATIONS = r"""
FMI3_EXPORT fmi3Instance fmi3InstantiateModelExchange(
    fmi3String instanceName, fmi3String instantiationToken, fmi3String resourcePath,
    fmi3Boolean visible, fmi3Boolean loggingOn, fmi3InstanceEnvironment instanceEnvironment,
    fmi3LogMessageCallback logMessage) {
  if (logMessage)
    logMessage(instanceEnvironment, fmi3Error, "logStatusError",
               "fmi3InstantiateModelExchange: this FMU offers co-simulation only");
  return NULL;
}

FMI3_EXPORT fmi3Instance fmi3InstantiateScheduledExecution(
    fmi3String instanceName, fmi3String instantiationToken, fmi3String resourcePath,
    fmi3Boolean visible, fmi3Boolean loggingOn, fmi3InstanceEnvironment instanceEnvironment,
    fmi3LogMessageCallback logMessage, fmi3ClockUpdateCallback clockUpdate,
    fmi3LockPreemptionCallback lockPreemption, fmi3UnlockPreemptionCallback unlockPreemption) {
  if (logMessage)
    logMessage(instanceEnvironment, fmi3Error, "logStatusError",
               "fmi3InstantiateScheduledExecution: this FMU offers co-simulation only");
  return NULL;
}
"""


def _typed_accessors() -> list[tuple[str, str]]:
    stubs = []
    for kind in _TYPED:
        stubs.append((f"fmi3Get{kind}", f"{_VR}, fmi3{kind} values[], size_t nValues"))
        stubs.append((f"fmi3Set{kind}", f"{_VR}, const fmi3{kind} values[], size_t nValues"))
    return stubs


PLANT_PROVIDED = (
    "fmi3GetInt32",
    "fmi3SetInt32",
    *(name for name, _ in _STATE_STUBS),
)
"""The stubbable functions the plant FMU defines itself (its Int32 parameters, FMU state)."""


def stub_names(provided: tuple[str, ...] = PLANT_PROVIDED) -> tuple[str, ...]:
    """Names of every stubbed function (for tests and documentation).

    Parameters
    ----------
    provided : tuple of str
        The functions the FMU defines itself (default: the plant FMU's).

    Returns
    -------
    tuple of str
        The FMI 3.0 function names that :func:`fmi3_stubs` defines.
    """
    kinds = (*_STATUS_STUBS, *_STATE_STUBS, *_NO_VARIABLE_STUBS, *_typed_accessors())
    names = [name for name, _ in kinds if name not in provided]
    return (*names, "fmi3InstantiateModelExchange", "fmi3InstantiateScheduledExecution")


def fmi3_stubs(provided: tuple[str, ...] = PLANT_PROVIDED) -> str:
    """The C definitions of the stubs (plain C, not a ``str.format`` template).

    They call the FMU layer's ``unsupported`` and ``no_variables``
    (:func:`fmus.fmi3_source.fmi3_unsupported`).

    Parameters
    ----------
    provided : tuple of str
        The functions the FMU defines itself, left out (default: the plant FMU's).

    Returns
    -------
    str
        C source defining each function of :func:`stub_names`; each returns an error status.
    """
    parts = ["\n/* ---- FMI 3.0 functions not provided: stubs (fmus.fmi3_stubs) ---- */"]
    for name, parameters in (*_STATUS_STUBS, *_STATE_STUBS):
        if name in provided:
            continue
        parts.append(
            f"FMI3_EXPORT fmi3Status {name}({parameters}) {{\n"
            f'  return unsupported(instance, "{name}");\n}}'
        )
    for name, parameters in (*_NO_VARIABLE_STUBS, *_typed_accessors()):
        if name in provided:
            continue
        parts.append(
            f"FMI3_EXPORT fmi3Status {name}({parameters}) {{\n"
            f'  return no_variables(instance, nValueReferences, "{name}");\n}}'
        )
    return "\n\n".join(parts) + "\n" + _OTHER_INSTANTIATIONS
