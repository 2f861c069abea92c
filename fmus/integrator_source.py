"""C source of the plant's integrator: RK4 steps of the forward dynamics with stick–slip
Coulomb friction (the model part of :mod:`fmus.wrapper_source`, the same for FMI 2.0 and 3.0).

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
taken from the modes found anew (stuck, or sliding back). Breakaways are located the same way:
while an axis is stuck, its holding torque f_S is evaluated at the step's end (modes held; the
derivative there is the next step's first stage, so a step without an event costs nothing
more), and where F_s − |f_S| has changed sign within the step (gravity changing as another axis
moves, Coriolis, the elastic plant's spring K(q − θ)) the step ends at that time and the axis
breaks away from there. A stuck axis integrates q̈ = 0 from
q̇ = 0, so its position does not change by a single bit, and the ``qdd`` output — the first
stage of the step the plant takes from the current state and inputs — is exactly zero there.
``qdd`` is the acceleration at the communication point (what the study pairs with q, q̇ and τ
of the same row, so that the dynamics hold exactly on every row); on a row whose step holds a
stop or a breakaway it is the acceleration before the event, and the trapezoid of ``qdd``
misses that row's change of q̇ by about |q̈|·ts/2 (first order, on event rows only).
Why this and not a Karnopp velocity band |q̇| < ε or LuGre: a band lets the velocity creep inside
it (q not constant) and asks for an ε tied to the step; LuGre's bristle dynamics are stiff
(σ0 ~ 1e5 N·m/rad) for an explicit RK4 at 1 ms and creep by design (pre-sliding). Cost per RK4
step: a step without a stop costs the same four model evaluations as before, plus up to n
breakaway solves of a ≤ n×n system at its start (only when an axis is at rest); a stop costs
about 3 model evaluations per root-finding iteration (typically 5–10 iterations) and one more
step, a located breakaway one evaluation more per iteration. Measured on this 2-core machine
(best of 3 runs of 20 000 communication steps of 1 ms through :class:`fmus.driver.FMUDriver`,
τ = G + c·F_s·sin 2πt on all axes from q0 = 0): rigid tx40, 1 substep, at rest 2.0 µs per step,
c = 2 2.7 µs, c = 20 3.1 µs, ±50 F_s switched every 10 ms 9.8 µs; elastic tx40, 8 substeps,
11.2, 17.3, 24.1 and 38.0 µs (F_sm for F_s). Zeno chains end at a guard of
:data:`MAX_STOPS_PER_AXIS` times the number of friction axes located events per RK4 step, a
total over the axes (not a count per axis).
"""

MAX_STOPS_PER_AXIS = 2
"""Scales the guard against Zeno chains: at most ``MAX_STOPS_PER_AXIS`` × (friction axes) events
(stops and breakaways, a total over all axes, not a count per axis) are located inside one RK4
step; past it, the rest of the step is taken whole with the modes held, any velocity that
crossed zero then set to zero and any breakaway left to the next step's start."""

MODEL_SOURCE = r"""/* ---- model: M x = b by Cholesky (M = L L^T, column-major, lead. dim. n) */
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

/* The holding torques f_S = b_S - A_S a of the stuck axes (0 on the sliding ones). */
static void holding_torques(const double* a_matrix, const double* b, const int* mode,
                            const double* a, double* f) {{
  int i, k;
  for (i = 0; i < N_AXES; ++i) {{
    f[i] = 0.0;
    if (mode[i]) continue;
    f[i] = b[i];
    for (k = 0; k < N_AXES; ++k) f[i] -= a_matrix[i + k * N_AXES] * a[k];
  }}
}}

/* Accelerations of one friction side, A a = b - F_s mode, and the stuck axes' holding torques
   (into f). With resolve, the modes are first set from the velocities (sign, 0 at exactly zero
   velocity) and the stuck axis whose holding torque exceeds F_s the most is released in the
   direction of f_S, one at a time, until every stuck axis holds (at most N_AXES releases). */
static int side_accelerations(const double* a_matrix, const double* b, const double* coulomb,
                              const double* v, int* mode, int resolve, double* a, double* f) {{
  double r[N_AXES];
  int i, round;
  if (resolve)
    for (i = 0; i < N_AXES; ++i) mode[i] = v[i] > 0.0 ? 1 : (v[i] < 0.0 ? -1 : 0);
  for (round = 0; round <= N_AXES; ++round) {{
    int worst = -1;
    double excess = 0.0;
    for (i = 0; i < N_AXES; ++i) r[i] = b[i] - coulomb[i] * mode[i];
    if (solve_free(a_matrix, r, mode, a)) return -1;
    holding_torques(a_matrix, b, mode, a, f);
    if (!resolve) return 0;
    for (i = 0; i < N_AXES; ++i)
      if (!mode[i] && fabs(f[i]) - coulomb[i] > excess) {{
        excess = fabs(f[i]) - coulomb[i];
        worst = i;
      }}
    if (worst < 0) return 0;
    mode[worst] = f[worst] > 0.0 ? 1 : -1;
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
  if (side_accelerations(p->mass, b, COULOMB, qd, p->s.friction_mode, resolve, xdot + N_AXES,
                         p->holding))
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
                           p->s.friction_mode + N_AXES, resolve, xdot + 3 * N_AXES,
                           p->holding + N_AXES))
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

/* The step's event function at x, modes held: the least of mode * velocity over the marked
   sliding axes and of F_s - |f_S| over the watched stuck axes (one model evaluation when any is
   watched). It turns negative once a sliding axis has reversed or a stuck one has broken away. */
static int event_margin(Plant* p, const double* x, const int* marked, const int* watched,
                        int any_watched, double* g) {{
  double scratch[N_STATE];
  int i;
  *g = INFINITY;
  if (any_watched && derivatives(p, x, scratch, 0)) return -1;
  for (i = 0; i < N_VEL; ++i) {{
    if (marked[i] && p->s.friction_mode[i] * x[velocity_index(i)] < *g)
      *g = p->s.friction_mode[i] * x[velocity_index(i)];
    if (watched[i] && COULOMB[i] - fabs(p->holding[i]) < *g) *g = COULOMB[i] - fabs(p->holding[i]);
  }}
  return 0;
}}

/* The first time in (0, h] at which a marked axis's velocity reaches zero or a watched stuck
   axis's holding torque reaches F_s, by the Illinois variant of regula falsi (Dowell and
   Jarratt 1971) on the RK4 step of that length; xb gets the state there (just past the event). */
static int locate_event(Plant* p, const double* x0, const double* k1, double h, const int* marked,
                        const int* watched, int any_watched, double* xb, double* stop) {{
  double a = 0.0, b = h, ga, gb, xc[N_STATE];
  int side = 0, iteration;
  if (event_margin(p, x0, marked, watched, any_watched, &ga) ||
      event_margin(p, xb, marked, watched, any_watched, &gb))
    return -1;
  for (iteration = 0; iteration < ROOT_ITERATIONS && gb < 0.0 && b - a > ROOT_TOLERANCE * h;
       ++iteration) {{
    double c = ga > 0.0 ? b - gb * (b - a) / (gb - ga) : 0.5 * (a + b), gc;
    if (!(c > a && c < b)) c = 0.5 * (a + b);
    if (rk4_stages(p, x0, k1, c, xc) || event_margin(p, xc, marked, watched, any_watched, &gc))
      return -1;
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

/* Mark the sliding axes whose velocity has reached or crossed zero at x1 and, from the holding
   torques at x1 (p->holding), the stuck axes that no longer hold; the number marked. */
static int mark_events(const Plant* p, const double* x1, int* marked, int* watched,
                       int* any_watched) {{
  int i, count = 0;
  *any_watched = 0;
  for (i = 0; i < N_VEL; ++i) {{
    int mode = p->s.friction_mode[i];
    marked[i] = mode != 0 && mode * x1[velocity_index(i)] <= 0.0;
    watched[i] = mode == 0 && fabs(p->holding[i]) > COULOMB[i];
    *any_watched |= watched[i];
    count += marked[i] + watched[i];
  }}
  return count;
}}

/* One RK4 step of size h with the friction modes held. A sliding axis whose velocity reaches
   zero inside the step, or a stuck axis whose holding torque reaches F_s there, ends the step
   at that time (located by locate_event); a stopping axis is stopped, and the rest of h is
   taken from the modes found anew (stuck, sliding back, or broken away). With a stuck axis, the
   derivative at the step's end (modes held) gives the holding torques there; without an event,
   it is the next step's first stage (the modes found there would be the same). At most
   MAX_STOPS events are located per step (a total over the axes); past it, the rest of the step
   is taken whole, its crossed velocities set to zero and its breakaways left to the next. */
static int rk4_step(Plant* p, double h) {{
  double x0[N_STATE], k1[N_STATE], x1[N_STATE], k_end[N_STATE], remaining = h;
  int marked[N_VEL], watched[N_VEL], events;
  for (events = 0; remaining > 0.0; ++events) {{
    int i, any, any_watched = 0, stuck = 0;
    double stop = remaining;
    if (current_derivatives(p)) return -1;
    memcpy(x0, p->s.x, sizeof x0);
    memcpy(k1, p->s.xdot, sizeof k1);
    if (rk4_stages(p, x0, k1, remaining, x1)) return -1;
    for (i = 0; i < N_VEL; ++i) stuck |= p->s.friction_mode[i] == 0;
    if (stuck && derivatives(p, x1, k_end, 0)) return -1;
    any = mark_events(p, x1, marked, watched, &any_watched);
    if (any && events < MAX_STOPS &&
        locate_event(p, x0, k1, remaining, marked, watched, any_watched, x1, &stop))
      return -1;
    memcpy(p->s.x, x1, sizeof x1);
    if (any) stop_axes(p, marked);
    p->s.xdot_valid = stuck && !any;
    if (p->s.xdot_valid) memcpy(p->s.xdot, k_end, sizeof k_end);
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
