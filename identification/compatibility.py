"""Whether an identification estimate belongs to a robot's model: same robot, model, parameters.

An estimate χ* is a vector over one model's base parameters; used with another robot's model
its numbers would silently land on other parameters. :func:`check_estimate_for` refuses it,
naming both robots and the parameters that differ.
"""

from __future__ import annotations

from filters.errors import ConfigError
from identification.estimate import Estimate

SHOWN = 6
"""Differing parameter names listed in a message."""


def estimate_differences(estimate: Estimate, model) -> list[str]:
    """What differs between an estimate and a model: robot, model kind, base parameters.

    Parameters
    ----------
    estimate : Estimate
        The identification estimate.
    model : identification.DynamicModel
        The model it would be used with.

    Returns
    -------
    list of str
        One phrase per difference (empty when the estimate is the model's).
    """
    kind = "elastic" if model.elastic else "rigid"
    differences = []
    if estimate.robot != model.robot.name:
        differences.append(f"robot {estimate.robot!r} is not {model.robot.name!r}")
    if estimate.model != kind:
        differences.append(f"model {estimate.model} is not {kind}")
    names, base = tuple(estimate.names), tuple(model.base_names)
    if names != base:
        extra = [name for name in names if name not in base]
        lacking = [name for name in base if name not in names]
        phrase = f"base parameters: {len(names)} in the estimate, {len(base)} in the model"
        if extra:
            phrase += f"; only in the estimate {_listed(extra)}"
        if lacking:
            phrase += f"; only in the model {_listed(lacking)}"
        if not extra and not lacking:
            phrase += "; the same names in another order"
        differences.append(phrase)
    return differences


def _listed(names: list[str]) -> str:
    return ", ".join(names[:SHOWN]) + (f" … ({len(names)})" if len(names) > SHOWN else "")


def check_estimate_for(estimate: Estimate, model, *, source: str = "estimate") -> None:
    """Refuse an estimate identified on another robot, another model or other parameters.

    Parameters
    ----------
    estimate : Estimate
        The identification estimate.
    model : identification.DynamicModel
        The model it is to be used with.
    source : str
        The estimate's file, for the message.

    Raises
    ------
    ConfigError
        Naming both robots (and models) and the differences of
        :func:`estimate_differences`.
    """
    differences = estimate_differences(estimate, model)
    if differences:
        kind = "elastic" if model.elastic else "rigid"
        raise ConfigError(
            f"{source}: an estimate of robot {estimate.robot!r} ({estimate.model}) cannot be "
            f"used for robot {model.robot.name!r} ({kind}): " + "; ".join(differences)
        )
