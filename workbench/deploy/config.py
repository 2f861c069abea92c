"""The ``[detector]`` table: which residual runs online, on which model, with which threshold.

Every key is declared once (:func:`workbench.keys.setting`); the reader, its checks and the
commented default (``workbench detector build --print-config``) come from those declarations.
The causal bounds v_max, a_max of A_d, A_dd are fixed before the first sample: ``"trajectory"``
(the planned trajectory's, as the study's ``bounds_from = "reference"``), ``"limits"`` (the
robot's velocity limits ``qd_max`` with the per-axis ``a_max``: robots carry no acceleration
limits, and a robot without ``qd_max`` on a joint is refused, naming it) or ``"axes"`` (the
per-axis ``v_max``, ``a_max`` lists). ``uncertainty`` names U1, U2, a ``[study.uncertainty.NAME]``
table of the same file (the study's own definitions) or ``"estimate"`` (with ``estimate``).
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
from workbench.detection.uncertainty import U1, U2, UConfiguration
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
from workbench.study.validation import read_extra_uncertainties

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
    extra_uncertainties : tuple of UConfiguration
        The ``[study.uncertainty.NAME]`` tables of the same file: more U-configurations by
        name, as the study reads them.
    """

    robot: str = setting("tx40", "catalog name (workbench robots) or a robot file (TOML, URDF)")
    model: Literal["rigid", "elastic"] = setting(
        "rigid", "dynamic model (elastic: the summed equation fl2 (23))",
        choices=("rigid", "elastic"),
    )  # fmt: skip
    estimate: str = setting("", "an identification estimate.json; else uncertainty below")
    uncertainty: str = setting(
        "U1", 'drawn as the study draws it: U1, U2, a [study.uncertainty.NAME], or "estimate"'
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
    settle_time: float = setting(
        0.2, "s after a reset without alarms while the filters settle (the study's)", minimum=0.0
    )
    ts: float = setting(1e-3, "sampling time (s) of the encoders and torques", minimum=1e-6)
    source: str = "<default>"
    extra_uncertainties: tuple[UConfiguration, ...] = ()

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
            An unknown key, a value of the wrong type or range, an uncertainty the file does not
            define, per-axis lists that the bounds need and lack: the message names the file,
            the key and the value.
        """
        table = data.get("detector", {})
        values = read_table(table, schema_of(cls), path="detector", source=source)
        study = data.get("study", {})
        tables = study.get("uncertainty", {}) if isinstance(study, dict) else {}
        extras = read_extra_uncertainties(tables, source) if tables else ()
        config = record_from_table(cls, values, source=source, extra_uncertainties=extras)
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
        """Refuse unknown uncertainties, bounds without the lists they need, bad lists.

        Raises
        ------
        ConfigError
            Naming the file, the key and the value.
        """
        known = {"U1", "U2", "estimate"} | {u.name for u in self.extra_uncertainties}
        if self.uncertainty not in known:
            raise ConfigError(
                f"{self.source}: detector.uncertainty = {self.uncertainty!r} is not one of "
                f"{', '.join(sorted(known))} (more by [study.uncertainty.NAME] tables with "
                "max_percent, in the same file)"
            )
        if self.uncertainty == "estimate" and not self.estimate:
            raise ConfigError(
                f"{self.source}: detector.uncertainty = 'estimate' needs detector.estimate, an "
                "identification estimate.json"
            )
        check_fixed_bounds(self.source, "detector", "bounds", self.bounds, self.v_max, self.a_max)

    def uncertainty_configuration(self) -> UConfiguration:
        """The U-configuration that :attr:`uncertainty` names (not ``"estimate"``).

        Returns
        -------
        UConfiguration
            U1, U2 or one of :attr:`extra_uncertainties`.
        """
        known = {"U1": U1, "U2": U2} | {u.name: u for u in self.extra_uncertainties}
        return known[self.uncertainty]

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
