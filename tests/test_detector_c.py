"""The generated C library: built with its Makefile by the system compiler, replayed on a log.

Reference: the Python online detector (:class:`workbench.deploy.OnlineDetector`) on the same
log. The C replay program below reads the log's CSV, steps the library once per row and prints
r, the threshold and the alarms. Tolerance: 1e-9 N·m on r and the threshold (the two evaluate
the same expressions, CasADi's generated C against the compiled library and numpy, in another
order of floating-point operations: measured ≤ 1e-13 N·m on tx40), the alarms identical.
"""

from __future__ import annotations

import shutil
import subprocess

import numpy as np
import pandas as pd
import pytest

from fmus import build_plant_fmu
from identification.toolchain import c_compiler
from workbench.cli import main
from workbench.deploy import DetectorConfig, OnlineDetector
from workbench.simulation.runs import SimulationSettings, simulate_trajectory
from workbench.simulation.sensors import ExternalTorque

pytestmark = pytest.mark.skipif(
    c_compiler() is None or shutil.which("make") is None, reason="needs a C compiler and make"
)

REPLAY = r"""#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include "detector.h"
/* Reads a CSV (header; t, q_meas1..n, tau_m1..n[, theta_meas1..n]) from stdin, prints per
   sample r1..n threshold1..n alarm1..n. */
int main(void) {
  char line[65536];
  double q[DETECTOR_AXES], tau[DETECTOR_AXES], theta[DETECTOR_AXES];
  double r[DETECTOR_AXES], thr[DETECTOR_AXES];
  int alarm[DETECTOR_AXES], j;
  detector_t* d = detector_new();
  if (!d || !fgets(line, sizeof line, stdin)) return 1;
  while (fgets(line, sizeof line, stdin)) {
    char* p = line;
    strtod(p, &p);
    for (j = 0; j < DETECTOR_AXES; ++j) q[j] = strtod(p + 1, &p);
    for (j = 0; j < DETECTOR_AXES; ++j) tau[j] = strtod(p + 1, &p);
    if (DETECTOR_ELASTIC) for (j = 0; j < DETECTOR_AXES; ++j) theta[j] = strtod(p + 1, &p);
    if (detector_step(d, q, tau, DETECTOR_ELASTIC ? theta : NULL, r, thr, alarm)) return 2;
    for (j = 0; j < DETECTOR_AXES; ++j) printf("%.17g,", r[j]);
    for (j = 0; j < DETECTOR_AXES; ++j) printf("%.17g,", thr[j]);
    for (j = 0; j < DETECTOR_AXES; ++j)
      printf("%d%c", alarm[j], j + 1 < DETECTOR_AXES ? ',' : '\n');
  }
  detector_free(d);
  return 0;
}
"""
TOLERANCE = 1e-9


def _log(model, folder, duration):
    settings = SimulationSettings(duration=duration, ts=1e-3, speed=1.0, kappa=2e-5)
    collision = ExternalTorque(axis=3, amplitude=10.0, start=0.8, duration=0.2)
    record = simulate_trajectory(build_plant_fmu(model.robot, elastic=model.elastic), model,
                                 "T1", settings, [collision])  # fmt: skip
    blocks = {"q_meas": record.q_meas, "tau_m": record.tau_m}
    if model.elastic:
        blocks["theta_meas"] = record.theta_meas
    frame = pd.DataFrame({"t": record.timepts} | {
        f"{name}{j + 1}": values[:, j] for name, values in blocks.items() for j in range(model.n)
    })  # fmt: skip
    path = folder / ("elastic.csv" if model.elastic else "rigid.csv")
    frame.to_csv(path, index=False, float_format="%.17g")
    return path, frame


@pytest.fixture(scope="module")
def logs(tx40_model, elastic_model, tmp_path_factory):
    folder = tmp_path_factory.mktemp("logs")
    return {False: _log(tx40_model, folder, 1.2), True: _log(elastic_model, folder, 1.2)}


CASES = [
    ("rigid direct", 'kind = "direct"\n', False),
    ("rigid observer", 'kind = "observer"\ngain = 50.0\npersistence = 2\n', False),
    ("elastic fl2", 'robot = "tx40-elastic"\nmodel = "elastic"\ndifferentiation = "D2"\n', True),
    ("elastic observer", 'robot = "tx40-elastic"\nmodel = "elastic"\nkind = "observer"\n', True),
]


@pytest.mark.parametrize(("name", "text", "elastic"), CASES, ids=[c[0] for c in CASES])
def test_c_library_replays_the_python_detector(logs, tmp_path, name, text, elastic):
    path, frame = logs[elastic]
    config = tmp_path / "detector.toml"
    config.write_text(f"[detector]\nduration = 1.2\nkappa = 2e-5\n{text}")
    c_dir = tmp_path / "c"
    assert main(["detector", "build", str(config), "--c-dir", str(c_dir)]) == 0
    compiler = c_compiler()
    subprocess.run(["make", "-s", f"CC={compiler}"], cwd=c_dir, check=True)
    (c_dir / "replay.c").write_text(REPLAY)
    subprocess.run([compiler, "-O2", "-std=c99", "-Wall", "-Werror", "replay.c", "-I.", "-L.",
                    "-ldetector", "-lm", "-o", "replay"], cwd=c_dir, check=True)  # fmt: skip
    with path.open() as log:
        done = subprocess.run([str(c_dir / "replay")], stdin=log, capture_output=True, text=True,
                              check=True)  # fmt: skip
    replayed = np.loadtxt(done.stdout.splitlines(), delimiter=",")
    detector = OnlineDetector.from_config(DetectorConfig.from_file(config))
    theta = frame.filter(like="theta_meas").to_numpy() if elastic else None
    python = detector.run(frame.filter(like="q_meas").to_numpy(),
                          frame.filter(like="tau_m").to_numpy(), theta)  # fmt: skip
    n = detector.n
    np.testing.assert_allclose(replayed[:, :n], python.residual, rtol=0, atol=TOLERANCE)
    np.testing.assert_allclose(replayed[:, n : 2 * n], python.threshold, rtol=0, atol=TOLERANCE)
    np.testing.assert_array_equal(replayed[:, 2 * n :].astype(bool), python.alarm)
    assert python.alarm[800:1000, 2].any(), "the collision on axis 3 is flagged"


def test_build_needs_an_output(tmp_path, capsys):
    """``detector build`` without -o or --c-dir is refused with exit status 2."""
    assert main(["detector", "build"]) == 2
    assert "give -o detector.fmu, --c-dir DIR, or both" in capsys.readouterr().err


def test_print_config_is_the_default_detector_table(capsys):
    """``detector build --print-config`` prints a table that reads back as the defaults."""
    import tomllib

    assert main(["detector", "build", "--print-config"]) == 0
    printed = tomllib.loads(capsys.readouterr().out)
    assert DetectorConfig.from_mapping(printed, source="printed") == DetectorConfig(
        source="printed"
    )
