"""``workbench filters``: the noise-variance table (the paper's Table I) of differentiation filters.

Prints σ_d²/σ_ξ² and σ_dd²/σ_ξ² ((24), (25) and impulse-response energy) for D1 (11), D2 (12) and
the user filters of a TOML file (``[filters.NAME]`` tables, see :mod:`filters.config`).
"""

from __future__ import annotations

import argparse
import json
import math
from pathlib import Path
from typing import TYPE_CHECKING, Any

from filters.defaults import DEFAULT_OMEGA_C, DEFAULT_TS
from filters.errors import ConfigError

if TYPE_CHECKING:
    from filters.discrete import DiscreteFilter
    from filters.noise import NoiseGains


def add_filter_arguments(parser: argparse.ArgumentParser) -> None:
    """Add ``--ts``, ``--wc`` and ``--config`` (the filters of a command) to ``parser``.

    Parameters
    ----------
    parser : argparse.ArgumentParser
        The command's parser.
    """
    parser.add_argument(
        "--ts", type=float, default=DEFAULT_TS, help="sampling time in s (default: %(default)s)"
    )
    parser.add_argument(
        "--wc",
        type=float,
        default=DEFAULT_OMEGA_C,
        help="cut-off pulsation of D2 in rad/s (default: 2*pi*110 = %(default).6g)",
    )
    parser.add_argument(
        "--config",
        type=Path,
        metavar="FILE",
        help="TOML file with one [filters.NAME] table per user filter (num, den, optional ts)",
    )


def register(
    subparsers: argparse._SubParsersAction[argparse.ArgumentParser],
) -> argparse.ArgumentParser:
    """Add the ``filters`` sub-command to ``subparsers`` and return its parser.

    Parameters
    ----------
    subparsers : argparse._SubParsersAction
        The sub-command collection of the ``workbench`` parser.

    Returns
    -------
    argparse.ArgumentParser
        The new parser, with ``handler`` set to :func:`run`.
    """
    parser = subparsers.add_parser(
        "filters",
        help="noise-variance gains of differentiation filters (Table I)",
        description=(
            "Print the noise-variance gains var_d/var_xi and var_dd/var_xi for white position "
            "noise of D1 (11), D2 (12) and the [filters.NAME] tables of a TOML file."
        ),
    )
    add_filter_arguments(parser)
    parser.add_argument(
        "--json", action="store_true", help="print one JSON object keyed by filter name"
    )
    parser.set_defaults(handler=run)
    return parser


def selected_filters(
    *, ts: float, omega_c: float, config: Path | None = None
) -> dict[str, DiscreteFilter]:
    """Return D1, D2 and the filters of ``config`` (if any), keyed by name.

    Parameters
    ----------
    ts : float
        Sampling time (s).
    omega_c : float
        Cut-off pulsation of D2 (rad/s), (12).
    config : pathlib.Path, optional
        TOML file of ``[filters.NAME]`` tables.

    Returns
    -------
    dict
        Name → :class:`filters.discrete.DiscreteFilter`, D1 (11) and D2 (12) first.

    Raises
    ------
    ConfigError
        On a bad ``ts`` or ``omega_c``, a bad file, or a user filter named like a built-in.
    """
    from filters.config import load_filter_config
    from filters.schemes import filtered_derivative, fourth_order_backward_difference

    result = {
        "D1": fourth_order_backward_difference(ts),
        "D2": filtered_derivative(ts, omega_c=omega_c),
    }
    if config is not None:
        for name, filt in load_filter_config(config, ts=ts, omega_c=omega_c).items():
            if name in result:
                raise ConfigError(
                    f"{config}: [filters.{name}] is a built-in filter's name; choose another"
                )
            result[name] = filt
    return result


def _json_number(value: float | None) -> float | None:
    return None if value is None or not math.isfinite(value) else float(value)


def gains_to_json(gains: NoiseGains, filt: DiscreteFilter) -> dict[str, Any]:
    """Return the JSON-ready record of one filter's gains and coefficients.

    Parameters
    ----------
    gains : NoiseGains
        The filter's noise-variance gains, (24)–(25).
    filt : DiscreteFilter
        The filter.

    Returns
    -------
    dict
        Gains (1/s², 1/s⁴), closed forms (None when there are none), ts and coefficients.
    """
    return {
        "velocity_gain": gains.velocity_gain,
        "acceleration_gain": gains.acceleration_gain,
        "velocity_closed_form": _json_number(gains.velocity_closed_form),
        "acceleration_closed_form": _json_number(gains.acceleration_closed_form),
        "closed_form_equation": gains.equation,
        "ts": filt.ts,
        "numerator": list(filt.numerator),
        "denominator": list(filt.denominator),
    }


def format_table(rows: list[NoiseGains], *, ts: float, omega_c: float) -> str:
    """Return the noise-variance table as aligned plain text (ASCII only).

    Parameters
    ----------
    rows : list of NoiseGains
        One row per filter.
    ts : float
        Sampling time (s), in the heading.
    omega_c : float
        Cut-off pulsation of D2 (rad/s), in the heading.

    Returns
    -------
    str
        The table with its heading and units line.
    """
    width = max([8, *(len(row.name) for row in rows)])
    lines = [
        f"Noise-variance gains for white position noise, ts = {ts:g} s, "
        f"D2 cut-off wc = {omega_c:.6g} rad/s",
        f"{'filter':<{width}}  {'var_d/var_xi':>12}  {'var_dd/var_xi':>13}  closed form",
    ]
    for row in rows:
        closed = "-"
        if row.equation is not None:
            closed = (
                f"{row.velocity_closed_form:.4e}, {row.acceleration_closed_form:.4e} "
                f"eq. {row.equation}"
            )
        lines.append(
            f"{row.name:<{width}}  {row.velocity_gain:>12.4e}  {row.acceleration_gain:>13.4e}"
            f"  {closed}"
        )
    lines.append("units: var_d/var_xi in 1/s^2, var_dd/var_xi in 1/s^4 (acceleration uses G^2)")
    return "\n".join(lines)


def run(args: argparse.Namespace) -> int:
    """Print the noise-variance table (or JSON) for the parsed arguments; return 0.

    Parameters
    ----------
    args : argparse.Namespace
        The parsed command line.

    Returns
    -------
    int
        Exit status 0.

    Raises
    ------
    ConfigError
        On a bad ``--ts``, ``--wc`` or ``--config``; the CLI prints it on one line (status 2).
    """
    from filters.noise import noise_gains

    chosen = selected_filters(ts=args.ts, omega_c=args.wc, config=args.config)
    gains = {name: noise_gains(filt) for name, filt in chosen.items()}
    if args.json:
        document = {name: gains_to_json(gains[name], chosen[name]) for name in chosen}
        print(json.dumps(document, indent=2))
    else:
        print(format_table(list(gains.values()), ts=args.ts, omega_c=args.wc))
    return 0
