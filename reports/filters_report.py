"""The Bode / noise-variance report of differentiation filters (paper Sections II-C, III-C-b).

``build_filters_report`` writes a report folder::

    OUT/report.html                    self-contained page
    OUT/figures/bode.png, bode.svg     Fig. 1
    OUT/tables/filters.csv             coefficients of each G(z)
    OUT/tables/noise_gains.csv         Table I with closed forms (24), (25) and the paper's values
    OUT/tables/derivative_bounds.csv   A_d, A_dd, σ_d, σ_dd and totals per filter and axis
    OUT/tables/frequency_responses.csv the curves of Fig. 1

Every number comes from :mod:`filters`; this module only arranges and renders them.
"""

from __future__ import annotations

import math
from collections.abc import Iterable, Mapping, Sequence
from pathlib import Path

import pandas as pd

from filters.bounds import ResponseKind
from filters.discrete import DiscreteFilter
from filters.frequency import frequency_response
from filters.noise import quantization_variance
from filters.schemes import DEFAULT_OMEGA_C, DEFAULT_TS
from reports.figures import bode_figure, save_figure
from reports.files import write_table_csv
from reports.filters_tables import (
    DEFAULT_KAPPA,
    TrajectoryBounds,
    bounds_frame,
    check_filter_list,
    filters_frame,
    noise_gains_frame,
    paper_t1,
    responses_frame,
)
from reports.html import HtmlDocument, Section, write_html
from reports.provenance import add_provenance


def _agrees_with_print(values: Sequence[float], printed: Sequence[float]) -> str:
    """Whether each value rounds to the paper's three printed digits ("—" without a value)."""
    if any(math.isnan(p) for p in printed):
        return "—"
    same = all(f"{v:.2e}" == f"{p:.2e}" for v, p in zip(values, printed, strict=True))
    return "yes" if same else "no"


def _as_printed(values: pd.Series) -> list[str]:
    """The paper's values with its three significant digits (e.g. "1.00e+05")."""
    return ["—" if math.isnan(v) else f"{v:.2e}" for v in values]


def _gains_table(frame: pd.DataFrame) -> pd.DataFrame:
    """Table I as shown: energies, closed forms and printed values side by side."""
    return pd.DataFrame(
        {
            "σd²/σξ² = Σg² (1/s²)": frame["velocity_gain"],
            "closed form": frame["velocity_closed_form"],
            "paper": _as_printed(frame["paper_velocity_gain"]),
            "σdd²/σξ² = Σ(g∗g)² (1/s⁴)": frame["acceleration_gain"],
            "closed form ": frame["acceleration_closed_form"],
            "paper ": _as_printed(frame["paper_acceleration_gain"]),
            "eq.": frame["equation"].fillna("—"),
            "paper's 3 digits": [
                _agrees_with_print((v, a), (p, q))
                for v, a, p, q in frame[
                    [
                        "velocity_gain",
                        "acceleration_gain",
                        "paper_velocity_gain",
                        "paper_acceleration_gain",
                    ]
                ].itertuples(index=False)
            ],
        },
        index=frame.index.rename("filter"),
    )


_BOUND_LABELS = {
    "v_max": "v_max (rad/s)",
    "a_max": "a_max (rad/s²)",
    "omega_eq": "ω_eq (rad/s)",
    "a_d": "A_d (rad/s)",
    "sigma_d": "σ_d (rad/s)",
    "total_d": "A_d + kσ_d (rad/s)",
    "a_dd": "A_dd (rad/s²)",
    "sigma_dd": "σ_dd (rad/s²)",
    "total_dd": "A_dd + kσ_dd (rad/s²)",
}


def _describe_settings(section: Section, *, ts: float, omega_c: float, kappa: float) -> None:
    section.paragraph(
        f"Sampling time Ts = {ts:g} s; cut-off of D2 ωc = {omega_c:.6g} rad/s "
        f"({omega_c / (2 * math.pi):.4g} Hz); position resolution κ = {kappa:.4e} rad, "
        f"so white quantization noise of variance σξ² = κ²/12 = {quantization_variance(kappa):.4e}"
        " rad²."
    )


def build_filters_report(
    filters: Iterable[DiscreteFilter] | Mapping[str, DiscreteFilter],
    *,
    out_dir: str | Path,
    ts: float = DEFAULT_TS,
    omega_c: float = DEFAULT_OMEGA_C,
    config_text: str | None = None,
    kappa: float = DEFAULT_KAPPA,
    trajectory: TrajectoryBounds | None = None,
    k: float = 3.0,
    response: ResponseKind = "discrete",
    n_points: int = 400,
    versions: Mapping[str, str] | None = None,
) -> Path:
    """Write the Bode / noise-variance report of ``filters`` to ``out_dir`` and return the page.

    Parameters
    ----------
    filters : iterable or mapping of DiscreteFilter
        The filters (e.g. D1, D2 and user filters), each with its own name.
    out_dir : str or Path
        The report folder, created if needed; files in it are replaced atomically.
    ts : float, optional
        The sampling time of the study, s (stated in the report).
    omega_c : float, optional
        The cut-off pulsation of D2, rad/s, marked on Fig. 1.
    config_text : str, optional
        The configuration that produced the report, shown verbatim (escaped).
    kappa : float, optional
        Position resolution κ, rad; the noise variance is κ²/12.
    trajectory : TrajectoryBounds, optional
        Bounds for A_d, A_dd; the paper's T1 by default.
    k : float, optional
        Coverage factor of the noise terms (3 in the paper).
    response : {"discrete", "bilinear"}, optional
        Response used by A_d, A_dd (see :mod:`filters.bounds`).
    n_points : int, optional
        Pulsations per curve of Fig. 1.
    versions : mapping, optional
        Package versions for the provenance block; installed versions by default.

    Returns
    -------
    Path
        ``out_dir/report.html``.

    Raises
    ------
    ConfigError
        If there is no filter, two share a name, or a setting is out of range.
    """
    chosen = check_filter_list(filters)
    trajectory = paper_t1() if trajectory is None else trajectory
    folder = Path(out_dir)
    responses = [frequency_response(filt, n_points=n_points) for filt in chosen]
    gains = noise_gains_frame(chosen)
    bounds = bounds_frame(chosen, trajectory, kappa=kappa, k=k, response=response)
    for name, frame in (
        ("filters", filters_frame(chosen)),
        ("noise_gains", gains),
        ("derivative_bounds", bounds),
        ("frequency_responses", responses_frame(responses)),
    ):
        write_table_csv(frame, folder, name)
    bode = save_figure(bode_figure(responses, omega_c=omega_c), folder, "bode")

    document = HtmlDocument(
        "Numerical differentiation: Bode and noise-variance report",
        lead="Differentiation filters G(z), their bilinear continuous equivalents H(s), their "
        "noise-variance gains (Table I) and derivative-approximation bounds (Section III-C-b).",
    )
    section = document.section("Filters")
    _describe_settings(section, ts=ts, omega_c=omega_c, kappa=kappa)
    section.table(filters_frame(chosen), caption="Filters G(z) = B(z⁻¹)/A(z⁻¹)")
    add_bode_section(document, bode.png, chosen, omega_c=omega_c)
    add_gains_section(document, gains)
    add_bounds_section(document, bounds, trajectory, k=k, response=response)
    add_provenance(
        document,
        config_text=config_text,
        settings={
            "ts (s)": ts,
            "omega_c (rad/s)": omega_c,
            "kappa (rad)": kappa,
            "k": k,
            "bound response": response,
        },
        versions=versions,
    )
    return write_html(document, folder / "report.html")


def add_bode_section(
    document: HtmlDocument, png: bytes, filters: Sequence[DiscreteFilter], *, omega_c: float
) -> None:
    """Append Fig. 1 (the Bode figure ``png``) with its explanation.

    Parameters
    ----------
    document : HtmlDocument
        The page to append to.
    png : bytes
        The PNG of :func:`~reports.figures.bode_figure`.
    filters : sequence of DiscreteFilter
        The filters drawn, named in the caption.
    omega_c : float
        The cut-off pulsation of D2 marked on the figure, rad/s.
    """
    names = ", ".join(filt.name for filt in filters)
    section = document.section("Frequency responses (Fig. 1)")
    section.paragraph(
        "H(jω) is the bilinear (Tustin) equivalent of G(z), so H(jω) = G(e^{jΩTs}) at the warped "
        "pulsation Ω = (2/Ts)·atan(ωTs/2); the exact discrete response G(e^{jωTs}) is drawn beside "
        "it, dashed. Both depart from the exact derivative s at high frequencies: the signal is "
        "low-pass filtered and its phase is shifted."
    )
    section.figure(
        png,
        caption=f"Fig. 1: magnitude and phase of the exact derivative s and of {names} "
        f"(solid: bilinear H(jω); dashed: discrete G(e^{{jωTs}})), ωc = {omega_c:.6g} rad/s. "
        "Files: figures/bode.png, figures/bode.svg.",
    )


def add_gains_section(document: HtmlDocument, gains: pd.DataFrame) -> None:
    """Append Table I beside the closed forms (24), (25) and the paper's printed values.

    Parameters
    ----------
    document : HtmlDocument
        The page to append to.
    gains : pandas.DataFrame
        The table of :func:`~reports.filters_tables.noise_gains_frame`.
    """
    section = document.section("Noise-variance gains (Table I)")
    section.paragraph(
        "White position noise ξ of variance σξ² filtered by G has variance σd² = σξ²·Σ g[k]² "
        "(Parseval); the acceleration estimate applies G twice, σdd² = σξ²·Σ (g∗g)[k]². The "
        "energies are computed exactly from the filter's state space; the closed forms are (24) "
        "for D1 and (25) for D2 (their acceleration forms derived the same way). 'paper' is the "
        "value printed in Table I, shown only for the paper's D1 and D2 at Ts = 1 ms and "
        "ωc = 2π·110 rad/s."
    )
    section.table(
        _gains_table(gains), caption="Table I: σ²/σξ² per filter (tables/noise_gains.csv)"
    )


def add_bounds_section(
    document: HtmlDocument,
    bounds: pd.DataFrame,
    trajectory: TrajectoryBounds,
    *,
    k: float,
    response: ResponseKind,
) -> None:
    """Append the derivative-approximation bounds A_d, A_dd and their totals per filter.

    Parameters
    ----------
    document : HtmlDocument
        The page to append to.
    bounds : pandas.DataFrame
        The table of :func:`~reports.filters_tables.bounds_frame`, indexed by (filter, axis).
    trajectory : TrajectoryBounds
        The trajectory the bounds are for, described in the text.
    k : float
        Coverage factor of the noise terms.
    response : {"discrete", "bilinear"}
        The response the bounds used (see :mod:`filters.bounds`).
    """
    section = document.section("Derivative-approximation bounds")
    kind = (
        "the exact discrete response G(e^{jω_eq Ts}) (a true bound for sampled sinusoids)"
        if response == "discrete"
        else "the bilinear H(jω_eq), as the paper writes it (slightly below the true bound)"
    )
    section.paragraph(
        f"Trajectory {trajectory.name}: {trajectory.description}. Each axis is replaced by its "
        "equivalent sinusoid E_eq = v_max²/a_max, ω_eq = a_max/v_max; A_d = |R − jω_eq|·E_eq and "
        f"A_dd = |R² + ω_eq²|·E_eq with R {kind}. Totals add k = {k:g} standard deviations of "
        "the filtered noise (tables/derivative_bounds.csv)."
    )
    for name, frame in bounds.groupby(level="filter", sort=False):
        table = frame.droplevel("filter")[list(_BOUND_LABELS)].rename(columns=_BOUND_LABELS)
        section.table(table, caption=f"{name}: bounds on |δq̇| and |δq̈| per axis")
