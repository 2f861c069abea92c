"""The drawing surface of the reports: figures on an Agg canvas and their PNG/SVG files.

Figures are :class:`matplotlib.figure.Figure` objects attached to
:class:`~matplotlib.backends.backend_agg.FigureCanvasAgg`: they render headless and never enter
pyplot's figure registry. matplotlib is imported when a figure is made, not at import.
"""

from __future__ import annotations

import io
from collections.abc import Iterator
from contextlib import contextmanager
from dataclasses import dataclass, field
from pathlib import Path
from typing import TYPE_CHECKING, Literal

import numpy as np

from reports.files import check_file_stem, write_bytes_atomic

if TYPE_CHECKING:
    from matplotlib.figure import Figure


def new_figure(
    *, nrows: int = 1, ncols: int = 1, size: tuple[float, float] = (8.0, 4.5), sharex: bool = False
) -> tuple[Figure, np.ndarray]:
    """Return a constrained-layout figure on an Agg canvas and its axes as a 2-D array.

    Parameters
    ----------
    nrows, ncols : int, optional
        Grid of axes.
    size : tuple of float, optional
        Width and height in inches.
    sharex : bool, optional
        Share the x axis between all axes.

    Returns
    -------
    figure : matplotlib.figure.Figure
        The figure, attached to an Agg canvas (not registered with pyplot).
    axes : numpy.ndarray of matplotlib.axes.Axes, shape (nrows, ncols)
        Its axes.
    """
    from matplotlib.backends.backend_agg import FigureCanvasAgg
    from matplotlib.figure import Figure

    figure = Figure(figsize=size, layout="constrained")
    FigureCanvasAgg(figure)
    axes = figure.subplots(nrows, ncols, sharex=sharex, squeeze=False)
    return figure, axes


@dataclass(frozen=True)
class SavedFigure:
    """Files of a saved figure and its PNG bytes (for embedding in the HTML page).

    Parameters
    ----------
    name : str
        The file stem.
    png_path : Path
        ``DIR/figures/NAME.png``.
    svg_path : Path or None
        ``DIR/figures/NAME.svg``, None when not written.
    png : bytes
        The PNG as written.
    """

    name: str
    png_path: Path
    svg_path: Path | None
    png: bytes = field(repr=False)


def figure_bytes(figure: Figure, *, fmt: Literal["png", "svg"] = "png", dpi: int = 150) -> bytes:
    """Return the figure encoded as PNG or SVG, without a creation date (reproducible files).

    Parameters
    ----------
    figure : matplotlib.figure.Figure
        The figure.
    fmt : {"png", "svg"}, optional
        The encoding.
    dpi : int, optional
        Resolution of a PNG, dots per inch, and the one the layout is computed at (an SVG's
        too: see :func:`layout_held`).

    Returns
    -------
    bytes
        The encoded image.
    """
    with layout_held(figure, dpi):
        return _encoded(figure, fmt, dpi)


def _encoded(figure: Figure, fmt: Literal["png", "svg"], dpi: int) -> bytes:
    from matplotlib import rc_context

    buffer = io.BytesIO()
    metadata = {"Date": None} if fmt == "svg" else None
    with rc_context({"svg.hashsalt": "workbench", "svg.fonttype": "path"}):
        figure.savefig(buffer, format=fmt, dpi=dpi, metadata=metadata)
    return buffer.getvalue()


@contextmanager
def layout_held(figure: Figure, dpi: int) -> Iterator[None]:
    """Lay the figure out once at ``dpi`` and keep that layout for the encodings in the block.

    ``savefig`` of a figure with a layout engine first draws the whole figure without output
    to lay it out, then draws it again to render it, and does both for each encoding. Here
    the engine runs alone (no draw) and once for all the encodings in the block, and each
    encoding draws once. The reports' PNGs come out the same, byte for byte. An SVG is laid
    out at the PNG's resolution, where ``savefig`` alone lays it out at 72 dpi: its text
    extents are measured in other pixels, and its positions move by a fraction of a point.

    Parameters
    ----------
    figure : matplotlib.figure.Figure
        The figure; its layout engine is restored on leaving the block.
    dpi : int
        The resolution the layout is computed at (that of the PNG: text extents are measured
        in its pixels).

    Yields
    ------
    None
        Within the block, the figure draws with the layout it was given on entry.
    """
    from matplotlib import rc_context

    engine = figure.get_layout_engine()
    if engine is None or not figure.axes:
        yield
        return
    resolution, figure.dpi = figure.dpi, dpi
    try:
        engine.execute(figure)
    finally:
        figure.dpi = resolution
    with rc_context({"figure.autolayout": False, "figure.constrained_layout.use": False}):
        figure.set_layout_engine(None)
    try:
        yield
    finally:
        figure.set_layout_engine(engine)


def save_figure(
    figure: Figure, out_dir: str | Path, name: str, *, dpi: int = 150, svg: bool = True
) -> SavedFigure:
    """Write ``out_dir/figures/NAME.png`` and ``NAME.svg`` atomically.

    Parameters
    ----------
    figure : Figure
        The figure.
    out_dir : str or Path
        The report folder.
    name : str
        The file stem (letters, digits, ``_ . -``).
    dpi : int, optional
        Resolution of the PNG.
    svg : bool, optional
        Also write the SVG (vector, for papers; large for long noisy signals).

    Returns
    -------
    SavedFigure

    Raises
    ------
    ConfigError
        If ``name`` is not a plain file stem.
    """
    stem = check_file_stem(name, what="figure name")
    return write_figure_files(out_dir, stem, *encoded_files(figure, dpi=dpi, svg=svg))


def encoded_files(
    figure: Figure, *, dpi: int = 150, svg: bool = True
) -> tuple[bytes, bytes | None]:
    """Return the figure's PNG and SVG, both of one layout (:func:`layout_held`).

    Parameters
    ----------
    figure : Figure
        The figure.
    dpi : int, optional
        Resolution of the PNG.
    svg : bool, optional
        Also encode the SVG.

    Returns
    -------
    png : bytes
    svg : bytes or None
        None when not asked for.
    """
    with layout_held(figure, dpi):
        return _encoded(figure, "png", dpi), _encoded(figure, "svg", dpi) if svg else None


def write_figure_files(
    out_dir: str | Path, name: str, png: bytes, svg: bytes | None
) -> SavedFigure:
    """Write encoded figure files as ``out_dir/figures/NAME.png`` (and ``.svg``) atomically.

    Parameters
    ----------
    out_dir : str or Path
        The report folder.
    name : str
        The file stem (letters, digits, ``_ . -``).
    png : bytes
        The PNG.
    svg : bytes or None
        The SVG, or None for none.

    Returns
    -------
    SavedFigure

    Raises
    ------
    ConfigError
        If ``name`` is not a plain file stem.
    """
    stem = check_file_stem(name, what="figure name")
    folder = Path(out_dir) / "figures"
    png_path = write_bytes_atomic(folder / f"{stem}.png", png)
    svg_path = None if svg is None else write_bytes_atomic(folder / f"{stem}.svg", svg)
    return SavedFigure(name=stem, png_path=png_path, svg_path=svg_path, png=png)
