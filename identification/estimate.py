"""The estimate record of an identification: χ*, its covariance and quality figures, (7)–(8)."""

from __future__ import annotations

import json
import os
import tempfile
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np
import pandas as pd

from filters.errors import ConfigError


@dataclass(frozen=True)
class Estimate:
    """Identified base parameters with their covariance (paper (7)–(8)).

    Parameters
    ----------
    names : tuple of str
        Base parameter names.
    values : numpy.ndarray
        (n_b,) estimated base parameters χ*.
    covariance : numpy.ndarray
        (n_b, n_b) covariance of χ*: σ² (WᵀW)⁻¹, or its weighted form for weighted least squares.
    residual_std : numpy.ndarray
        (n,) standard deviation of the torque residual per joint (N·m).
    condition_number : float
        cond(W) of the observation matrix, columns as identified (not scaled).
    method : str
        ``"ols"`` or ``"wls"``.
    model : str
        ``"rigid"`` or ``"elastic"``.
    robot : str
        The robot's name.
    n_rows : int
        Rows of the observation matrix.
    true_values : numpy.ndarray or None, optional
        (n_b,) true base parameters when the data are simulated.
    metadata : dict, optional
        Free-form provenance (trajectory, seed, conditioning) kept with the record.
    """

    names: tuple[str, ...]
    values: np.ndarray
    covariance: np.ndarray
    residual_std: np.ndarray
    condition_number: float
    method: str
    model: str
    robot: str
    n_rows: int
    true_values: np.ndarray | None = None
    metadata: dict = field(default_factory=dict)

    @property
    def std(self) -> np.ndarray:
        """Standard deviations σ_χ* of the estimates."""
        return np.sqrt(np.diag(self.covariance))

    @property
    def percent_std(self) -> np.ndarray:
        """Relative standard deviations %σ = 100 σ/|χ*| (8); inf where χ* = 0."""
        with np.errstate(divide="ignore"):
            return 100.0 * self.std / np.abs(self.values)

    @property
    def errors(self) -> np.ndarray | None:
        """Estimation errors δχ = χ* − χ (7) when the true values are known."""
        return None if self.true_values is None else self.values - self.true_values

    def to_frame(self) -> pd.DataFrame:
        """Return the record as a table of the base parameters.

        Returns
        -------
        pandas.DataFrame
            One row per base parameter (index ``parameter``): value, σ, %σ (8) and, when known,
            the true value, the error δχ (7) and the error in σ.
        """
        frame = pd.DataFrame(
            {"value": self.values, "std": self.std, "percent_std": self.percent_std},
            index=pd.Index(self.names, name="parameter"),
        )
        if self.true_values is not None:
            frame["true_value"] = self.true_values
            frame["error"] = self.errors
            frame["error_in_std"] = self.errors / self.std
        return frame

    def to_dict(self) -> dict:
        """Return a JSON-serializable dictionary of the record.

        Returns
        -------
        dict
            One key per field, arrays as (nested) lists.
        """
        return {
            "names": list(self.names),
            "values": self.values.tolist(),
            "covariance": self.covariance.tolist(),
            "residual_std": self.residual_std.tolist(),
            "condition_number": self.condition_number,
            "method": self.method,
            "model": self.model,
            "robot": self.robot,
            "n_rows": self.n_rows,
            "true_values": None if self.true_values is None else self.true_values.tolist(),
            "metadata": self.metadata,
        }

    def save(self, path: str | Path) -> Path:
        """Write the record as JSON, atomically (a temporary file renamed into place).

        Parameters
        ----------
        path : str or Path
            The JSON file; its folder is created if needed.

        Returns
        -------
        Path
            ``path`` as a :class:`~pathlib.Path`.
        """
        path = Path(path)
        path.parent.mkdir(parents=True, exist_ok=True)
        descriptor, temporary = tempfile.mkstemp(dir=path.parent, suffix=".tmp")
        try:
            with os.fdopen(descriptor, "w") as stream:
                json.dump(self.to_dict(), stream, indent=2)
                stream.flush()
                os.fsync(stream.fileno())
            # mkstemp creates the file private (0600); an estimate is meant to be shared.
            os.chmod(temporary, 0o644)
            os.replace(temporary, path)
        except BaseException:
            Path(temporary).unlink(missing_ok=True)
            raise
        return path

    @classmethod
    def load(cls, path: str | Path) -> Estimate:
        """Read a record written by :meth:`save`.

        Parameters
        ----------
        path : str or Path
            The JSON file.

        Returns
        -------
        Estimate
            The record.

        Raises
        ------
        ConfigError
            When the file is not JSON or lacks a field; the message names the file and field.
        """
        path = Path(path)
        try:
            data = json.loads(path.read_bytes().decode("utf-8"))
        except UnicodeDecodeError as error:
            raise ConfigError(f"{path}: byte {error.start} is not UTF-8") from None
        except (OSError, json.JSONDecodeError) as error:
            raise ConfigError(f"{path}: not a readable estimate file ({error})") from error
        if not isinstance(data, dict):
            raise ConfigError(f"{path}: an estimate file holds a JSON object")
        required = ("names", "values", "covariance", "residual_std", "condition_number")
        for key in (*required, "method", "model", "robot", "n_rows"):
            if key not in data:
                raise ConfigError(f"{path}: field {key!r} is missing")
        names = data["names"]
        if not isinstance(names, list) or not all(isinstance(n, str) for n in names):
            raise ConfigError(f"{path}: field 'names' must be a list of parameter names")
        repeated = sorted({name for name in names if names.count(name) > 1})
        if repeated:
            raise ConfigError(f"{path}: field 'names' repeats {', '.join(repeated)}")
        n_b = len(names)
        values = _float_array(data, "values", (n_b,), path)
        covariance = _float_array(data, "covariance", (n_b, n_b), path)
        _check_covariance(covariance, path)
        if data.get("true_values") is not None:
            _float_array(data, "true_values", (n_b,), path)
        true_values = data.get("true_values")
        return cls(
            names=tuple(data["names"]),
            values=values,
            covariance=covariance,
            residual_std=np.asarray(data["residual_std"], dtype=float),
            condition_number=float(data["condition_number"]),
            method=data["method"],
            model=data["model"],
            robot=data["robot"],
            n_rows=int(data["n_rows"]),
            true_values=None if true_values is None else np.asarray(true_values, dtype=float),
            metadata=data.get("metadata", {}),
        )


def _float_array(data: dict, key: str, shape: tuple[int, ...], path: Path) -> np.ndarray:
    """Field ``key`` of an estimate file as a finite float array of ``shape``."""
    try:
        array = np.asarray(data[key], dtype=float)
    except (TypeError, ValueError):
        raise ConfigError(f"{path}: field {key!r} must hold numbers") from None
    if array.shape != shape:
        raise ConfigError(
            f"{path}: field {key!r} has shape {array.shape}, not {shape} for the {shape[0]} names"
        )
    if not np.isfinite(array).all():
        index = tuple(int(i) for i in np.argwhere(~np.isfinite(array))[0])
        raise ConfigError(
            f"{path}: field {key!r}{list(index)} = {float(array[index])} is not finite"
        )
    return array


def _check_covariance(covariance: np.ndarray, path: Path) -> None:
    """Refuse a covariance that is not symmetric positive semi-definite (to rounding)."""
    scale = max(float(np.abs(covariance).max()), np.finfo(float).tiny)
    asymmetry = float(np.abs(covariance - covariance.T).max())
    if asymmetry > 1e-9 * scale:
        raise ConfigError(
            f"{path}: field 'covariance' is not symmetric (largest |Σ - Σᵀ| = {asymmetry:.3g})"
        )
    lowest = float(np.linalg.eigvalsh(covariance).min())
    if lowest < -1e-9 * scale:
        raise ConfigError(
            f"{path}: field 'covariance' is not positive semi-definite (eigenvalue {lowest:.3g})"
        )
