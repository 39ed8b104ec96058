"""What every figure of :mod:`jaxarray.plots` shares: a new figure on an Agg canvas, saving it in one or
several formats, the design-space axis labels, the legend of the reasons an index has no value, and the
sweep look-ups the figures need (time series, nearest stiffness).

Figures are :class:`matplotlib.figure.Figure` objects with their own Agg canvas, built without pyplot,
so nothing here changes the caller's matplotlib backend or global figure state (safe in a notebook).
"""

from __future__ import annotations

import os
from collections.abc import Sequence
from pathlib import Path
from typing import TYPE_CHECKING

import numpy as np

from ..indices import FAILED, NOT_LATCHED, NOT_SETTLED, WINDOW_TRUNCATED
from ..results import SweepResult, save_figure

if TYPE_CHECKING:
    from matplotlib.figure import Figure

__all__ = ["K_LABEL", "THETA_LABEL", "TIME_LABEL", "LINESTYLES", "NAN_REASONS", "new_figure", "save_file",
           "save_formats", "supported_formats", "nan_reasons", "nearest_stiffness", "sweep_series"]

#: Axis labels of the design space and of time.
K_LABEL = "torsion spring stiffness K [N·m/rad]"
THETA_LABEL = "residual preload θ_r [π rad]"
TIME_LABEL = "time t [s]"
#: Line styles that number the joints, hinges or sweeps of one plot.
LINESTYLES = ("-", "--", ":", "-.")
#: Why an index has no value, most decisive status bit first: (bit, legend text, marker colour).
NAN_REASONS = ((FAILED, "run failed", "red"), (NOT_LATCHED, "not latched", "black"),
               (NOT_SETTLED, "not settled", "tab:purple"), (WINDOW_TRUNCATED, "impulse window truncated", "tab:brown"))


def new_figure(figsize: tuple[float, float], layout: str | None = "constrained") -> Figure:
    """A figure of ``figsize`` [inch] on its own Agg canvas (no pyplot)."""
    from matplotlib.backends.backend_agg import FigureCanvasAgg
    from matplotlib.figure import Figure

    fig = Figure(figsize=figsize, layout=layout)
    FigureCanvasAgg(fig)
    return fig


def supported_formats() -> set[str]:
    """File extensions (without the dot) that the figures can be written in."""
    from matplotlib.backends.backend_agg import FigureCanvasAgg
    from matplotlib.figure import Figure

    return set(FigureCanvasAgg(Figure()).get_supported_filetypes())


def save_file(fig: Figure, path: str | os.PathLike, dpi: int = 120) -> Path:
    """Write ``fig`` to ``path`` (format from the extension; parent folders created); returns the path."""
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    save_figure(fig, path, dpi=dpi)
    return path


def save_formats(fig: Figure, out_dir: str | os.PathLike, stem: str, formats: Sequence[str],
                 dpi: int = 120) -> list[Path]:
    """Write ``fig`` to ``out_dir/stem.<fmt>`` for each format (a string is one format); returns the paths."""
    if isinstance(formats, str):
        formats = (formats,)
    out = Path(out_dir)
    out.mkdir(parents=True, exist_ok=True)
    paths = []
    for fmt in formats:
        path = out / f"{stem}.{fmt.lstrip('.')}"
        save_figure(fig, path, dpi=dpi)
        paths.append(path)
    return paths


def nan_reasons(result: SweepResult, name: str) -> list[tuple[str, str, np.ndarray]]:
    """For designs whose index ``name`` is NaN (or whose run failed): (reason, colour, mask over the designs)."""
    value = np.asarray(result.indices[name], float)
    status = np.asarray(result.status).astype(int)
    left = ~np.isfinite(value) | ((status & FAILED) != 0)
    out = []
    for bit, text, colour in NAN_REASONS:
        mask = left & ((status & bit) != 0)
        if mask.any():
            out.append((text, colour, mask))
        left &= ~mask
    if left.any():
        out.append(("no status bit set", "0.4", left))
    return out


def sweep_series(result: SweepResult) -> dict[str, np.ndarray]:
    """The sweep's time series; ValueError if it kept none."""
    if result.series is None:
        raise ValueError("this sweep kept no time series; rerun it with series=True")
    return result.series


def nearest_stiffness(result: SweepResult, requested: float) -> float:
    """The sweep's stiffness value [N m/rad] closest to ``requested``."""
    k = np.unique(np.asarray(result.designs["stiffness"], float))
    return float(k[np.argmin(np.abs(k - float(requested)))])
