"""``workbench bench cosim``: the co-simulation master's speed against the FMU's own cost.

Measured in one run on the tx40 rigid plant FMU over 10 s at 1 kHz (each figure the median of
several repeats after a warm-up; the FMU build is cached and not timed):

- the closed loop of :func:`workbench.simulation.closed_loop.simulate_closed_loop` (T1
  reference, PID, encoder quantization, recording), in steps per second and µs per step;
- the FMU's own ``fmi2DoStep`` cost, called through the cached function pointer, open loop
  under a constant torque of twice each axis's Coulomb level F_s (every axis slides: a torque
  below F_s would leave the plant stuck, which costs less and measures nothing);
- the driver's full step (set, get, doStep, get) without the controller, under that torque;
- ``fmpy.simulate_fmu`` open loop on the same FMU, same step and output interval.

Targets: ≥ 50 000 closed-loop steps per second, at most 2.5× the FMU's doStep cost (the
controller and the encoders run in C beside the compiled step,
:mod:`workbench.simulation.native_loop`), and faster than ``fmpy.simulate_fmu``.
"""

from __future__ import annotations

import numpy as np

from fmus import simulate_open_loop
from fmus.build import build_plant_fmu
from fmus.driver import FMUDriver
from identification import DynamicModel, load_robot
from identification.defaults import home_posture
from workbench.bench.timing import median_seconds
from workbench.simulation.closed_loop import ClosedLoopConfig, simulate_closed_loop
from workbench.simulation.controller import gains_from_model
from workbench.simulation.runs import robot_trajectory


def _driver_costs(fmu, torque: np.ndarray, n_steps: int, repeats: int) -> tuple[float, float]:
    """Seconds per raw fmi2DoStep and per driver step, open loop with a constant torque."""
    with FMUDriver(fmu, n_steps=n_steps) as driver:
        driver.inputs[:, : torque.size] = torque
        driver.step(0)
        do_step, component, ts = driver._do_step, driver._component, driver.ts

        def raw():
            for k in range(n_steps):
                do_step(component, k * ts, ts, 1)

        step = driver.step

        def full():
            for k in range(n_steps):
                step(k)
            driver._checked = 0

        state = driver.get_state()

        def replayed(work):
            def run():
                driver.set_state(state)
                work()

            return run

        costs = (
            median_seconds(replayed(raw), repeats) / n_steps,
            median_seconds(replayed(full), repeats) / n_steps,
        )
        driver.free_state(state)
    return costs


def benchmark_cosim(
    robot_name: str = "tx40", *, duration: float = 10.0, ts: float = 1e-3, repeats: int = 3
) -> dict:
    """Measure the closed loop, the FMU's doStep and ``fmpy.simulate_fmu`` (module docstring).

    Parameters
    ----------
    robot_name : str
        A catalog robot (its rigid plant FMU).
    duration : float
        Simulated time (s).
    ts : float
        Communication step (s).
    repeats : int
        Timed repeats; the median is reported.

    Returns
    -------
    dict
        Figures in steps/s and µs/step, their ratios and whether each target is met.
    """
    robot = load_robot(robot_name)
    fmu = build_plant_fmu(robot)
    config = ClosedLoopConfig(
        trajectory=robot_trajectory("T1", robot),
        gains=gains_from_model(DynamicModel(robot, evaluation="mapped"), q=home_posture(robot)),
        duration=duration,
        ts=ts,
    )
    n_steps = config.n_steps
    closed = median_seconds(lambda: simulate_closed_loop(fmu, config), repeats)
    sliding = 2.0 * np.array([joint.Fs for joint in robot.joints])
    do_step, driver_step = _driver_costs(fmu, sliding, n_steps, repeats)
    simulate = median_seconds(
        lambda: simulate_open_loop(fmu, stop_time=duration, ts=ts, output_interval=ts),
        repeats,
    )
    closed_us = 1e6 * closed / n_steps
    return {
        "robot": robot_name,
        "steps": n_steps,
        "ts": ts,
        "repeats": repeats,
        "closed_loop_steps_per_s": n_steps / closed,
        "closed_loop_us_per_step": closed_us,
        "real_time_factor": duration / closed,
        "fmu_do_step_us": 1e6 * do_step,
        "driver_step_us": 1e6 * driver_step,
        "fmpy_simulate_fmu_steps_per_s": n_steps / simulate,
        "fmpy_simulate_fmu_us_per_step": 1e6 * simulate / n_steps,
        "closed_loop_over_do_step": closed_us / (1e6 * do_step),
        "speedup_over_simulate_fmu": simulate / closed,
        "targets": {
            "at_least_50000_steps_per_s": bool(n_steps / closed >= 50_000),
            "within_2.5x_of_do_step": bool(closed_us <= 2.5 * 1e6 * do_step),
            "faster_than_simulate_fmu": bool(closed < simulate),
        },
    }


def format_cosim_benchmark(result: dict) -> str:
    """A plain-text summary of :func:`benchmark_cosim`'s result.

    Parameters
    ----------
    result : dict
        What :func:`benchmark_cosim` returns.

    Returns
    -------
    str
        The summary lines.
    """
    targets = result["targets"]
    mark = {True: "met", False: "not met"}
    return "\n".join(
        [
            f"co-simulation of {result['robot']} (rigid), {result['steps']} steps of "
            f"{result['ts'] * 1e3:g} ms, median of {result['repeats']}",
            f"closed loop        {result['closed_loop_steps_per_s']:>10.0f} steps/s "
            f"{result['closed_loop_us_per_step']:>7.2f} µs/step "
            f"({result['real_time_factor']:.0f}x real time)",
            f"FMU fmi2DoStep     {'':>18}{result['fmu_do_step_us']:>7.2f} µs",
            f"driver step        {'':>18}{result['driver_step_us']:>7.2f} µs "
            "(set, get, doStep, get)",
            f"fmpy.simulate_fmu  {result['fmpy_simulate_fmu_steps_per_s']:>10.0f} steps/s "
            f"{result['fmpy_simulate_fmu_us_per_step']:>7.2f} µs/step",
            f"targets: >= 50000 steps/s {mark[targets['at_least_50000_steps_per_s']]}; "
            f"<= 2.5x doStep ({result['closed_loop_over_do_step']:.2f}x) "
            f"{mark[targets['within_2.5x_of_do_step']]}; faster than simulate_fmu "
            f"({result['speedup_over_simulate_fmu']:.1f}x) "
            f"{mark[targets['faster_than_simulate_fmu']]}",
        ]
    )


__all__ = ["benchmark_cosim", "format_cosim_benchmark"]
