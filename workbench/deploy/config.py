"""The ``[detector]`` table: which residual runs online, on which model, with which threshold.

Every key is declared once (:func:`workbench.keys.setting`); the reader, its checks and the
commented default (``workbench detector build --print-config``) come from those declarations.
The causal bounds v_max, a_max of A_d, A_dd are fixed before the first sample: ``"trajectory"``
(the planned trajectory's, as the study's ``bounds_from = "reference"``), ``"limits"`` (the
robot's velocity limits with the per-axis ``a_max``) or ``"axes"`` (the per-axis ``v_max``,
``a_max`` lists).
"""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path
from typing import Any, Literal, get_args

import numpy as np

from filters.errors import ConfigError
from workbench.detection.bounds import check_fixed_bounds
from workbench.detection.kalman import KalmanModel
from workbench.detection.observer import ObserverForm
from workbench.keys import (
    commented_table,
    load_toml,
    read_table,
    record_from_table,
    schema_of,
    setting,
    with_key_docs,
)
from workbench.simulation.sensors import DEFAULT_RESOLUTION
from workbench.simulation.trajectories import PAPER_TRAJECTORIES

DetectorKind = Literal["direct", "observer", "kalman"]
BoundsChoice = Literal["trajectory", "limits", "axes"]


@with_key_docs
@dataclass(frozen=True)
class DetectorConfig:
    """The online detector: one field a key of the ``[detector]`` table (module docstring).

    Parameters
    ----------
    source : str
        Where it was read from, for messages.
    """

    robot: str = setting("tx40", "catalog name (workbench robots) or a robot file (TOML, URDF)")
    model: Literal["rigid", "elastic"] = setting(
        "rigid", "dynamic model (elastic: the summed equation fl2 (23))",
        choices=("rigid", "elastic"),
    )  # fmt: skip
    estimate: str = setting("", "an identification estimate.json; else uncertainty below")
    uncertainty: str = setting(
        "U1", "a U-configuration drawn as the study draws it", choices=("U1", "U2")
    )
    seed: int = setting(0, "the study's seed of the U-configuration's draw", minimum=0)
    differentiation: str = setting("D1", 'D1 (11), D2 (12), "backward", or a filters_file filter')
    filters_file: str = setting("", "a TOML file with [filters.NAME] num = [...], den = [...]")
    kind: DetectorKind = setting(
        "direct",
        "direct residual (16), momentum observer or Kalman filter of tau_ext",
        choices=get_args(DetectorKind),
    )
    gain: float = setting(30.0, "K_O (1/s) of the observer", positive=True)
    observer_form: ObserverForm = setting(
        "exact", "the observer's discrete form", choices=get_args(ObserverForm)
    )
    intensity: float = setting(
        100.0, "q_tau of the Kalman filter's random walk ((N.m)^2/s)", positive=True
    )
    kalman_model: KalmanModel = setting(
        "random-walk", "how the Kalman filter's tau_ext evolves", choices=get_args(KalmanModel)
    )
    k: float = setting(3.0, "coverage factor of the envelopes (99.7 %)", positive=True)
    kappa: float = setting(DEFAULT_RESOLUTION, "encoder resolution (rad)", positive=True)
    bounds: BoundsChoice = setting(
        "trajectory", "where v_max, a_max of A_d, A_dd come from", choices=get_args(BoundsChoice)
    )
    v_max: tuple[float, ...] = setting((), "rad/s per axis (bounds = axes)", distinct=False)
    a_max: tuple[float, ...] = setting(
        (), "rad/s^2 per axis (bounds = limits or axes)", distinct=False
    )
    trajectory: str = setting(
        "T1", "the planned trajectory (bounds = trajectory)", choices=tuple(PAPER_TRAJECTORIES)
    )
    speed: float = setting(1.0, "its speed factor", positive=True)
    duration: float = setting(10.0, "s of it, at ts", positive=True)
    persistence: int = setting(1, "samples beyond the threshold before an alarm", minimum=1)
    ts: float = setting(1e-3, "sampling time (s) of the encoders and torques", minimum=1e-6)
    source: str = "<default>"

    @classmethod
    def from_mapping(cls, data: dict[str, Any], *, source: str = "<mapping>") -> DetectorConfig:
        """Build from a parsed TOML document with a ``[detector]`` table, checking every key.

        Parameters
        ----------
        data : dict
            The parsed document (other tables, e.g. ``[study]``, are left alone).
        source : str
            Its file name, for messages.

        Returns
        -------
        DetectorConfig

        Raises
        ------
        ConfigError
            An unknown key, a value of the wrong type or range, per-axis lists that the bounds
            need and lack: the message names the file, the key and the value.
        """
        table = data.get("detector", {})
        values = read_table(table, schema_of(cls), path="detector", source=source)
        config = record_from_table(cls, values, source=source)
        config.check()
        return config

    @classmethod
    def from_file(cls, path: str | Path) -> DetectorConfig:
        """Read the ``[detector]`` table of a TOML file (:meth:`from_mapping`).

        Parameters
        ----------
        path : str or pathlib.Path
            The TOML file (UTF-8).

        Returns
        -------
        DetectorConfig
        """
        return cls.from_mapping(load_toml(path), source=str(path))

    def check(self) -> None:
        """Refuse bounds without the lists they need, and lists of bad values.

        Raises
        ------
        ConfigError
            Naming the file, the key and the value.
        """
        check_fixed_bounds(self.source, "detector", "bounds", self.bounds, self.v_max, self.a_max)
        if self.kind == "kalman" and self.model == "elastic":
            raise ConfigError(
                f"{self.source}: detector.kind = 'kalman' with detector.model = 'elastic': the "
                "Kalman detector runs on rigid models only; use kind = 'direct' or 'observer'"
            )

    def axis_values(self, key: str, n: int) -> np.ndarray:
        """A per-axis list, checked against the robot's axis count.

        Parameters
        ----------
        key : {"v_max", "a_max"}
            The list.
        n : int
            The robot's axes.

        Returns
        -------
        numpy.ndarray
            (n,) values.

        Raises
        ------
        ConfigError
            When the list has another length than n.
        """
        values = getattr(self, key)
        if len(values) != n:
            raise ConfigError(
                f"{self.source}: detector.{key} = {list(values)!r} has {len(values)} values; "
                f"the robot {self.robot!r} has {n} axes"
            )
        return np.asarray(values, dtype=float)


def default_detector_text() -> str:
    """The default ``[detector]`` table, one key a line with its meaning.

    Returns
    -------
    str
        TOML text (:func:`workbench.keys.commented_table` of :class:`DetectorConfig`).
    """
    return (
        "# The online detector (workbench detect, workbench detector build).\n"
        f"{commented_table(DetectorConfig, 'detector')}\n"
    )
