"""The C wrapper of the generated detector: its state and one sample a call (``detector.c``).

The same recursion as the Python streams (:mod:`workbench.detection.online`,
:mod:`workbench.detection.online_observer`): the filter's transposed direct form II
(:func:`filters.discrete.state_space`), the reversal zone's counters, the observer's
r_k = drive_k + a r_{k−1} on the residual and on Ψ = Φ_O L, the first-order filters of |h|,
and the alarm's run lengths. ``{constants}`` comes from
:func:`fmus.detector_source.constants_source`.
"""

from __future__ import annotations

from fmus.detector_source import DetectorSpec, constants_source

WRAPPER = r"""#include <math.h>
#include <stdlib.h>
#include <string.h>
{include}
{constants}
#define ORDER_ALLOC (ORDER > 0 ? ORDER : 1)
{linkage}int detector_terms(const double** arg, double** res, long long int* iw, double* w,
                          int mem);

struct detector {{
  double k;
  int persistence, started;
  long long samples;
  double taps[SIDES][PASSES][N_AXES][ORDER_ALLOC];
  long long since[N_VEL];
  int beyond[N_AXES];
  double bd[N_VEL], bdd[N_VEL];
  double r[N_AXES], psi[N_AXES * WIDTH], p_prev[N_AXES], beta_prev[N_AXES], tau_prev[N_AXES];
  double ypl_prev[N_AXES * WIDTH], yul_prev[N_AXES * WIDTH];
  double fp_d[N_AXES], fu_d[N_AXES], fp_c[N_AXES], fu_c[N_AXES];
  double out0[N_AXES], out1[N_AXES], out2[N_AXES], ypl[N_AXES * WIDTH], yul[N_AXES * WIDTH];
  double dp[N_AXES], du[N_AXES], jabs[N_AXES * N_AXES];
  const double* arg[SZ_ARG + 1];
  double* res[SZ_RES + 1];
  long long int iw[SZ_IW + 1];
  double w[SZ_W + 1];
}};

static double run_pass(double* z, double u) {{
  double y = FILTER_B[0] * u + (ORDER > 0 ? z[0] : 0.0);
  int i;
  for (i = 0; i < ORDER; ++i) {{
    double next = (i + 1 < ORDER) ? z[i + 1] : 0.0;
    z[i] = next + FILTER_B[i + 1] * u - FILTER_A[i + 1] * y;
  }}
  return y;
}}

/* (b0 + b1 z^-1)/(1 - pole z^-1), transposed direct form II: y = b0 x + s; s = b1 x + pole y. */
static double first_order(double* s, double b0, double b1, double pole, double x) {{
  double y = b0 * x + *s;
  *s = b1 * x + pole * y;
  return y;
}}

void detector_set_k({api}detector_t* d, double k) {{
  int v;
  d->k = k;
  for (v = 0; v < N_VEL; ++v) {{
    d->bd[v] = A_D[v] + k * SIGMA_D[v];
    d->bdd[v] = A_DD[v] + k * SIGMA_DD[v];
  }}
}}

void detector_set_persistence({api}detector_t* d, int persistence) {{
  d->persistence = persistence < 1 ? 1 : persistence;
}}

void detector_reset({api}detector_t* d) {{
  double k = d->k;
  int persistence = d->persistence, v;
  memset(d, 0, sizeof *d);
  for (v = 0; v < N_VEL; ++v) d->since[v] = 1LL << 40;
  detector_set_k(d, k);
  d->persistence = persistence;
}}

detector_t* detector_new(void) {{
  detector_t* d = (detector_t*)calloc(1, sizeof(detector_t));
  if (!d) return NULL;
  d->k = DEFAULT_K;
  d->persistence = DEFAULT_PERSISTENCE;
  detector_reset(d);
  return d;
}}

void detector_free({api}detector_t* d) {{ free(d); }}

static void start(detector_t* d, const double* const* enc) {{
  int s, j, p, i;
  for (s = 0; s < SIDES; ++s)
    for (j = 0; j < N_AXES; ++j) {{
      double u = enc[s][j];
      for (p = 0; p < PASSES; ++p) {{
        for (i = 0; i < ORDER; ++i) d->taps[s][p][j][i] = UNIT_STATE[i] * u;
        u = FILTER_B[0] * u + (ORDER > 0 ? d->taps[s][p][j][0] : 0.0);
      }}
    }}
}}

static int zone_of(detector_t* d, int v, double velocity) {{
  if (fabs(velocity) <= d->bd[v]) d->since[v] = 0;
  else if (d->since[v] < (1LL << 40)) d->since[v] += 1;
  return d->since[v] <= MEMORY;
}}

static double absolute_b1(double b0, double b1, double a) {{
  return fabs(a * b0 + b1) - fabs(a) * fabs(b0);
}}

int detector_step({api}detector_t* d, const double* q_meas, const double* tau_m,
                  const double* theta_meas, double* r, double* threshold, int* alarm) {{
  const double* enc[2] = {{q_meas, theta_meas}};
  double vel[SIDES * N_AXES], acc[SIDES * N_AXES];
  int s, j, c;
  for (j = 0; j < N_AXES; ++j) {{
    if (!isfinite(q_meas[j]) || !isfinite(tau_m[j])) return -1;
    if (SIDES == 2 && (!theta_meas || !isfinite(theta_meas[j]))) return -1;
  }}
  if (!d->started) start(d, enc);
  for (s = 0; s < SIDES; ++s)
    for (j = 0; j < N_AXES; ++j) {{
      vel[s * N_AXES + j] = run_pass(d->taps[s][0][j], enc[s][j]);
      acc[s * N_AXES + j] =
          PASSES == 2 ? run_pass(d->taps[s][PASSES - 1][j], vel[s * N_AXES + j]) : 0.0;
    }}
#if !OBSERVER
  d->arg[0] = q_meas; d->arg[1] = vel; d->arg[2] = acc;
  if (SIDES == 2) {{
    d->arg[3] = theta_meas; d->arg[4] = vel + N_AXES; d->arg[5] = acc + N_AXES;
    d->arg[6] = d->bd; d->arg[7] = d->bdd;
  }} else {{
    d->arg[3] = d->bd; d->arg[4] = d->bdd;
  }}
  d->res[0] = d->out0; d->res[1] = d->out1; d->res[2] = d->out2;
  if (detector_terms(d->arg, d->res, d->iw, d->w, 0)) return -2;
  for (j = 0; j < N_AXES; ++j) {{
    double coulomb = 0.0;
    for (s = 0; s < SIDES; ++s) {{
      int v = s * N_AXES + j;
      coulomb = coulomb + (d->k * COULOMB_STD[v] + 4.0 * COULOMB_LEVEL[v] * zone_of(d, v, vel[v]));
    }}
    r[j] = d->out0[j] - tau_m[j];
    threshold[j] = d->k * d->out1[j] + d->out2[j] + coulomb;
  }}
#else
  {{
    double zone[N_VEL], input[N_VEL], jump[N_AXES];
    d->arg[0] = q_meas; d->arg[1] = vel; d->arg[2] = d->bd;
    d->res[0] = d->out0; d->res[1] = d->out1; d->res[2] = d->ypl; d->res[3] = d->yul;
    d->res[4] = d->dp; d->res[5] = d->du; d->res[6] = d->jabs;
    if (detector_terms(d->arg, d->res, d->iw, d->w, 0)) return -2;
    for (j = 0; j < N_AXES; ++j) {{
      double a = OBS_A[j], g = OBS_G[j], c0 = OBS_C0[j], c1 = OBS_C1[j], drive = 0.0, sum = 0.0;
      if (d->started) {{
        drive = (d->out0[j] - d->p_prev[j]) * g;
        drive -= d->out1[j] * c0;
        drive -= d->beta_prev[j] * c1;
        drive -= ZOH ? (c0 + c1) * d->tau_prev[j] : c0 * tau_m[j] + c1 * d->tau_prev[j];
      }}
      d->r[j] = drive + a * d->r[j];
      for (c = 0; c < WIDTH; ++c) {{
        int e = j * WIDTH + c;
        double psi_drive = 0.0;
        if (d->started) {{
          psi_drive = (d->ypl[e] - d->ypl_prev[e]) * g;
          psi_drive -= d->yul[e] * c0;
          psi_drive -= d->yul_prev[e] * c1;
        }}
        d->psi[e] = psi_drive + a * d->psi[e];
        sum += d->psi[e] * d->psi[e];
        d->ypl_prev[e] = d->ypl[e];
        d->yul_prev[e] = d->yul[e];
      }}
      d->out2[j] = sqrt(sum);
    }}
    for (s = 0; s < N_VEL; ++s) {{
      zone[s] = zone_of(d, s, vel[s]);
      input[s] = d->k * COULOMB_STD[s] + 2.0 * COULOMB_LEVEL[s] * zone[s];
    }}
    for (j = 0; j < N_AXES; ++j) {{
      double diagonal = fabs(d->jabs[j * N_AXES + j]);
      jump[j] = 2.0 * COULOMB_LEVEL[j] * VELOCITY_LAG * zone[j] /
                (diagonal > 1e-12 ? diagonal : 1e-12);
    }}
    for (j = 0; j < N_AXES; ++j) {{
      double a = OBS_A[j], g = OBS_G[j], c0 = OBS_C0[j], c1 = OBS_C1[j], momentum = 0.0;
      double bp0 = fabs(g), bp1 = absolute_b1(g, -g, a);
      double bu0 = fabs(c0), bu1 = absolute_b1(c0, c1, a);
      double pole = fabs(a), joint_input = input[j] + (SIDES == 2 ? input[N_AXES + j] : 0.0);
      double differentiation = first_order(&d->fp_d[j], bp0, bp1, pole, d->dp[j]) +
                               first_order(&d->fu_d[j], bu0, bu1, pole, d->du[j]);
      double coulomb;
      for (c = 0; c < N_AXES; ++c) momentum += d->jabs[j * N_AXES + c] * jump[c];
      coulomb = first_order(&d->fu_c[j], bu0, bu1, pole, joint_input) +
                first_order(&d->fp_c[j], bp0, bp1, pole, momentum);
      r[j] = d->r[j];
      threshold[j] = d->k * d->out2[j] + differentiation + coulomb;
      d->p_prev[j] = d->out0[j];
      d->beta_prev[j] = d->out1[j];
      d->tau_prev[j] = tau_m[j];
    }}
  }}
#endif
  for (j = 0; j < N_AXES; ++j) {{
    d->beyond[j] = fabs(r[j]) > threshold[j] ? d->beyond[j] + 1 : 0;
    alarm[j] = d->beyond[j] >= d->persistence && d->samples >= SETTLE_SAMPLES;
  }}
  d->samples += 1;
  d->started = 1;
  return 0;
}}
"""


def wrapper_source(spec: DetectorSpec, *, standalone: bool = True) -> str:
    """``detector.c``: the state and the per-sample step around ``detector_terms``.

    Parameters
    ----------
    spec : DetectorSpec
        The detector.
    standalone : bool
        For the static library (includes ``detector.h``, ``detector_terms`` in its own file);
        False inside the FMU's single translation unit (everything static).

    Returns
    -------
    str
        The C source.
    """
    include = '#include "detector.h"' if standalone else "typedef struct detector detector_t;"
    return WRAPPER.format(
        include=include,
        constants=constants_source(spec),
        linkage="" if standalone else "static ",
        api="",
    )
