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

Coulomb friction: a switched (hybrid) stick–slip model with the velocity zero crossings located
inside the step, in the event-driven manner of Karnopp (1985, "Computer simulation of stick-slip
friction in mechanical dynamic systems", J. Dyn. Sys. Meas. Control 107(1)) and of the
stick–slip switching of Pfeiffer and Glocker (1996, "Multibody Dynamics with Unilateral
Contacts"). Every friction axis — the rigid joints, or the elastic plant's joint side (q̇, F_sa)
and motor side (θ̇, F_sm) — is in a mode: sliding (+1/−1, friction −F_s·mode) or stuck (q̈ = 0).
At the start of each RK4 step the modes are found from the state: an axis with non-zero
velocity slides its way; the axes at exactly zero velocity form the stuck set S, the free ones F
solve M_FF q̈_F = (τ − h − F_s·mode)_F, and the stuck axis whose holding torque
f_S = (τ − h)_S − M_SF q̈_F exceeds its F_s the most breaks away in the direction of f_S, one at
a time until all the others hold (|f_S| ≤ F_s). The step is then taken with the modes held, so
RK4 integrates a smooth field and keeps its order; a sliding axis whose velocity reaches zero
within the step ends it there (the stop time found by the Illinois regula falsi on the RK4 step
of that length, to 1e-10 of the step), its velocity is set to zero and the rest of the step is
taken from the modes found anew (stuck, or sliding back). A stuck axis integrates q̈ = 0 from
q̇ = 0, so its position does not change by a single bit, and the ``qdd`` output — the first
stage of the step the plant takes from the current state and inputs — is exactly zero there.
Why this and not a Karnopp velocity band |q̇| < ε or LuGre: a band lets the velocity creep inside
it (q not constant) and asks for an ε tied to the step; LuGre's bristle dynamics are stiff
(σ0 ~ 1e5 N·m/rad) for an explicit RK4 at 1 ms and creep by design (pre-sliding). Cost per RK4
step: a step without a stop costs the same four model evaluations as before, plus up to n
breakaway solves of a ≤ n×n system at its start (only when an axis is at rest); a stop costs
about 3 model evaluations per root-finding iteration (typically 5–10 iterations) and one more
step. A guard of :data:`MAX_STOPS_PER_AXIS` located stops per axis and step ends Zeno chains.
"""

from __future__ import annotations

from typing import Literal

from filters.errors import ConfigError
from fmus.fmi2_source import FMI2_FUNCTIONS
from fmus.fmi3_source import FMI3_CALLBACKS, FMI3_FUNCTIONS, FMI3_LOG, FMI3_TYPES
from fmus.fmi3_stubs import fmi3_stubs

FMIVersion = Literal["2.0", "3.0"]
MAX_STOPS_PER_AXIS = 2
"""Stops located inside one RK4 step, per friction axis, before the rest of the step is taken
whole (any velocity that crossed zero then set to zero): a guard against Zeno chains."""

_FMI2_TYPES = r"""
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

_MODEL = r"""/* ---- model: M x = b by Cholesky (M = L L^T, column-major, leading dim. n) ---- */
static int cholesky_solve(double* m, double* b, int n) {{
  int i, j, k;
  for (j = 0; j < n; ++j) {{
    double d = m[j + j * n];
    for (k = 0; k < j; ++k) d -= m[j + k * n] * m[j + k * n];
    if (!(d > 0.0)) return -1;
    d = sqrt(d);
    m[j + j * n] = d;
    for (i = j + 1; i < n; ++i) {{
      double v = m[i + j * n];
      for (k = 0; k < j; ++k) v -= m[i + k * n] * m[j + k * n];
      m[i + j * n] = v / d;
    }}
  }}
  for (i = 0; i < n; ++i) {{
    for (k = 0; k < i; ++k) b[i] -= m[i + k * n] * b[k];
    b[i] /= m[i + i * n];
  }}
  for (i = n - 1; i >= 0; --i) {{
    for (k = i + 1; k < n; ++k) b[i] -= m[k + i * n] * b[k];
    b[i] /= m[i + i * n];
  }}
  return 0;
}}

/* ---- stick-slip Coulomb friction (see fmus.wrapper_source's docstring) ----
   Each friction side (rigid: q; elastic: q then theta) has a mode per axis: +1 or -1 while
   sliding (friction -F_s mode, held over the step, so that RK4 integrates a smooth field) and 0
   while stuck (acceleration 0; the friction is what balances the rest, within +-F_s). */
static int velocity_index(int i) {{ return i < N_AXES ? N_AXES + i : 2 * N_AXES + i; }}

/* a of A_FF a_F = r_F, a_S = 0 on the stuck set S = {{i : mode[i] == 0}}. */
static int solve_free(const double* a_matrix, const double* r, const int* mode, double* a) {{
  double sub[N_AXES * N_AXES], rhs[N_AXES];
  int free_axes[N_AXES], nf = 0, i, k;
  for (i = 0; i < N_AXES; ++i)
    if (mode[i]) free_axes[nf++] = i;
  for (i = 0; i < nf; ++i) {{
    rhs[i] = r[free_axes[i]];
    for (k = 0; k < nf; ++k) sub[i + k * nf] = a_matrix[free_axes[i] + free_axes[k] * N_AXES];
  }}
  if (nf && cholesky_solve(sub, rhs, nf)) return -1;
  for (i = 0; i < N_AXES; ++i) a[i] = 0.0;
  for (i = 0; i < nf; ++i) a[free_axes[i]] = rhs[i];
  return 0;
}}

/* Accelerations of one friction side, A a = b - F_s mode. With resolve, the modes are first
   set from the velocities (sign, 0 at exactly zero velocity) and the stuck axis whose holding
   torque f_S = b_S - A_SF a_F exceeds F_s the most is released in the direction of f_S, one at
   a time, until every stuck axis holds (at most N_AXES releases). */
static int side_accelerations(const double* a_matrix, const double* b, const double* coulomb,
                              const double* v, int* mode, int resolve, double* a) {{
  double r[N_AXES];
  int i, k, round;
  if (resolve)
    for (i = 0; i < N_AXES; ++i) mode[i] = v[i] > 0.0 ? 1 : (v[i] < 0.0 ? -1 : 0);
  for (round = 0; round <= N_AXES; ++round) {{
    int worst = -1;
    double excess = 0.0, holding = 0.0;
    for (i = 0; i < N_AXES; ++i) r[i] = b[i] - coulomb[i] * mode[i];
    if (solve_free(a_matrix, r, mode, a)) return -1;
    if (!resolve) return 0;
    for (i = 0; i < N_AXES; ++i) {{
      double f = b[i];
      if (mode[i]) continue;
      for (k = 0; k < N_AXES; ++k) f -= a_matrix[i + k * N_AXES] * a[k];
      if (fabs(f) - coulomb[i] > excess) {{
        excess = fabs(f) - coulomb[i];
        worst = i;
        holding = f;
      }}
    }}
    if (worst < 0) return 0;
    mode[worst] = holding > 0.0 ? 1 : -1;
  }}
  return 0;
}}

/* State derivative f(x, u) in the friction modes p->s.friction_mode: rigid (1) or elastic
   (2)-(3), see fmus.plant_terms; with resolve, the modes are first found at x. */
static int derivatives(Plant* p, const double* x, double* xdot, int resolve) {{
  int j;
  double b[N_AXES];
  const double* qd = x + N_AXES;
  p->arg[0] = x;
  p->arg[1] = qd;
  p->res[0] = p->mass;
  p->res[1] = p->h1;
#if ELASTIC
  p->arg[2] = x + 2 * N_AXES;
  p->arg[3] = x + 3 * N_AXES;
  p->res[2] = p->h2;
#endif
  if (plant_terms(p->arg, p->res, p->iw, p->w, 0)) return -1;
  for (j = 0; j < N_AXES; ++j) {{
    xdot[j] = qd[j];
#if ELASTIC
    b[j] = p->s.tau_ext[j] - p->h1[j];
#else
    b[j] = p->s.tau_m[j] + p->s.tau_ext[j] - p->h1[j];
#endif
  }}
  if (side_accelerations(p->mass, b, COULOMB, qd, p->s.friction_mode, resolve, xdot + N_AXES))
    return -1;
#if ELASTIC
  {{
    double motor_mass[N_AXES * N_AXES] = {{ 0.0 }};
    for (j = 0; j < N_AXES; ++j) {{
      xdot[2 * N_AXES + j] = x[3 * N_AXES + j];
      motor_mass[j + j * N_AXES] = MOTOR_INERTIA[j];
      b[j] = p->s.tau_m[j] - p->h2[j];
    }}
    if (side_accelerations(motor_mass, b, COULOMB + N_AXES, x + 3 * N_AXES,
                           p->s.friction_mode + N_AXES, resolve, xdot + 3 * N_AXES))
      return -1;
  }}
#endif
  return 0;
}}

/* The derivative at the current state and inputs, its friction modes found there (the
   qdd output and the first stage of the next step). */
static int current_derivatives(Plant* p) {{
  if (!p->s.xdot_valid) {{
    if (derivatives(p, p->s.x, p->s.xdot, 1)) return -1;
    p->s.xdot_valid = 1;
  }}
  return 0;
}}

/* One classical Runge-Kutta step of size h from x0 with first stage k1, modes held. */
static int rk4_stages(Plant* p, const double* x0, const double* k1, double h, double* out) {{
  double k2[N_STATE], k3[N_STATE], k4[N_STATE], y[N_STATE];
  int i;
  for (i = 0; i < N_STATE; ++i) y[i] = x0[i] + 0.5 * h * k1[i];
  if (derivatives(p, y, k2, 0)) return -1;
  for (i = 0; i < N_STATE; ++i) y[i] = x0[i] + 0.5 * h * k2[i];
  if (derivatives(p, y, k3, 0)) return -1;
  for (i = 0; i < N_STATE; ++i) y[i] = x0[i] + h * k3[i];
  if (derivatives(p, y, k4, 0)) return -1;
  for (i = 0; i < N_STATE; ++i)
    out[i] = x0[i] + h / 6.0 * (k1[i] + 2.0 * k2[i] + 2.0 * k3[i] + k4[i]);
  return 0;
}}

/* min of mode * velocity over the marked sliding axes: < 0 once one of them has reversed. */
static double crossing_margin(const Plant* p, const double* x, const int* marked) {{
  double g = INFINITY;
  int i;
  for (i = 0; i < N_VEL; ++i)
    if (marked[i] && p->s.friction_mode[i] * x[velocity_index(i)] < g)
      g = p->s.friction_mode[i] * x[velocity_index(i)];
  return g;
}}

/* The first time in (0, h] at which a marked axis's velocity reaches zero, by the Illinois
   variant of regula falsi (Dowell and Jarratt 1971) on the RK4 step of that length; xb gets
   the state there (its marked velocity at or just past zero). */
static int locate_stop(Plant* p, const double* x0, const double* k1, double h, const int* marked,
                       double* xb, double* stop) {{
  double a = 0.0, b = h, ga = crossing_margin(p, x0, marked), gb = crossing_margin(p, xb, marked);
  double xc[N_STATE];
  int side = 0, iteration;
  for (iteration = 0; iteration < ROOT_ITERATIONS && gb < 0.0 && b - a > ROOT_TOLERANCE * h;
       ++iteration) {{
    double c = ga > 0.0 ? b - gb * (b - a) / (gb - ga) : 0.5 * (a + b), gc;
    if (!(c > a && c < b)) c = 0.5 * (a + b);
    if (rk4_stages(p, x0, k1, c, xc)) return -1;
    gc = crossing_margin(p, xc, marked);
    if (gc > 0.0) {{
      a = c;
      ga = gc;
      if (side == 1) gb *= 0.5;
      side = 1;
    }} else {{
      b = c;
      gb = gc;
      memcpy(xb, xc, sizeof xc);
      if (side == -1) ga *= 0.5;
      side = -1;
    }}
  }}
  *stop = b;
  return 0;
}}

/* Set to zero the marked velocities that have reached or crossed zero in x. */
static void stop_axes(Plant* p, const int* marked) {{
  int i;
  for (i = 0; i < N_VEL; ++i)
    if (marked[i] && p->s.friction_mode[i] * p->s.x[velocity_index(i)] <= 0.0)
      p->s.x[velocity_index(i)] = 0.0;
}}

/* One RK4 step of size h with the friction modes held; a sliding axis whose velocity reaches
   zero inside the step ends the step there (located by locate_stop), is stopped, and the rest
   of h is taken from the new modes (stuck, or sliding back). */
static int rk4_step(Plant* p, double h) {{
  double x0[N_STATE], k1[N_STATE], x1[N_STATE], remaining = h;
  int marked[N_VEL], events;
  for (events = 0; remaining > 0.0; ++events) {{
    int i, any = 0;
    double stop;
    if (current_derivatives(p)) return -1;
    memcpy(x0, p->s.x, sizeof x0);
    memcpy(k1, p->s.xdot, sizeof k1);
    if (rk4_stages(p, x0, k1, remaining, x1)) return -1;
    for (i = 0; i < N_VEL; ++i) {{
      int mode = p->s.friction_mode[i];
      marked[i] = mode != 0 && mode * x1[velocity_index(i)] <= 0.0;
      any |= marked[i];
    }}
    stop = remaining;
    if (any && events < MAX_STOPS && locate_stop(p, x0, k1, remaining, marked, x1, &stop))
      return -1;
    memcpy(p->s.x, x1, sizeof x1);
    if (any) stop_axes(p, marked);
    p->s.xdot_valid = 0;
    remaining = stop < remaining ? remaining - stop : 0.0;
  }}
  return 0;
}}

/* Start at rest in q0; the elastic plant starts in static equilibrium, theta = q0 + K^-1 G(q0). */
static int initial_state(Plant* p) {{
  int j;
  memset(p->s.x, 0, sizeof(p->s.x));
  for (j = 0; j < N_AXES; ++j) p->s.x[j] = p->s.q0[j];
#if ELASTIC
  for (j = 0; j < N_AXES; ++j) p->s.x[2 * N_AXES + j] = p->s.q0[j];
  p->arg[0] = p->s.x;
  p->arg[1] = p->s.x + N_AXES;
  p->arg[2] = p->s.x + 2 * N_AXES;
  p->arg[3] = p->s.x + 3 * N_AXES;
  p->res[0] = p->mass;
  p->res[1] = p->h1;
  p->res[2] = p->h2;
  if (plant_terms(p->arg, p->res, p->iw, p->w, 0)) return -1;
  for (j = 0; j < N_AXES; ++j) p->s.x[2 * N_AXES + j] = p->s.q0[j] + p->h1[j] / STIFFNESS[j];
#endif
  p->s.xdot_valid = 0;
  return 0;
}}

static int state_is_finite(const Plant* p) {{
  int i;
  for (i = 0; i < N_STATE; ++i)
    if (!isfinite(p->s.x[i])) return 0;
  return 1;
}}

"""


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
            FMI3_TYPES + _SIZES_AND_STATE + FMI3_CALLBACKS + _WORKSPACE + FMI3_LOG + _MODEL
        ) + FMI3_FUNCTIONS
    elif fmi_version == "2.0":
        template = (
            _FMI2_TYPES + _SIZES_AND_STATE + _FMI2_CALLBACKS + _WORKSPACE + _FMI2_LOG + _MODEL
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
