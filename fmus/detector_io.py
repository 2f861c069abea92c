"""The detector FMU's inputs, outputs and sample step, shared by its FMI 2.0 and 3.0 layers.

``DetectorIO`` holds the C detector (``detector_t``, :mod:`fmus.detector_wrapper`), the inputs
set for the next sample, the outputs of the last one and the mode of the FMI state machine
(FMI 2.0 standard, section 4.2.4; FMI 3.0, section 4.3.1: both pass from instantiated to
initialization to step). The Real/Float64 value references are the same in both versions:
``q_meas[j]`` = j − 1, ``tau_m[j]`` = n + j − 1, elastic ``theta_meas[j]`` = 2n + j − 1, then
``r[j]`` = B + j − 1, ``threshold[j]`` = B + n + j − 1 with B = (sides + 1)·n, and ``k`` = B + 2n.
Plain C (no ``str.format`` template).
"""

from __future__ import annotations

DETECTOR_IO = r"""
/* ---- the detector's inputs, outputs and step (fmus.detector_io) ---- */
#define N_IN ((SIDES + 1) * N_AXES)
#define VR_R N_IN
#define VR_THRESHOLD (N_IN + N_AXES)
#define VR_K (N_IN + 2 * N_AXES)
enum { MODE_INSTANTIATED, MODE_INITIALIZATION, MODE_STEP, MODE_ERROR };
typedef struct {
  detector_t* d;
  int mode;
  double time, inputs[N_IN], r[N_AXES], threshold[N_AXES];
  int alarm[N_AXES], any;
} DetectorIO;

/* A fresh detector at rest (its k and persistence the built-in ones); 0 when out of memory. */
static int io_open(DetectorIO* io) {
  memset(io, 0, sizeof *io);
  io->d = detector_new();
  return io->d != NULL;
}

static void io_close(DetectorIO* io) {
  detector_free(io->d);
  io->d = NULL;
}

/* The Real inputs and outputs; NULL for k and for references of no Real variable. */
static double* io_real(DetectorIO* io, unsigned int vr) {
  if (vr < N_IN) return &io->inputs[vr];
  if (vr < VR_THRESHOLD) return &io->r[vr - VR_R];
  if (vr < VR_K) return &io->threshold[vr - VR_THRESHOLD];
  return NULL;
}

static int io_get_real(DetectorIO* io, unsigned int vr, double* value) {
  double* v = io_real(io, vr);
  if (vr == VR_K) *value = io->d->k;
  else if (v) *value = *v;
  else return 1;
  return 0;
}

/* Inputs at any time; k (> 0) before Step Mode only. 0 when set. */
static int io_set_real(DetectorIO* io, unsigned int vr, double value) {
  if (vr < N_IN) io->inputs[vr] = value;
  else if (vr == VR_K && io->mode < MODE_STEP && value > 0.0) detector_set_k(io->d, value);
  else return 1;
  return 0;
}

/* persistence (>= 1) before Step Mode only. 0 when set. */
static int io_set_persistence(DetectorIO* io, int value) {
  if (io->mode >= MODE_STEP || value < 1) return 1;
  detector_set_persistence(io->d, value);
  return 0;
}

/* Sample k from the inputs set at t_k: 0 done, 1 not in Step Mode, 2 an input not finite. */
static int io_step(DetectorIO* io, double t, double h) {
  int j;
  if (io->mode != MODE_STEP) return 1;
  if (detector_step(io->d, io->inputs, io->inputs + N_AXES,
                    SIDES == 2 ? io->inputs + 2 * N_AXES : NULL, io->r, io->threshold,
                    io->alarm))
    return 2;
  io->any = 0;
  for (j = 0; j < N_AXES; ++j) io->any = io->any || io->alarm[j];
  io->time = t + h;
  return 0;
}
"""
"""``DetectorIO`` and its functions, after the wrapper (``detector_*``) in the translation unit."""
