"""What every FMI 2.0 co-simulation FMU of the project writes alike: types and empty accessors.

Written from the FMI 2.0 standard (Modelica Association, 2014): the platform types of section
2.1.2, the callback structure of 2.1.5, the common functions of 2.1.6 and the getters and
setters of 2.1.7. The plant FMU (:mod:`fmus.fmi2_source`) and the detector FMU
(:mod:`fmus.detector_fmi2`) both take them from here. Each is a ``str.format`` template (braces
doubled) that its layer joins to its own; the empty accessors call the layer's
``fail(instance, status, text)``.
"""

from __future__ import annotations

FMI2_TYPES = r"""
/* ---- FMI 2.0 platform types and callbacks (FMI 2.0 standard, 2.1.2 and 2.1.5) ---- */
#include <math.h>
#include <stddef.h>
#include <stdio.h>
#include <string.h>

typedef void* fmi2Component;
typedef void* fmi2ComponentEnvironment;
typedef void* fmi2FMUstate;
typedef unsigned int fmi2ValueReference;
typedef double fmi2Real;
typedef int fmi2Integer;
typedef int fmi2Boolean;
typedef char fmi2Char;
typedef const fmi2Char* fmi2String;
typedef char fmi2Byte;
typedef enum {{ fmi2OK, fmi2Warning, fmi2Discard, fmi2Error, fmi2Fatal, fmi2Pending }} fmi2Status;
typedef enum {{ fmi2ModelExchange, fmi2CoSimulation }} fmi2Type;
typedef enum {{ fmi2DoStepStatus, fmi2PendingStatus, fmi2LastSuccessfulTime, fmi2Terminated }}
  fmi2StatusKind;
typedef void (*fmi2CallbackLogger)(fmi2ComponentEnvironment, fmi2String, fmi2Status, fmi2String,
                                   fmi2String, ...);
typedef void* (*fmi2CallbackAllocateMemory)(size_t, size_t);
typedef void (*fmi2CallbackFreeMemory)(void*);
typedef void (*fmi2StepFinished)(fmi2ComponentEnvironment, fmi2Status);
typedef struct {{
  const fmi2CallbackLogger logger;
  const fmi2CallbackAllocateMemory allocateMemory;
  const fmi2CallbackFreeMemory freeMemory;
  const fmi2StepFinished stepFinished;
  const fmi2ComponentEnvironment componentEnvironment;
}} fmi2CallbackFunctions;
#define fmi2True 1
#define fmi2False 0
#define FMI2_EXPORT __attribute__((visibility("default")))
"""
"""The platform types, the callback structure and the export attribute (a template)."""

FMI2_COMMON = r"""/* ---- common functions (FMI 2.0, 2.1.6) ---- */
FMI2_EXPORT const char* fmi2GetTypesPlatform(void) {{ return "default"; }}
FMI2_EXPORT const char* fmi2GetVersion(void) {{ return "2.0"; }}
"""
"""``fmi2GetTypesPlatform`` and ``fmi2GetVersion`` (a template)."""


def empty_accessors(instance: str, accessors: tuple[str, ...]) -> str:
    """Getters and setters of a variable type the FMU has none of (FMI 2.0, 2.1.7).

    A call with no value reference is legal and returns ``fmi2OK``; any other fails with
    ``fmi2Error`` through the layer's ``fail``.

    Parameters
    ----------
    instance : str
        The C type of the layer's instance (``Plant``, ``Instance``).
    accessors : tuple of str
        ``"GetBoolean"``, ``"SetString"`` …: the accessor and its variable type.

    Returns
    -------
    str
        A ``str.format`` template (braces doubled) of the C definitions.
    """
    parts = []
    for accessor in accessors:
        kind = accessor[3:]
        head = f"FMI2_EXPORT fmi2Status fmi2{accessor}("
        value = ("const " if accessor.startswith("Set") else "") + f"fmi2{kind} value[]"
        parts.append(
            f"{head}fmi2Component c, const fmi2ValueReference vr[], size_t nvr,\n"
            f"{' ' * len(head)}{value}) {{{{\n"
            "  (void)vr; (void)value;\n"
            f'  return nvr ? fail(({instance}*)c, fmi2Error, "fmi2{accessor}: no {kind} '
            'variables") : fmi2OK;\n}}\n'
        )
    return "\n".join(parts)
