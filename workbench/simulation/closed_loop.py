"""The paper's closed loop around a plant FMU: reference, PID, encoders, noise, collisions.

At each communication step k, on t_k = t0 + k·ts (Section IV of the paper):

1. the encoder reads the plant's position at t_k, quantized (:mod:`workbench.simulation.sensors`);
2. the PID (:mod:`workbench.simulation.controller`) computes τ_m,k from q_ref(t_k) and that
   measurement;
3. τ_m,k (+ optional white noise) and the scheduled τ_ext,k are held over [t_k, t_k+1) while the
   FMU steps (:class:`fmus.driver.FMUDriver`).

The rows of the recorded signals are the plant's state at t_k, its acceleration under the torque
applied at t_k, and that torque. Rigid plants feed back the joint encoder q_meas; elastic plants
(those with ``theta`` outputs) the motor encoder θ_meas, as on the paper's arm.
"""

from __future__ import annotations

import logging
import math
from collections.abc import Callable, Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Literal, Protocol

import numpy as np

from filters.errors import ConfigError, DimensionError
from fmus.driver import CHECK_EVERY, FMUDriver
from fmus.errors import FMUFault
from fmus.fmu_file import read_checked_description
from fmus.variables import VariableMap, variable_lookup
from identification.samples import TrajectorySamples
from workbench.simulation.controller import PIDController, PIDGains
from workbench.simulation.native_loop import NativeLoop
from workbench.simulation.recording import ClosedLoopResult
from workbench.simulation.sensors import (
    EncoderQuantization,
    ExternalTorque,
    TorqueNoise,
    external_torque_schedule,
    quantize,
)

logger = logging.getLogger(__name__)

Feedback = Literal["auto", "joint", "motor"]
Progress = Callable[[int, int], None]
Monitor = Callable[[int, np.ndarray, np.ndarray, "np.ndarray | None"], None]
"""``monitor(k, q_meas, tau_m, theta_meas)``: a detector stepped in the loop."""
PROGRESS_CALLS = 100


class Trajectory(Protocol):
    """A reference trajectory: anything with ``sample(timepts) -> TrajectorySamples``.

    The paper's T1 and T2 are in :mod:`workbench.simulation.trajectories`.
    """

    def sample(self, timepts: np.ndarray) -> TrajectorySamples:
        """Positions, velocities and accelerations of the reference on a time grid.

        Parameters
        ----------
        timepts : numpy.ndarray
            (N,) times t_k (s).

        Returns
        -------
        TrajectorySamples
            q_ref (rad), its velocity (rad/s) and acceleration (rad/s²) at ``timepts``.
        """
        ...


@dataclass(frozen=True)
class ClosedLoopConfig:
    """One closed-loop simulation.

    Parameters
    ----------
    trajectory : Trajectory
        Reference q_ref(t); the plant starts at rest at q_ref(t0).
    gains : PIDGains
        Controller gains (see :func:`workbench.simulation.controller.gains_from_model`).
    duration : float
        Simulated time (s); N = round(duration/ts) steps.
    ts : float
        Communication and control step (s).
    t0 : float
        Start time (s).
    quantization : EncoderQuantization
        Encoder resolutions.
    noise : TorqueNoise or None
        White torque noise on the motor torque.
    collisions : sequence of ExternalTorque
        Scheduled external torques.
    feedback : {"auto", "joint", "motor"}
        Encoder the PID uses; ``"auto"``: motor side for elastic plants, joint side otherwise.
    """

    trajectory: Trajectory
    gains: PIDGains
    duration: float = 10.0
    ts: float = 1e-3
    t0: float = 0.0
    quantization: EncoderQuantization = field(default_factory=EncoderQuantization)
    noise: TorqueNoise | None = None
    collisions: Sequence[ExternalTorque] = ()
    feedback: Feedback = "auto"

    @property
    def n_steps(self) -> int:
        """N = round(duration/ts)."""
        return round(self.duration / self.ts)

    def timepts(self) -> np.ndarray:
        """The grid t_k = t0 + k·ts, k = 0…N−1.

        Returns
        -------
        numpy.ndarray
            (N,) times (s).
        """
        return self.t0 + np.arange(self.n_steps) * self.ts


def simulate_closed_loop(
    fmu: str | Path,
    config: ClosedLoopConfig,
    *,
    mapping: VariableMap | None = None,
    parameters: dict[str, float] | None = None,
    progress: Progress | None = None,
    monitor: Monitor | None = None,
) -> ClosedLoopResult:
    """Run the closed loop of the module docstring on a plant FMU.

    Parameters
    ----------
    fmu : path
        A plant FMU (built by :func:`fmus.build.build_plant_fmu` or an external one).
    config : ClosedLoopConfig
        What to simulate.
    mapping : VariableMap, optional
        Our variable names → the FMU's (external FMUs).
    parameters : dict, optional
        Further start values of FMU parameters, by the FMU's names (``{"substeps": 4}``).
    progress : callable, optional
        ``progress(done, total)`` about every 1 % of the steps, and once at the end.
    monitor : callable, optional
        ``monitor(k, q_meas, tau_m, theta_meas)`` at every step, after the plant's step, with
        the encoders at t_k and the torque applied from t_k (``theta_meas`` None for a rigid
        plant): a detector co-simulated in the same loop.

    Returns
    -------
    ClosedLoopResult
        The recorded signals.

    Raises
    ------
    FMUFault
        When a call fails or an output is not finite; ``error.signals`` then holds the
        :class:`ClosedLoopResult` of the steps completed before.
    """
    timepts = config.timepts()
    q_ref = config.trajectory.sample(timepts).q  # the loop follows q alone
    q0 = q_ref[0]
    start = {f"q0[{j + 1}]": float(value) for j, value in enumerate(q0)}
    start = _existing_parameters(fmu, start, mapping) | dict(parameters or {})
    with FMUDriver(
        fmu, n_steps=config.n_steps, ts=config.ts, t0=config.t0, mapping=mapping, start_values=start
    ) as driver:
        if driver.n != config.gains.n:
            raise DimensionError(f"gains for {config.gains.n} axes, the plant has {driver.n}")
        loop = _Loop(driver, config, q_ref)
        try:
            loop.run(progress, monitor)
        except FMUFault as error:
            error.signals = loop.result(error.step)
            raise
        result = loop.result(config.n_steps)
    warn_if_coarse(result, fmu)
    return result


COARSE_FRACTION = 0.5
"""Share of moving steps with unchanged positions above which the plant's outputs are deemed
coarser than the communication step."""


def held_output_fraction(q: np.ndarray, qd: np.ndarray) -> float:
    """Share of the steps where the plant moves (|q̇| > 0) but its position output did not change.

    A plant that integrates on its own coarser grid holds its outputs between internal steps; a
    plant stepped at the communication step changes them at every moving step.

    Parameters
    ----------
    q : numpy.ndarray
        (N, n) plant positions (rad).
    qd : numpy.ndarray
        (N, n) plant velocities (rad/s).

    Returns
    -------
    float
        The held fraction in [0, 1]; 0 when the plant never moves.
    """
    moving = np.any(np.abs(qd[1:]) > 0.0, axis=1)
    if not moving.any():
        return 0.0
    held = np.all(q[1:] == q[:-1], axis=1)
    return float(np.mean(held[moving]))


def warn_if_coarse(result: ClosedLoopResult, fmu: str | Path) -> float:
    """Log a warning when the plant's outputs change more coarsely than the communication step.

    The warning is given above :data:`COARSE_FRACTION` (see :func:`held_output_fraction`).

    Parameters
    ----------
    result : ClosedLoopResult
        The recorded run.
    fmu : str or path
        The plant FMU, named in the warning.

    Returns
    -------
    float
        The held fraction of :func:`held_output_fraction`.
    """
    fraction = held_output_fraction(result.q, result.qd)
    if fraction > COARSE_FRACTION:
        logger.warning(
            "plant %s: its positions stay unchanged on %.0f %% of the moving steps of %g s; its "
            "outputs change more coarsely than the communication step (an internal step coarser "
            "than ts?), so derivatives and residuals will see a staircase",
            fmu,
            100 * fraction,
            result.ts,
        )
    return fraction


def _existing_parameters(fmu, start: dict, mapping: VariableMap | None) -> dict:
    """Keep the q0 start values the FMU has (an external FMU may have no q0 parameters)."""
    lookup = variable_lookup(read_checked_description(fmu))  # FMI 3 array elements too
    names = {name for name, (_, v) in lookup.items() if v.causality == "parameter"}
    mapping = mapping or VariableMap()
    kept = {ours: value for ours, value in start.items() if mapping.their_name(ours) in names}
    if len(kept) < len(start):
        logger.warning("FMU %s has no q0 parameters: the plant starts where it starts", fmu)
    return kept


class _Loop:
    """The per-step work, on preallocated arrays (see the module docstring)."""

    def __init__(self, driver: FMUDriver, config: ClosedLoopConfig, q_ref: np.ndarray):
        self.driver, self.config, self.q_ref = driver, config, q_ref
        n, n_steps = driver.n, config.n_steps
        elastic = driver.columns("theta") is not None
        motor = config.feedback == "motor" or (config.feedback == "auto" and elastic)
        if motor and not elastic:
            raise ConfigError("feedback 'motor' needs a plant with theta outputs (elastic)")
        self.motor_feedback = motor
        self.resolution = config.quantization.motor if motor else config.quantization.joint
        self.measured_all = driver.outputs[:, driver.columns("theta" if motor else "q")]
        self.measured = np.zeros((n_steps, n))
        self.controller = PIDController(config.gains, ts=config.ts)
        self.tau_ext = external_torque_schedule(config.collisions, config.timepts(), n)
        driver.inputs[:, n:] = self.tau_ext
        self.noise = config.noise.draw(n_steps, n) if config.noise is not None else None

    def run(self, progress: Progress | None, monitor: Monitor | None = None) -> None:
        step = self.driver.native_step
        if step is not None and NativeLoop.available():
            self._run_native(step, progress, monitor)
        else:
            self._run_python(progress, monitor)

    def _run_native(
        self, step: tuple[int, int], progress: Progress | None, monitor: Monitor | None
    ) -> None:
        """Blocks of :data:`fmus.driver.CHECK_EVERY` steps in C (:mod:`native_loop`); the
        monitor, which does not act on the loop, sees each step of a block after it."""
        driver, n_steps, n = self.driver, self.config.n_steps, self.driver.n
        loop = NativeLoop(
            self.config.gains,
            ts=self.config.ts,
            arrays={
                "reference": np.ascontiguousarray(self.q_ref, dtype=float),
                "measured_all": self.measured_all,
                "measured": self.measured,
                "torques": driver.inputs[:, :n],
                "noise": self.noise,
            },
            resolution=self.resolution,
        )
        every = max(1, math.ceil(n_steps / PROGRESS_CALLS))
        k = 0
        while k < n_steps:
            end = min(n_steps, k + CHECK_EVERY)
            stopped = loop.steps(k, end, step)
            if stopped is not None:
                code, at = stopped
                driver.step_code(code, at)  # a Warning is logged; worse raises
                end = at + 1
            driver.check_finite(end)
            if monitor is not None:
                for done in range(k, end):
                    self._monitor(monitor, done)
            if progress is not None and (end // every > k // every or end == n_steps):
                progress(end, n_steps)
            k = end

    def _run_python(self, progress: Progress | None, monitor: Monitor | None) -> None:
        driver, n_steps = self.driver, self.config.n_steps
        n, resolution = driver.n, self.resolution
        torques, measured, measured_all = driver.inputs[:, :n], self.measured, self.measured_all
        update, reference, noise = self.controller.update, self.q_ref, self.noise
        step = driver.step
        every = max(1, math.ceil(n_steps / PROGRESS_CALLS))
        for k in range(n_steps):
            row = measured[k]
            quantize(measured_all[k], resolution, out=row)
            torque = torques[k]
            update(reference[k], row, torque)
            if noise is not None:
                torque += noise[k]
            step(k)
            if monitor is not None:
                self._monitor(monitor, k)
            if progress is not None and (k + 1) % every == 0:
                progress(k + 1, n_steps)
        driver.check_finite(n_steps)
        if progress is not None and n_steps % every:
            progress(n_steps, n_steps)

    def _monitor(self, monitor: Monitor, k: int) -> None:
        """The encoders at t_k and the torque from t_k, as the recorded signals hold them."""
        driver, quantization, n = self.driver, self.config.quantization, self.driver.n
        outputs = driver.outputs[k]
        q_meas = quantize(outputs[driver.columns("q")], quantization.joint)
        theta = driver.columns("theta")
        theta_meas = None if theta is None else quantize(outputs[theta], quantization.motor)
        monitor(k, q_meas, driver.inputs[k, :n].copy(), theta_meas)

    def result(self, n_rows: int) -> ClosedLoopResult:
        """The first ``n_rows`` recorded steps."""
        driver, quantization = self.driver, self.config.quantization
        outputs = driver.outputs[:n_rows]

        def block(name: str) -> np.ndarray | None:
            columns = driver.columns(name)
            return None if columns is None else outputs[:, columns].copy()

        q, theta = block("q"), block("theta")
        qdd = block("qdd")
        return ClosedLoopResult(
            timepts=self.config.timepts()[:n_rows],
            q_ref=self.q_ref[:n_rows].copy(),
            q=q,
            qd=block("qd"),
            qdd=np.full_like(q, np.nan) if qdd is None else qdd,
            q_meas=quantize(q, quantization.joint),
            tau_m=driver.inputs[:n_rows, : driver.n].copy(),
            tau_ext=self.tau_ext[:n_rows].copy(),
            theta=theta,
            theta_meas=None if theta is None else quantize(theta, quantization.motor),
            ts=self.config.ts,
            thetad=block("thetad"),
            thetadd=block("thetadd"),
        )
