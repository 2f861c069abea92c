"""``workbench bench detector``: the online detector's cost per sample, in every form, one run.

- the detector FMU's ``fmi2DoStep`` (µs per sample) beside the plant FMU's ``fmi2DoStep``,
  both called raw through ctypes in the same run (target: the detector ≤ 2× the plant);
- the FMI 3.0 detector FMU's ``fmi3DoStep`` beside the FMI 3.0 plant FMU's, the same way
  (same target);
- the generated C library's ``detector_step`` (µs per sample), timed by a C program;
- the Python chunked path (:meth:`OnlineDetector.run`) in samples per second (target: ≥ 100×
  real time at ts);
- ``workbench detect`` on a long log (default one hour at 1 kHz, 6 axes, Parquet) in a child
  process: its time and peak resident memory (target ≤ 1 GB). The log repeats a co-simulated
  10 s record with t continued, so its tile boundaries are jumps: a load, not a scenario.
"""

from __future__ import annotations

import ctypes
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import numpy as np

from fmus import build_plant_fmu
from fmus.detector_runner import DetectorFMU
from fmus.driver import FMUDriver
from fmus.fmi3_slave import bind_calls3
from identification.toolchain import c_compiler
from workbench.bench.timing import median_seconds
from workbench.deploy import DetectorConfig, OnlineDetector
from workbench.deploy.codegen import build_detector_fmu, write_c_library
from workbench.simulation.runs import SimulationSettings, simulate_trajectory

TIMER = r"""#define _POSIX_C_SOURCE 199309L
#include <stdio.h>
#include <stdlib.h>
#include <time.h>
#include "detector.h"
int main(int argc, char** argv) {
  long n = atol(argv[1]), k, j;
  double r[DETECTOR_AXES], thr[DETECTOR_AXES], q[DETECTOR_AXES], tau[DETECTOR_AXES];
  int alarm[DETECTOR_AXES];
  struct timespec a, b;
  detector_t* d = detector_new();
  for (j = 0; j < DETECTOR_AXES; ++j) { q[j] = 0.1 * j; tau[j] = 1.0; }
  clock_gettime(CLOCK_MONOTONIC, &a);
  for (k = 0; k < n; ++k) {
    q[0] = 0.5 * (double)k * 1e-5;
    detector_step(d, q, tau, q, r, thr, alarm);
  }
  clock_gettime(CLOCK_MONOTONIC, &b);
  printf("%.6f\n", ((b.tv_sec - a.tv_sec) * 1e9 + (b.tv_nsec - a.tv_nsec)) / 1e3 / n);
  detector_free(d);
  return 0;
}
"""


def _record(detector: OnlineDetector, duration: float):
    model = detector.parts.model
    settings = SimulationSettings(duration=duration, ts=detector.parts.config.ts, speed=1.0,
                                  kappa=detector.parts.config.kappa)  # fmt: skip
    fmu = build_plant_fmu(model.robot, elastic=model.elastic)
    return fmu, simulate_trajectory(fmu, model, "T1", settings)


def _step_cost(do_step, component, ts: float, n_steps: int, repeats: int) -> float:
    """Seconds per ``do_step(component, t_k, ts, 1)``, the median of ``repeats`` loops."""

    def steps():
        for k in range(n_steps):
            do_step(component, k * ts, ts, 1)

    return median_seconds(steps, repeats) / n_steps


def _fmu_step_costs(detector_fmu, plant_fmu, sample, n_steps: int, repeats: int):
    """``fmi2DoStep`` (or ``fmi3DoStep``) of the detector and the plant FMU, s per step.

    The FMI 2.0 detector's through fmpy's ctypes function, the FMI 3.0 one's through a cached
    pointer (:func:`fmus.fmi3_slave.bind_calls3`), the plant's through its driver's.
    """
    instance = DetectorFMU(detector_fmu)
    instance.run(*sample)
    if instance.fmi_version == "3.0":
        values = 2 * instance.n
        _, _, do_step = bind_calls3(instance.fmu.dll, input_values=values, output_values=values)
        component = ctypes.c_void_p(instance.fmu.component)
    else:
        do_step, component = instance.fmu.fmi2DoStep, instance.fmu.component
    detector_cost = _step_cost(do_step, component, instance.ts, n_steps, repeats)
    instance.close()
    with FMUDriver(plant_fmu, n_steps=n_steps) as driver:
        driver.inputs[:, : driver.n] = sample[1][0]
        driver.step(0)
        plant_cost = _step_cost(driver._do_step, driver._component, driver.ts, n_steps, repeats)
    return detector_cost, plant_cost


def _c_library_cost(detector: OnlineDetector, n_steps: int) -> float | None:
    compiler = c_compiler()
    if compiler is None:
        return None
    with tempfile.TemporaryDirectory() as folder:
        write_c_library(detector, folder)
        subprocess.run(["make", "-s", f"CC={compiler}"], cwd=folder, check=True)
        (Path(folder) / "timer.c").write_text(TIMER)
        subprocess.run([compiler, "-O2", "-std=c99", "timer.c", "-I.", "-L.", "-ldetector", "-lm",
                        "-o", "timer"], cwd=folder, check=True)  # fmt: skip
        done = subprocess.run([str(Path(folder) / "timer"), str(n_steps)], capture_output=True,
                              text=True, check=True)  # fmt: skip
    return float(done.stdout)


def _long_log(record, seconds: float, path: Path) -> int:
    """A Parquet log of ``seconds`` repeating the record, t continued (module docstring)."""
    import pyarrow as pa
    import pyarrow.parquet as pq

    rows, n = record.timepts.size, record.n
    tiles = int(np.ceil(seconds / (rows * record.ts)))
    writer = None
    for tile in range(tiles):
        columns = {"t": (tile * rows + np.arange(rows)) * record.ts}
        columns |= {f"q_meas{j + 1}": record.q_meas[:, j] for j in range(n)}
        columns |= {f"tau_m{j + 1}": record.tau_m[:, j] for j in range(n)}
        table = pa.table(columns)
        writer = writer or pq.ParquetWriter(path, table.schema)
        writer.write_table(table)
    writer.close()
    return tiles * rows


DETECT_CHILD = (
    "import resource, sys\n"
    "from workbench.cli import main\n"
    "status = main(sys.argv[1:])\n"
    "print(resource.getrusage(resource.RUSAGE_SELF).ru_maxrss)\n"
    "sys.exit(status)\n"
)
"""``workbench detect`` in a child that prints its own peak RSS (KiB): the compiler runs of the
benchmark's builds are not counted."""


def _detect_run(log: Path, config: Path, out: Path) -> tuple[float, float]:
    start = time.perf_counter()
    done = subprocess.run([sys.executable, "-c", DETECT_CHILD, "detect", str(log), "--detector",
                           str(config), "--out", str(out)], check=True, capture_output=True,
                          text=True)  # fmt: skip
    elapsed = time.perf_counter() - start
    return elapsed, int(done.stdout.strip().splitlines()[-1]) / 1024.0


def benchmark_detector(
    *, n_steps: int = 20_000, repeats: int = 3, log_seconds: float = 3600.0
) -> dict:
    """Measure the detector FMU, the C library, the Python path and ``detect`` (module docstring).

    Parameters
    ----------
    n_steps : int
        Steps per timed loop of the FMUs and the C library.
    repeats : int
        Timed repeats (median).
    log_seconds : float
        Length of the log ``workbench detect`` monitors (0 skips it).

    Returns
    -------
    dict
        The figures, each with its target and whether it is met.
    """
    config = DetectorConfig()
    detector = OnlineDetector.from_config(config)
    plant_fmu, record = _record(detector, 10.0)
    sample = (record.q_meas[:1], record.tau_m[:1])
    detector_fmu = build_detector_fmu(detector)
    fmu_cost, plant_cost = _fmu_step_costs(detector_fmu, plant_fmu, sample, n_steps, repeats)
    model = detector.parts.model
    fmu3_cost, plant3_cost = _fmu_step_costs(
        build_detector_fmu(detector, fmi_version="3.0"),
        build_plant_fmu(model.robot, elastic=model.elastic, fmi_version="3.0"),
        sample, n_steps, repeats,
    )  # fmt: skip
    c_cost = _c_library_cost(detector, 50 * n_steps)

    def python_path():
        detector.reset()
        for start in range(0, record.timepts.size, 5000):
            detector.run(record.q_meas[start : start + 5000], record.tau_m[start : start + 5000])

    samples_per_second = record.timepts.size / median_seconds(python_path, repeats)
    real_time = samples_per_second * config.ts
    result = {
        "detector": detector.label,
        "detector_fmu_do_step_us": fmu_cost * 1e6,
        "plant_fmu_do_step_us": plant_cost * 1e6,
        "fmu_ratio": fmu_cost / plant_cost,
        "fmu_target_met": fmu_cost <= 2.0 * plant_cost,
        "detector_fmu3_do_step_us": fmu3_cost * 1e6,
        "plant_fmu3_do_step_us": plant3_cost * 1e6,
        "fmu3_ratio": fmu3_cost / plant3_cost,
        "fmu3_target_met": fmu3_cost <= 2.0 * plant3_cost,
        "c_library_step_us": c_cost,
        "c_library_ratio": None if c_cost is None else c_cost * 1e-6 / plant_cost,
        "c_library_target_met": None if c_cost is None else c_cost * 1e-6 <= 2.0 * plant_cost,
        "python_samples_per_s": samples_per_second,
        "python_real_time_factor": real_time,
        "python_target_met": real_time >= 100.0,
    }
    if log_seconds > 0:
        with tempfile.TemporaryDirectory() as folder:
            log, toml = Path(folder) / "log.parquet", Path(folder) / "detector.toml"
            rows = _long_log(record, log_seconds, log)
            toml.write_text("[detector]\n")
            elapsed, peak_mb = _detect_run(log, toml, Path(folder) / "out")
        result |= {
            "detect_log_rows": rows,
            "detect_seconds": elapsed,
            "detect_peak_rss_mb": peak_mb,
            "detect_memory_target_met": peak_mb <= 1024.0,
        }
    return result


def _met(flag) -> str:
    return "n/a" if flag is None else ("met" if flag else "not met")


def format_detector_benchmark(result: dict) -> str:
    """The figures with their targets, one a line.

    Parameters
    ----------
    result : dict
        :func:`benchmark_detector`'s result.

    Returns
    -------
    str
        The text.
    """
    lines = [
        f"online detector {result['detector']}:",
        f"  detector FMU fmi2DoStep {result['detector_fmu_do_step_us']:.2f} µs/sample, plant FMU "
        f"fmi2DoStep {result['plant_fmu_do_step_us']:.2f} µs ({result['fmu_ratio']:.2f}x; "
        f"target <= 2x: {_met(result['fmu_target_met'])})",
        f"  detector FMU fmi3DoStep {result['detector_fmu3_do_step_us']:.2f} µs/sample, plant "
        f"FMU fmi3DoStep {result['plant_fmu3_do_step_us']:.2f} µs ({result['fmu3_ratio']:.2f}x; "
        f"target <= 2x: {_met(result['fmu3_target_met'])})",
    ]
    if result["c_library_step_us"] is not None:
        lines.append(
            f"  C library detector_step {result['c_library_step_us']:.2f} µs/sample "
            f"({result['c_library_ratio']:.2f}x the plant's step; target <= 2x: "
            f"{_met(result['c_library_target_met'])})"
        )
    lines.append(
        f"  Python chunked path {result['python_samples_per_s']:.0f} samples/s = "
        f"{result['python_real_time_factor']:.0f}x real time (target >= 100x: "
        f"{_met(result['python_target_met'])})"
    )
    if "detect_seconds" in result:
        lines.append(
            f"  workbench detect on {result['detect_log_rows']} rows: "
            f"{result['detect_seconds']:.1f} s, peak RSS {result['detect_peak_rss_mb']:.0f} MB "
            f"(target <= 1024 MB: {_met(result['detect_memory_target_met'])})"
        )
    return "\n".join(lines)
