"""The workbench's detectors, each a :class:`~workbench.detection.detector.Detector`.

The direct residual of a rigid model
(:class:`RigidResidual`, (16)–(21)), of an elastic one in formulation fl1 or fl2
(:class:`ElasticResidual`, (22)–(23)), and the generalized-momentum observer
(:class:`MomentumResidual`).
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import TYPE_CHECKING

from filters import DiscreteFilter
from identification import DynamicModel
from workbench.detection.bounds import MotionBounds, estimated_bounds
from workbench.detection.coverage import coverage_rows, observer_coverage_rows
from workbench.detection.detector import DetectorOutput
from workbench.detection.elastic import elastic_residual
from workbench.detection.elastic_envelopes import elastic_envelopes
from workbench.detection.envelopes import envelopes
from workbench.detection.momentum import observer_residual
from workbench.detection.momentum_envelopes import observer_envelopes
from workbench.detection.observer import MomentumObserver
from workbench.detection.residuals import rigid_residual
from workbench.detection.settings import AnalysisSettings
from workbench.detection.uncertainty import ParameterUncertainty
from workbench.simulation.recording import Recording

if TYPE_CHECKING:
    from workbench.detection.runs import DetectorRun


@dataclass(frozen=True)
class DirectResidual:
    """What the direct residuals share: r = τ* − τ_m follows τ_ext without a lag of its own.

    Parameters
    ----------
    scheme : filters.DiscreteFilter
        Velocity and acceleration estimates q̇* = G q*, q̈* = G² q* (14)–(15).
    differentiation : str
        The filter's name in the tables (``"D1"``).
    """

    scheme: DiscreteFilter
    differentiation: str
    lag = None
    error_symbol = "δτ"

    def coverage(
        self,
        model: DynamicModel,
        record: Recording,
        run: DetectorRun,
        settings: AnalysisSettings,
    ) -> list[dict]:
        """Coverage rows of the direct residual's envelopes, headed by the label.

        See :func:`workbench.detection.coverage.coverage_rows`.

        Parameters
        ----------
        model : identification.DynamicModel
            The run's model.
        record : Recording
            The co-simulated record of the run.
        run : DetectorRun
            This detector's run on ``record``.
        settings : AnalysisSettings
            Draws, k, seed and settle samples.

        Returns
        -------
        list of dict
            One row per axis.
        """
        rows = coverage_rows(model, record, run, settings)
        return [{"detector": self.label} | row for row in rows]


@dataclass(frozen=True)
class RigidResidual(DirectResidual):
    """The direct residual r = τ* − τ_m of a rigid model (16)–(17), bounded by (21).

    Parameters
    ----------
    scheme : filters.DiscreteFilter
        Velocity and acceleration estimates q̇* = G q*, q̈* = G² q* (14)–(15).
    differentiation : str
        The filter's name in the tables (``"D1"``).
    """

    formulation = "rigid"

    @property
    def label(self) -> str:
        """``direct-D1``."""
        return f"direct-{self.differentiation}"

    def bounds(
        self, model: DynamicModel, record: Recording, settings: AnalysisSettings
    ) -> MotionBounds:
        """v_max, a_max from the source of ``settings.bounds_from`` (joint side).

        Parameters
        ----------
        model : identification.DynamicModel
            The rigid model (unused: the bounds come from the record).
        record : Recording
            The signals (``q_meas``, and ``q_ref`` or the plant's motion for those sources).
        settings : AnalysisSettings
            The bounds' source, sampling time and settle samples.

        Returns
        -------
        MotionBounds
            The joint side's v_max (rad/s) and a_max (rad/s²).
        """
        return estimated_bounds(record, self.scheme, settings, motor=False)

    def run(
        self,
        model: DynamicModel,
        record: Recording,
        uncertainty: ParameterUncertainty,
        settings: AnalysisSettings,
        *,
        bounds: MotionBounds | None = None,
        with_truth: bool = True,
    ) -> DetectorOutput:
        """Residual (16), error terms (20)–(21) and envelopes of the rigid model.

        Parameters
        ----------
        model : identification.DynamicModel
            The rigid model (true parameters ``base_values``).
        record : Recording
            Co-simulated or measured signals.
        uncertainty : ParameterUncertainty
            χ* and Σ_χ*.
        settings : AnalysisSettings
            κ, k, the bounds' source and the settle samples.
        bounds : MotionBounds, optional
            Default: from this record's own estimates.
        with_truth : bool
            Also the error terms (simulation only).

        Returns
        -------
        DetectorOutput
            The analysis and its envelopes.
        """
        analysis = rigid_residual(model, record, uncertainty, self.scheme, with_truth=with_truth)
        states = analysis.states
        bounds = bounds or MotionBounds.of(record, states, None, settings)
        env = envelopes(
            model, states, uncertainty, self.scheme, timepts=record.timepts,
            v_max=bounds.joint[0], a_max=bounds.joint[1], kappa=settings.kappa, k=settings.k,
        )  # fmt: skip
        return DetectorOutput(analysis, env)


@dataclass(frozen=True)
class ElasticResidual(DirectResidual):
    """The direct residual of an elastic-joint model: link equation fl1 (22) or summed fl2 (23).

    Parameters
    ----------
    scheme : filters.DiscreteFilter
        Estimates of both encoders' derivatives.
    differentiation : str
        The filter's name in the tables.
    formulation : {"fl1", "fl2"}
        Which equation the residual is written on.
    """

    formulation: str = "fl1"

    @property
    def label(self) -> str:
        """``direct-fl1-D1``."""
        return f"direct-{self.formulation}-{self.differentiation}"

    def bounds(
        self, model: DynamicModel, record: Recording, settings: AnalysisSettings
    ) -> MotionBounds:
        """v_max, a_max of the joint and of the motor side.

        Parameters
        ----------
        model : identification.DynamicModel
            The elastic model (unused: the bounds come from the record).
        record : Recording
            The signals (``q_meas``, ``theta_meas``; ``q_ref`` or the plant's motion for those
            sources).
        settings : AnalysisSettings
            The bounds' source, sampling time and settle samples.

        Returns
        -------
        MotionBounds
            v_max (rad/s) and a_max (rad/s²) of both sides.
        """
        return estimated_bounds(record, self.scheme, settings, motor=True)

    def run(
        self,
        model: DynamicModel,
        record: Recording,
        uncertainty: ParameterUncertainty,
        settings: AnalysisSettings,
        *,
        bounds: MotionBounds | None = None,
        with_truth: bool = True,
    ) -> DetectorOutput:
        """Residual, error terms (22)–(23) and envelopes of the elastic formulation.

        Parameters
        ----------
        model : identification.DynamicModel
            The elastic model.
        record : Recording
            Signals with both encoders (``q_meas``, ``theta_meas``).
        uncertainty : ParameterUncertainty
            χ* and Σ_χ*.
        settings : AnalysisSettings
            κ (both encoders), k, the bounds' source and the settle samples.
        bounds : MotionBounds, optional
            Default: from this record's own estimates.
        with_truth : bool
            Also the error terms and K*(δq − δθ).

        Returns
        -------
        DetectorOutput
            The analysis and its envelopes.
        """
        analysis, states, position = elastic_residual(
            model, record, uncertainty, self.scheme, self.formulation, with_truth=with_truth
        )
        bounds = bounds or MotionBounds.of(record, states.joint, states.motor, settings)
        env = elastic_envelopes(
            model, states, uncertainty, self.scheme, self.formulation, timepts=record.timepts,
            joint_bounds=bounds.joint, motor_bounds=bounds.motor, kappa_joint=settings.kappa,
            kappa_motor=settings.kappa, k=settings.k,
        )  # fmt: skip
        return DetectorOutput(analysis, env, position)


@dataclass(frozen=True)
class MomentumResidual:
    """The generalized-momentum observer's residual (:mod:`workbench.detection.momentum`).

    Parameters
    ----------
    observer : MomentumObserver
        Gain K_O, sampling time and discrete form.
    scheme : filters.DiscreteFilter
        Velocity estimates q̇* = G q* (and θ̇* of elastic joints).
    differentiation : str
        The filter's name in the tables.
    elastic : bool
        Total link and motor momentum (elastic joints).
    """

    observer: MomentumObserver
    scheme: DiscreteFilter
    differentiation: str
    elastic: bool = False
    error_symbol = "δr"

    @property
    def label(self) -> str:
        """``observer-K30``."""
        return self.observer.label

    @property
    def formulation(self) -> str:
        """``"total-momentum"`` for elastic joints, else ``"rigid"``."""
        return "total-momentum" if self.elastic else "rigid"

    @property
    def lag(self) -> MomentumObserver:
        """The observer itself: r follows τ_ext through its first-order lag."""
        return self.observer

    def bounds(
        self, model: DynamicModel, record: Recording, settings: AnalysisSettings
    ) -> MotionBounds:
        """v_max, a_max of the estimated motion (and of the motor for elastic joints).

        Parameters
        ----------
        model : identification.DynamicModel
            Rigid or elastic model (``model.elastic`` selects the motor side).
        record : Recording
            The signals (``q_meas``, and ``theta_meas`` for elastic joints).
        settings : AnalysisSettings
            The bounds' source, sampling time and settle samples.

        Returns
        -------
        MotionBounds
            v_max (rad/s) and a_max (rad/s²) per side.
        """
        return estimated_bounds(record, self.scheme, settings, motor=model.elastic)

    def run(
        self,
        model: DynamicModel,
        record: Recording,
        uncertainty: ParameterUncertainty,
        settings: AnalysisSettings,
        *,
        bounds: MotionBounds | None = None,
        with_truth: bool = True,
    ) -> DetectorOutput:
        """The observer's residual, its error terms and its envelopes.

        Parameters
        ----------
        model : identification.DynamicModel
            Rigid or elastic model.
        record : Recording
            Co-simulated or measured signals.
        uncertainty : ParameterUncertainty
            χ* and Σ_χ*.
        settings : AnalysisSettings
            κ, k and the bounds' source.
        bounds : MotionBounds, optional
            Default: from this record (the study passes the collision-free record's to every
            gain and to the collision record).
        with_truth : bool
            Also the error terms (simulation only).

        Returns
        -------
        DetectorOutput
            The analysis and its envelopes.
        """
        bounds = bounds or self.bounds(model, record, settings)
        analysis = observer_residual(
            model, record, uncertainty, self.scheme, self.observer, with_truth=with_truth
        )
        motor = {}
        if model.elastic:
            motor = {"motor_bounds": bounds.motor, "kappa_motor": settings.kappa}
        env = observer_envelopes(
            model, analysis.states, uncertainty, self.scheme, self.observer,
            timepts=record.timepts, kappa=settings.kappa, k=settings.k,
            v_max=bounds.joint[0], a_max=bounds.joint[1], **motor,
        )  # fmt: skip
        return DetectorOutput(analysis, env)

    def coverage(
        self,
        model: DynamicModel,
        record: Recording,
        run: DetectorRun,
        settings: AnalysisSettings,
    ) -> list[dict]:
        """Coverage rows of the observer's envelopes, headed by the run's labels.

        See :func:`workbench.detection.coverage.observer_coverage_rows`; the draws' seed derives
        from the run's label.

        Parameters
        ----------
        model : identification.DynamicModel
            The run's model.
        record : Recording
            The co-simulated record of the run.
        run : DetectorRun
            This detector's run on ``record`` (its analysis and envelopes are reused).
        settings : AnalysisSettings
            Draws, k, seed and settle samples.

        Returns
        -------
        list of dict
            One row per axis.
        """
        head = {
            "trajectory": run.trajectory,
            "uncertainty": run.uncertainty,
            "differentiation": run.differentiation,
            "formulation": run.formulation,
        }
        rows = observer_coverage_rows(
            model, record, run.parameters, self.observer, settings,
            computed=(run.analysis, run.envelopes), label=run.label,
        )  # fmt: skip
        return [head | row for row in rows]
