"""Data conditioning for identification: from recorded signals to an observation problem.

The usual chain for inverse-dynamics identification (Gautier 1997, "Dynamic identification of
robots with power model"; Gautier & Poignet 2001):

1. positions (joint, and motor for elastic robots) low-pass filtered without phase shift
   (Butterworth forward and backward), cutting the quantization noise before differentiation;
   the torques optionally by the same filter (``filter_torques``). Off by default: the
   decimation low-pass of step 3 already band-limits both sides of (5), and a torque filter
   below the decimated Nyquist frequency makes the residual samples correlated, so that
   σ²(WᵀW)⁻¹ underestimates the covariance (measured on tx40: 56 % instead of 98 % of the
   parameters within 3σ). The price of leaving it off is that the band between the position
   cut-off and the decimated Nyquist frequency is in τ but not in W;
2. velocities and accelerations by a differentiation scheme: zero-phase central differences by
   default, or any :mod:`filters` scheme (D1, D2, a user filter) — a linear-phase FIR scheme is
   realigned by its group delay, an IIR one is not (its phase lag then biases the estimate);
3. parallel filtering and decimation: the torques and every column of the observation matrix pass
   the same zero-phase decimation low-pass (linear filtering commutes with the linear model), and
   are kept one sample in ``decimation``;
4. the samples near both ends, where the zero-phase filters have not settled, are dropped;
5. optionally, the rows of an equation j near stiction — where joint (or motor) j moves slower
   than ``min_speed`` within the filters' reach — are left out: there the friction is anywhere in
   [−F_s, F_s], not F_s sign(q̇), and the row violates (5).
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Literal

import numpy as np
import scipy.ndimage
import scipy.signal

from filters import DiscreteFilter, apply_filter, filter_by_name
from identification.observation import IdentificationError, ObservationProblem

DerivativeScheme = Literal["central", "D1", "D2", "backward"]


@dataclass(frozen=True)
class Conditioning:
    """How recorded signals become an observation problem (see the module docstring).

    Parameters
    ----------
    position_cutoff : float or None, optional
        Cut-off (Hz) of the zero-phase Butterworth low-pass on positions; None: no filtering.
    filter_order : int, optional
        Order of that Butterworth filter (applied forward and backward: twice the attenuation).
    derivative : {"central", "D1", "D2", "backward"} or DiscreteFilter, optional
        Differentiation scheme for q̇ and q̈ (the filter applied twice for q̈, as (15)).
    decimation : int, optional
        Keep one sample in ``decimation`` after the parallel low-pass; 1 keeps all.
    settle_time : float, optional
        Time (s) dropped at each end of the record, where the filters have not settled.
    filter_torques : bool, optional
        Low-pass the torques by the position filter too (see the module docstring).
    min_speed : float, optional
        Rows of equation j are left out where axis j moves slower than this (rad/s) within the
        filters' reach (``stiction_reach`` samples, plus the decimation filter's); 0 keeps all.
    stiction_reach : int, optional
        Samples around a slow sample whose rows are left out too.
    """

    position_cutoff: float | None = 20.0
    filter_order: int = 4
    derivative: DerivativeScheme | DiscreteFilter = "central"
    decimation: int = 10
    settle_time: float = 0.1
    filter_torques: bool = False
    min_speed: float = 0.0
    stiction_reach: int = 20

    def check(self, ts: float) -> None:
        """Refuse settings that cannot work at sampling time ``ts``.

        Parameters
        ----------
        ts : float
            Sampling time of the record (s).

        Raises
        ------
        IdentificationError
            When the position cut-off is not below the Nyquist frequency, the decimation is not
            an integer ≥ 1, or the settle time or minimum speed is negative.
        """
        nyquist = 0.5 / ts
        if self.position_cutoff is not None and not 0 < self.position_cutoff < nyquist:
            raise IdentificationError(
                f"position_cutoff = {self.position_cutoff} Hz must lie in (0, {nyquist:g}) Hz"
            )
        if self.decimation < 1 or int(self.decimation) != self.decimation:
            raise IdentificationError(f"decimation = {self.decimation} must be an integer ≥ 1")
        if self.settle_time < 0:
            raise IdentificationError(f"settle_time = {self.settle_time} s must be ≥ 0")
        if self.min_speed < 0:
            raise IdentificationError(f"min_speed = {self.min_speed} rad/s must be ≥ 0")


def sampling_time_of(timepts: np.ndarray, *, ts: float | None = None) -> float:
    """The uniform sampling time of a time column, checked against ``ts`` when given.

    Parameters
    ----------
    timepts : numpy.ndarray
        (N,) sample times (s), N ≥ 2.
    ts : float, optional
        Expected sampling time (s).

    Returns
    -------
    float
        The median step (s).

    Raises
    ------
    IdentificationError
        When the samples are not uniformly spaced (relative 1e-6) or do not match ``ts``.
    """
    steps = np.diff(np.asarray(timepts, dtype=float))
    if steps.size == 0 or np.any(steps <= 0):
        raise IdentificationError("the time column must increase strictly, with ≥ 2 samples")
    step = float(np.median(steps))
    irregular = np.flatnonzero(np.abs(steps - step) > 1e-6 * step)
    if irregular.size:
        raise IdentificationError(
            f"sampling is not uniform: {irregular.size} steps differ from {step:g} s, the first "
            f"between samples {irregular[0]} and {irregular[0] + 1}"
        )
    if ts is not None and abs(step - ts) > 1e-6 * ts:
        raise IdentificationError(f"the data are sampled at {step:g} s, not at ts = {ts:g} s")
    return step


def _smooth(x: np.ndarray, conditioning: Conditioning, ts: float) -> np.ndarray:
    if conditioning.position_cutoff is None:
        return x
    sos = scipy.signal.butter(
        conditioning.filter_order, conditioning.position_cutoff, fs=1.0 / ts, output="sos"
    )
    return scipy.signal.sosfiltfilt(sos, x, axis=0)


def _group_delay(filt: DiscreteFilter) -> int | None:
    """Delay in samples of a linear-phase FIR differentiator (antisymmetric taps), else None."""
    b = np.asarray(filt.numerator, dtype=float)
    if len(filt.denominator) == 1 and np.allclose(b, -b[::-1]) and (len(b) - 1) % 2 == 0:
        return (len(b) - 1) // 2
    return None


def differentiate(
    x: np.ndarray, ts: float, scheme: DerivativeScheme | DiscreteFilter
) -> tuple[np.ndarray, np.ndarray]:
    """First and second derivatives of sampled signals ``x`` by ``scheme``.

    A linear-phase FIR scheme is realigned by its group delay (the last value repeated at the
    end); an IIR one is not.

    Parameters
    ----------
    x : numpy.ndarray
        (N, n) samples (rad).
    ts : float
        Sampling time (s).
    scheme : {"central", "D1", "D2", "backward"} or DiscreteFilter
        ``"central"``: zero-phase central differences (:func:`numpy.gradient`); otherwise the
        filter G applied once and twice, as (14), (15).

    Returns
    -------
    first, second : numpy.ndarray
        (N, n) first (rad/s) and second (rad/s²) derivatives.
    """
    if isinstance(scheme, str) and scheme == "central":
        first = np.gradient(x, ts, axis=0)
        return first, np.gradient(first, ts, axis=0)
    filt = scheme if isinstance(scheme, DiscreteFilter) else filter_by_name(scheme, ts=ts)
    first, second = (apply_filter(filt, x, passes=passes) for passes in (1, 2))
    delay = _group_delay(filt)
    if delay:
        first = np.concatenate([first[delay:], np.repeat(first[-1:], delay, axis=0)])
        second = np.concatenate([second[2 * delay :], np.repeat(second[-1:], 2 * delay, axis=0)])
    return first, second


def _moving(states, conditioning: Conditioning, factor: int) -> np.ndarray:
    """(N, rows) mask: False where the equation's axis is near stiction (see module docstring)."""
    # Elastic rows are the link equations (joint speeds) then the motor ones (motor speeds).
    speed = np.hstack([np.abs(states[1])] + ([np.abs(states[4])] if len(states) == 6 else []))
    if conditioning.min_speed <= 0:
        return np.ones(speed.shape, dtype=bool)
    reach = conditioning.stiction_reach + (10 * factor if factor > 1 else 0)
    slow = scipy.ndimage.maximum_filter1d(
        (speed < conditioning.min_speed).astype(np.uint8), 2 * reach + 1, axis=0
    )
    return ~slow.astype(bool)


def _check_finite(**signals) -> None:
    """Refuse recorded signals holding NaN or Inf, with their count and first samples: the
    zero-phase filters would spread one bad value over the whole record."""
    for name, values in signals.items():
        if values is None:
            continue
        bad = ~np.all(np.isfinite(np.asarray(values, dtype=float)), axis=1)
        if bad.any():
            samples = np.flatnonzero(bad)
            shown = ", ".join(str(k) for k in samples[:10]) + (" …" if samples.size > 10 else "")
            raise IdentificationError(
                f"{name}: {samples.size} samples hold NaN or Inf, at samples {shown}"
            )


def conditioned_problem(
    model,
    timepts: np.ndarray,
    q: np.ndarray,
    tau_m: np.ndarray,
    *,
    theta: np.ndarray | None = None,
    conditioning: Conditioning | None = None,
    ts: float | None = None,
    metadata: dict | None = None,
) -> ObservationProblem:
    """Build the observation problem of (5) or (6) from recorded positions and torques.

    Parameters
    ----------
    model : identification.DynamicModel
        Rigid, or elastic (then ``theta`` is required).
    timepts : numpy.ndarray
        (N,) sample times (s), uniformly spaced.
    q, tau_m : numpy.ndarray
        (N, n) measured joint positions (rad) and motor torques (N·m).
    theta : numpy.ndarray, optional
        (N, n) measured motor positions after the reduction (elastic model).
    conditioning : Conditioning, optional
        Default :class:`Conditioning`.
    ts : float, optional
        Expected sampling time; checked against ``timepts``.
    metadata : dict, optional
        Provenance kept with the estimate.

    Returns
    -------
    ObservationProblem
        The decimated rows of W and y, the true base parameters of ``model`` and the
        conditioning settings in its metadata.

    Raises
    ------
    IdentificationError
        Non-uniform or mismatched sampling, bad conditioning settings, a missing ``theta``, or a
        record too short for the filters to settle.
    """
    conditioning = conditioning or Conditioning()
    _check_finite(q=q, tau_m=tau_m, theta=theta)
    step = sampling_time_of(timepts, ts=ts)
    conditioning.check(step)
    signals = [np.asarray(q, dtype=float)]
    if model.elastic:
        if theta is None:
            raise IdentificationError("the elastic model needs motor positions theta")
        signals.append(np.asarray(theta, dtype=float))
    states = []
    for signal in signals:
        smooth = _smooth(signal, conditioning, step)
        states.extend([smooth, *differentiate(smooth, step, conditioning.derivative)])
    regressor = model.regressor(*states)
    torque = np.asarray(tau_m, dtype=float)
    if conditioning.filter_torques:
        torque = _smooth(torque, conditioning, step)
    if model.elastic:
        torque = np.hstack([np.zeros_like(torque), torque])
    factor = int(conditioning.decimation)
    if factor > 1:
        regressor = scipy.signal.decimate(regressor, factor, ftype="fir", axis=0, zero_phase=True)
        torque = scipy.signal.decimate(torque, factor, ftype="fir", axis=0, zero_phase=True)
    drop = round(conditioning.settle_time / (step * factor))
    if regressor.shape[0] <= 2 * drop + 1:
        raise IdentificationError(
            f"{len(timepts)} samples: too short to drop {conditioning.settle_time} s at each end"
        )
    kept = slice(drop, regressor.shape[0] - drop)
    regressor, torque = regressor[kept], torque[kept]
    moving = _moving(states, conditioning, factor)[::factor][kept]
    count, rows, _ = regressor.shape
    rows_kept = moving.reshape(-1)
    if not rows_kept.any():
        raise IdentificationError(
            f"every row is near stiction (slower than min_speed = {conditioning.min_speed} rad/s)"
        )
    return ObservationProblem(
        matrix=regressor.reshape(count * rows, -1)[rows_kept],
        torque=torque.reshape(-1)[rows_kept],
        equation=np.tile(np.arange(rows), count)[rows_kept],
        names=model.base_names,
        model="elastic" if model.elastic else "rigid",
        robot=model.robot.name,
        true_values=model.base_values.copy(),
        metadata={
            **(metadata or {}),
            "ts": step,
            "conditioning": {
                "position_cutoff": conditioning.position_cutoff,
                "filter_order": conditioning.filter_order,
                "derivative": str(
                    getattr(conditioning.derivative, "name", conditioning.derivative)
                ),
                "decimation": factor,
                "settle_time": conditioning.settle_time,
                "filter_torques": conditioning.filter_torques,
                "min_speed": conditioning.min_speed,
                "kept_fraction": float(rows_kept.mean()),
            },
        },
    )
