"""The workbench's detectors, each a :class:`~workbench.detection.detector.Detector`.

The direct residual of a rigid model (:class:`RigidResidual`, (16)–(21)), of an elastic one in
formulation fl1 or fl2 (:class:`ElasticResidual`, (22)–(23)), and the generalized-momentum
observer (:class:`MomentumResidual`). Their methods are documented once, on the protocol.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import TYPE_CHECKING, Literal

from filters import DiscreteFilter
from filters.errors import ModelKindError
from identification import DynamicModel
from workbench.detection.bounds import MotionBounds, estimated_bounds
from workbench.detection.coverage import coverage_rows, observer_coverage_rows
from workbench.detection.detector import Detector, DetectorOutput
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
class DirectResidual(Detector):
    """What the direct residuals share: r = τ* − τ_m follows τ_ext without a lag of its own.

    Its coverage rows are :func:`workbench.detection.coverage.coverage_rows`, headed by the
    label; each record's thresholds take that record's own motion bounds.

    Parameters
    ----------
    scheme : filters.DiscreteFilter
        Velocity and acceleration estimates q̇* = G q*, q̈* = G² q* (14)–(15).
    differentiation : str
        The filter's name in the tables (``"D1"``).
    """

    scheme: DiscreteFilter
    differentiation: str
    family = "direct"
    bounds_from_free_run = False
    error_symbol = "δτ"

    def run_label(self, trajectory: str, uncertainty: str) -> str:
        label = f"{trajectory}_{uncertainty}_{self.differentiation}"
        return label if self.formulation == "rigid" else f"{label}_{self.formulation}"

    def coverage(
        self, model: DynamicModel, record: Recording, run: DetectorRun, settings: AnalysisSettings
    ) -> list[dict]:
        rows = coverage_rows(model, record, run, settings)
        return [{"detector": self.label} | row for row in rows]


@dataclass(frozen=True)
class RigidResidual(DirectResidual):
    """The direct residual r = τ* − τ_m of a rigid model (16)–(17), bounded by (21).

    Its run gives the residual, the error terms (20)–(21) with the truth, and the parametric,
    differentiation and Coulomb envelopes; its bounds are the joint side's.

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

    Its run gives the residual, the error terms with the truth (and K*(δq − δθ) for fl1) and
    the envelopes (:mod:`workbench.detection.elastic_envelopes`); its bounds are the joint
    side's and the motor side's, and κ is both encoders' resolution.

    Parameters
    ----------
    scheme : filters.DiscreteFilter
        Estimates of both encoders' derivatives.
    differentiation : str
        The filter's name in the tables.
    formulation : {"fl1", "fl2"}
        Which equation the residual is written on.
    """

    formulation: Literal["fl1", "fl2"] = "fl1"

    @property
    def label(self) -> str:
        """``direct-fl1-D1``."""
        return f"direct-{self.formulation}-{self.differentiation}"

    def bounds(
        self, model: DynamicModel, record: Recording, settings: AnalysisSettings
    ) -> MotionBounds:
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
class MomentumResidual(Detector):
    """The generalized-momentum observer's residual (:mod:`workbench.detection.momentum`).

    Its run gives the observer's residual, its error terms with the truth and its envelopes
    (:mod:`workbench.detection.momentum_envelopes`); its bounds are those of the estimated
    motion (and of the motor for elastic joints); on a collision record its thresholds take
    the collision-free record's bounds. Its coverage rows are
    :func:`workbench.detection.coverage.observer_coverage_rows`, headed by the run's labels,
    the draws' seed derived from the run's label.

    Parameters
    ----------
    observer : MomentumObserver
        Gain K_O, sampling time and discrete form.
    scheme : filters.DiscreteFilter
        Velocity estimates q̇* = G q* (and θ̇* of elastic joints).
    differentiation : str
        The filter's name in the tables.
    elastic : bool
        Total link and motor momentum (elastic joints); the model it runs on must agree.
    """

    observer: MomentumObserver
    scheme: DiscreteFilter
    differentiation: str
    elastic: bool = False
    family = "observer"
    bounds_from_free_run = True
    error_symbol = "δr"

    @property
    def label(self) -> str:
        """``observer-K30``."""
        return self.observer.label

    @property
    def formulation(self) -> str:
        """``"total-momentum"`` for elastic joints, else ``"rigid"``."""
        return "total-momentum" if self.elastic else "rigid"

    def run_label(self, trajectory: str, uncertainty: str) -> str:
        label = f"{trajectory}_{uncertainty}_{self.differentiation}"
        if self.elastic:
            label = f"{label}_{self.formulation}"
        return f"{label}_{self.label}"

    def bounds(
        self, model: DynamicModel, record: Recording, settings: AnalysisSettings
    ) -> MotionBounds:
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
        if model.elastic != self.elastic:
            raise ModelKindError(
                f"{self.label}: its formulation is {self.formulation!r}, but the model of "
                f"{model.robot.name!r} is {'elastic' if model.elastic else 'rigid'}"
            )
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
        return DetectorOutput(analysis, env, lag=self.observer)  # r: τ_ext through the lag

    def coverage(
        self, model: DynamicModel, record: Recording, run: DetectorRun, settings: AnalysisSettings
    ) -> list[dict]:
        head = run.head()
        rows = observer_coverage_rows(
            model, record, run.parameters, self.observer, settings,
            computed=(run.analysis, run.envelopes), label=run.label,
        )  # fmt: skip
        return [head | row for row in rows]
