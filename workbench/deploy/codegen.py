"""The online detector as generated C: its per-sample CasADi function and the numbers around it.

:func:`detector_spec` composes ``detector_terms`` from the model's own CasADi functions
(:attr:`identification.DynamicModel.functions`, :mod:`identification.momentum`) with χ*, the
rows of the factor L of Σ_χ* and the viscous levels as numbers — the expressions the Python
stream evaluates through the compiled library — and collects the constants of the stream
(filter, A_d, σ_d, Coulomb levels, observer coefficients). :func:`write_c_library` writes the
sources, ``detector.h``, a Makefile and a CMakeLists.txt (:mod:`fmus.detector_source`).
"""

from __future__ import annotations

from pathlib import Path

import casadi as ca
import numpy as np

from filters.discrete import steady_state
from filters.errors import ConfigError
from fmus.detector_fmu import build_detector_fmu as fmu_builder
from fmus.detector_source import (
    CMAKE,
    FUNCTION_NAME,
    MAKEFILE,
    DetectorSpec,
    header_source,
    terms_source,
)
from fmus.detector_wrapper import wrapper_source
from fmus.wrapper_source import FMIVersion
from identification.compiled import CompiledLibrary, MappedFunctions
from reports.files import write_text_atomic
from workbench.deploy.online import DetectorParts, OnlineDetector
from workbench.detection.elastic import viscous_levels
from workbench.detection.online import DirectStream
from workbench.detection.residuals import without_coulomb


def _rows(expression: ca.SX) -> ca.SX:
    """A matrix as one column, row by row (the C side reads it row-major)."""
    return ca.vec(expression.T)


def direct_function(parts: DetectorParts, stream: DirectStream) -> ca.Function:
    """``detector_terms`` of a direct residual: (q, q̇, q̈[, θ, θ̇, θ̈], b_d, b_dd) → (τ*, σ_p, δτ^d).

    Parameters
    ----------
    parts : DetectorParts
        The model and χ*.
    stream : DirectStream
        The kept columns and the rows of L.

    Returns
    -------
    casadi.Function
    """
    model = parts.model
    n, f = model.n, model.functions
    chi = ca.DM(parts.uncertainty.estimate)
    plain = ca.DM(without_coulomb(parts.uncertainty.estimate, model.base_names))
    q, qd, qdd = (ca.SX.sym(name, n) for name in ("q", "qd", "qdd"))
    width = n * (2 if model.elastic else 1)
    bd, bdd = ca.SX.sym("bd", width), ca.SX.sym("bdd", width)
    mass = f["mass_matrix"](q, plain).T
    damping = f["coriolis_matrix"](q, qd, plain).T
    damping = damping + ca.DM(np.diag(viscous_levels(model, parts.uncertainty.estimate,
                                                     motor=False)))  # fmt: skip
    if model.elastic:
        th, thd, thdd = (ca.SX.sym(name, n) for name in ("theta", "thetad", "thetadd"))
        inputs = [q, qd, qdd, th, thd, thdd, bd, bdd]
        torque = f["link_torque"](q, qd, qdd, th, chi) + f["motor_torque"](q, th, thd, thdd, chi)
        phi = f["regressor"](q, qd, qdd, th, thd, thdd).T
        phi = phi[:n, :] + phi[n:, :]
        inertia, _ = model.drive_constants(parts.uncertainty.estimate)
        motor_viscous = viscous_levels(model, parts.uncertainty.estimate, motor=True)
        half = ca.mtimes(ca.fabs(mass), bdd[:n]) + ca.mtimes(ca.fabs(damping), bd[:n])
        half = half + ca.DM(np.abs(inertia)) * bdd[n:] + ca.DM(np.abs(motor_viscous)) * bd[n:]
    else:
        inputs = [q, qd, qdd, bd, bdd]
        torque = f["inverse_dynamics"](q, qd, qdd, chi)
        phi = f["regressor"](q, qd, qdd).T
        half = ca.mtimes(ca.fabs(mass), bdd) + ca.mtimes(ca.fabs(damping), bd)
    product = ca.mtimes(phi[:, stream.columns.tolist()], ca.DM(stream.factor))
    sigma = ca.sqrt(ca.sum2(product * product))
    return ca.Function(FUNCTION_NAME, inputs, [torque, sigma, half])


def _observer_function(detector: OnlineDetector) -> ca.Function:
    model, stream = detector.parts.model, detector.stream
    n, n_v = model.n, stream.momentum.n_v
    functions = stream.momentum.functions
    estimate = detector.parts.uncertainty.estimate
    chi = ca.DM(estimate)
    q, v, vb = ca.SX.sym("q", n), ca.SX.sym("v", n_v), ca.SX.sym("vb", n_v)
    p, beta = functions["momentum_values"](q, v, chi)
    y_p, y_u, dp_dv, dp_dq = functions["momentum_terms"](q, v, chi)
    pattern = stream.momentum.pattern
    y_p, y_u = pattern.matrix(y_p, "momentum"), pattern.matrix(y_u, "input")
    dp_dv, dp_dq = dp_dv.T, dp_dq.T
    columns, factor = stream.columns.tolist(), ca.DM(stream.factor)
    eye, plain = np.eye(n), without_coulomb(estimate, model.base_names)
    viscous = [np.diag(model.friction(eye, plain))]
    if model.elastic:
        viscous.append(np.diag(model.motor_friction(eye, plain)))
    viscous_matrix = ca.DM(np.hstack([np.diag(level) for level in viscous]))
    input_jacobian = ca.horzcat(dp_dq.T, ca.SX.zeros(n, n_v - n)) - viscous_matrix
    outputs = [
        p, beta,
        _rows(ca.mtimes(y_p[:, columns], factor)), _rows(ca.mtimes(y_u[:, columns], factor)),
        ca.mtimes(ca.fabs(dp_dv), vb), ca.mtimes(ca.fabs(input_jacobian), vb),
        _rows(ca.fabs(dp_dv[:, :n])),
    ]  # fmt: skip
    return ca.Function(FUNCTION_NAME, [q, v, vb], outputs)


def detector_spec(detector: OnlineDetector) -> DetectorSpec:
    """The generated detector's function and constants, from an online detector.

    Parameters
    ----------
    detector : OnlineDetector
        The detector (its stream holds the constants).

    Returns
    -------
    DetectorSpec
    """
    parts, stream = detector.parts, detector.stream
    if parts.kalman is not None:
        raise ConfigError(
            f"{parts.config.source}: detector.kind = 'kalman': the generated C library and the "
            "detector FMU hold the direct residual and the observer only; run the Kalman "
            "detector with workbench detect"
        )
    model, scheme = parts.model, parts.scheme
    unit = steady_state(scheme, np.ones(1))[:, 0]
    if parts.observer is None:
        bounds = [stream.joint_bounds] + ([stream.motor_bounds] if model.elastic else [])
        levels = [np.concatenate(pair) for pair in zip(*stream.levels, strict=True)]
        function, observer = direct_function(parts, stream), None
    else:
        bounds = stream.side_bounds
        levels = [stream.coulomb_levels, stream.coulomb_std]
        c = stream.coefficients
        observer = {"a": c.a, "g": c.g, "c0": c.c0, "c1": c.c1,
                    "zoh": parts.observer.torque_hold == "zoh", "lag": stream.lag,
                    "width": model.n_b}  # fmt: skip
        function = _observer_function(detector)
    stacked = {name: np.concatenate([getattr(b, name) for b in bounds])
               for name in ("a_d", "sigma_d", "a_dd", "sigma_dd")}  # fmt: skip
    return DetectorSpec(
        label=detector.label, kind="direct" if parts.observer is None else "observer",
        n=model.n, elastic=model.elastic, ts=parts.config.ts, function=function,
        numerator=scheme.numerator, denominator=scheme.denominator, unit_state=tuple(unit),
        **stacked, coulomb_level=levels[0], coulomb_std=levels[1], memory=stream.memory,
        k=detector.k, persistence=detector.persistence, settle=detector.settle,
        observer=observer,
    )  # fmt: skip


def write_c_library(detector: OnlineDetector, folder: str | Path) -> list[Path]:
    """Write the detector's C sources, header and build files into ``folder``.

    ``make`` (or CMake) there builds ``libdetector.a``; a program links it with ``-lm`` only.

    Parameters
    ----------
    detector : OnlineDetector
        The detector.
    folder : str or pathlib.Path
        The output folder (created).

    Returns
    -------
    list of pathlib.Path
        The files written.
    """
    spec = detector_spec(detector)
    folder = Path(folder)
    files = {
        "detector.h": header_source(spec),
        "detector.c": wrapper_source(spec),
        f"{FUNCTION_NAME}.c": terms_source(spec),
        "Makefile": MAKEFILE,
        "CMakeLists.txt": CMAKE,
    }
    return [write_text_atomic(folder / name, text) for name, text in files.items()]


def build_detector_fmu(detector: OnlineDetector, output: str | Path | None = None, *,
                       fmi_version: FMIVersion = "2.0",
                       array_variables: bool = False) -> Path:  # fmt: skip
    """The detector's co-simulation FMU (:func:`fmus.detector_fmu.build_detector_fmu`).

    Parameters
    ----------
    detector : OnlineDetector
        The detector.
    output : str or pathlib.Path, optional
        Where to write it (default: the cached FMU only).
    fmi_version : {"2.0", "3.0"}
        FMI version of the FMU.
    array_variables : bool
        FMI 3.0 only: each per-axis block as one array variable.

    Returns
    -------
    pathlib.Path
        The FMU.
    """
    return fmu_builder(detector_spec(detector), output, fmi_version=fmi_version,
                       array_variables=array_variables)  # fmt: skip


def fused_direct_terms(parts: DetectorParts, stream: DirectStream):
    """The direct stream's terms in one compiled pass per chunk (:attr:`DirectStream.terms`).

    Parameters
    ----------
    parts : DetectorParts
        The model and χ*.
    stream : DirectStream
        The stream to give them to.

    Returns
    -------
    callable
        ``terms(sides, b_d, b_dd) -> (τ*, σ_p, δτ^d envelope)``, each (N, n).
    """
    function = direct_function(parts, stream)
    if parts.model.evaluation == "compiled":
        evaluator = CompiledLibrary([function], label=f"{parts.model._label}_detector")
    else:
        evaluator = MappedFunctions([function])

    def terms(sides, bound_d, bound_dd):
        arrays = [array for side in sides for array in side] + [bound_d, bound_dd]
        return tuple(evaluator.evaluate(FUNCTION_NAME, arrays, arrays[0].shape[0]))

    return terms
