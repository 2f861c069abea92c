"""C source of the plant FMU: stick–slip RK4 integration and the FMI 2.0 (or 3.0) co-simulation
interface.

Written against the FMI 2.0 standard (Modelica Association, 2014): the platform types of section
2.1.2, the status codes of 2.1.3, the callback structure of 2.1.5, the common functions of 2.1.6
and the co-simulation functions of 4.2. The model part calls CasADi's generated ``plant_terms``
(see :mod:`fmus.plant_terms`, which leaves Coulomb friction out) and solves M x = b with a
Cholesky factorization (M is symmetric positive definite). Each communication step is split into
``substeps`` RK4 steps with the inputs held (zero-order hold). :func:`wrapper_source` fills in
the sizes and value references. The FMI 3.0 variant shares the model part and swaps the FMI
layer (:mod:`fmus.fmi3_source`).

Coulomb friction: a stick–slip model (:mod:`fmus.integrator_source`).
"""

from __future__ import annotations

from typing import Literal

from filters.errors import ConfigError
from fmus.fmi2_skeleton import FMI2_TYPES
from fmus.fmi2_source import FMI2_FUNCTIONS
from fmus.fmi3_source import FMI3_CALLBACKS, FMI3_FUNCTIONS, FMI3_LOG, FMI3_TYPES
from fmus.fmi3_stubs import fmi3_stubs
from fmus.integrator_source import MAX_STOPS_PER_AXIS, MODEL_SOURCE

FMIVersion = Literal["2.0", "3.0"]
_SIZES_AND_STATE = r"""
/* ---- sizes and value references of this plant ---- */
#define N_AXES {n}
#define ELASTIC {elastic}
#define FAULT_INJECTION {fault_injection}
#define N_STATE ({state_blocks} * N_AXES)
#define N_VEL ({friction_blocks} * N_AXES)  /* friction sides: q (, theta) */
#define MAX_STOPS {max_stops}
#define ROOT_ITERATIONS 60
#define ROOT_TOLERANCE 1e-10
#define GUID "{guid}"
#define DEFAULT_SUBSTEPS {substeps}
#define SZ_ARG {sz_arg}
#define SZ_RES {sz_res}
#define SZ_IW {sz_iw}
#define SZ_W {sz_w}
/* Real value references: blocks of N_AXES in this order (modelDescription.xml matches). */
enum {{ VR_TAU_M = 0, VR_TAU_EXT = 1, VR_Q = 2, VR_QD = 3, VR_QDD = 4, VR_THETA = 5,
       VR_THETAD = 6, VR_THETADD = 7, VR_Q0 = {q0_block} }};
#define VR_FAULT_TIME (({q0_block} + 1) * N_AXES)
#define VR_NAN_TIME (VR_FAULT_TIME + 1)
#define VR_SUBSTEPS 0
#define VR_FAULT_STATUS 1
static const double MOTOR_INERTIA[N_AXES] = {{ {motor_inertia} }};
static const double STIFFNESS[N_AXES] = {{ {stiffness} }};
static const double COULOMB[N_VEL] = {{ {coulomb} }};  /* F_s; elastic: F_sa, then F_sm */

typedef enum {{ MODE_INSTANTIATED, MODE_INITIALIZATION, MODE_STEP, MODE_TERMINATED, MODE_ERROR }}
  Mode;

/* Everything fmi2GetFMUstate copies: the plant's whole state, nothing else. */
typedef struct {{
  unsigned int magic;
  Mode mode;
  double time;
  double x[N_STATE];     /* q, qd (, theta, thetad) */
  double xdot[N_STATE];  /* derivative at (x, inputs), valid when xdot_valid */
  int xdot_valid;
  int friction_mode[N_VEL];  /* per friction side and axis: +1, -1 sliding, 0 stuck */
  double tau_m[N_AXES], tau_ext[N_AXES], q0[N_AXES];
  int substeps;
  double fault_time, nan_time;
  int fault_status;
}} PlantState;
#define STATE_MAGIC 0x504c4e54u

typedef struct {{
  PlantState s;
"""

_FMI2_CALLBACKS = r"""  const fmi2CallbackFunctions* callbacks;
"""

_WORKSPACE = r"""  char name[128];
  int logging;
  const casadi_real* arg[SZ_ARG + 1];
  casadi_real* res[SZ_RES + 1];
  casadi_int iw[SZ_IW + 1];
  casadi_real w[SZ_W + 1];
  double mass[N_AXES * N_AXES], h1[N_AXES], h2[N_AXES];
  double holding[N_VEL];  /* stuck axes' holding torques f_S at the last evaluation */
}} Plant;

"""

_FMI2_LOG = (
    r"""static void log_message(Plant* p, fmi2Status status, const char* category, """
    r"""const char* text) {{
  if (p->callbacks && p->callbacks->logger && (p->logging || status > fmi2Warning))
    p->callbacks->logger(p->callbacks->componentEnvironment, p->name, status, category, "%s",
                         text);
}}

"""
)


def _c_array(values) -> str:
    return ", ".join(repr(float(v)) for v in values)


def wrapper_source(
    *,
    n: int,
    elastic: bool,
    guid: str,
    substeps: int,
    work_sizes: dict[str, int],
    motor_inertia,
    stiffness,
    coulomb,
    fault_injection: bool = False,
    fmi_version: FMIVersion = "2.0",
    array_variables: bool = False,
) -> str:
    """The FMI 2.0 (or 3.0) wrapper and stick–slip RK4 integrator in C, for ``n`` axes.

    It expects CasADi's generated ``plant_terms`` above it in the same translation unit. The
    value references are the ones :func:`fmus.model_description.plant_variables` lists; the
    FMI 3.0 wrapper (:mod:`fmus.fmi3_source`) adds ``time`` and moves the integer parameters
    after the Float64 ones (FMI 3.0 value references are unique across types) and, with
    ``array_variables``, takes each block's reference as the whole block of n values.

    Parameters
    ----------
    n : int
        Number of axes.
    elastic : bool
        Elastic-joint plant (2)–(3) (state q, q̇, θ, θ̇) instead of the rigid one (1).
    guid : str
        The FMU's GUID (FMI 3.0: instantiation token), checked at instantiation.
    substeps : int
        Default RK4 steps per communication step.
    work_sizes : dict of str to int
        Sizes of CasADi's work arrays (:attr:`fmus.plant_terms.PlantTerms.work_sizes`).
    motor_inertia : array_like
        (n,) diagonal of J_mot (zeros for the rigid plant).
    stiffness : array_like
        (n,) diagonal of K (zeros for the rigid plant).
    coulomb : array_like
        Coulomb levels (N·m, :attr:`fmus.plant_terms.PlantTerms.coulomb`): (n,) F_s, or (2n,)
        F_sa then F_sm for the elastic plant.
    fault_injection : bool
        Compile in the fault-injection parameters.
    fmi_version : {"2.0", "3.0"}
        FMI version of the wrapper.
    array_variables : bool
        FMI 3.0 only: each block's value reference stands for its n values.

    Returns
    -------
    str
        The C source, to follow the generated terms (with the FMI 3.0 stubs for "3.0").

    Raises
    ------
    ConfigError
        When ``fmi_version`` is neither "2.0" nor "3.0".
    """
    if fmi_version == "3.0":
        template = (
            FMI3_TYPES + _SIZES_AND_STATE + FMI3_CALLBACKS + _WORKSPACE + FMI3_LOG + MODEL_SOURCE
        ) + FMI3_FUNCTIONS
    elif fmi_version == "2.0":
        template = (
            FMI2_TYPES + _SIZES_AND_STATE + _FMI2_CALLBACKS + _WORKSPACE + _FMI2_LOG + MODEL_SOURCE
        ) + FMI2_FUNCTIONS
    else:
        raise ConfigError(f"fmi_version must be '2.0' or '3.0', got {fmi_version!r}")
    source = template.format(
        n=n,
        elastic=int(elastic),
        fault_injection=int(fault_injection),
        state_blocks=4 if elastic else 2,
        guid=guid,
        substeps=substeps,
        q0_block=8 if elastic else 5,
        sz_arg=work_sizes["arg"],
        sz_res=work_sizes["res"],
        sz_iw=work_sizes["iw"],
        sz_w=work_sizes["w"],
        motor_inertia=_c_array(motor_inertia),
        stiffness=_c_array(stiffness),
        coulomb=_c_array(coulomb),
        friction_blocks=2 if elastic else 1,
        max_stops=MAX_STOPS_PER_AXIS * (2 if elastic else 1) * n,
        array_variables=int(array_variables),
    )
    return source if fmi_version == "2.0" else source + fmi3_stubs()
