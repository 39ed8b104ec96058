"""Figures of a run's motion: the deployment as an animated GIF (x, y [m]) and each journal's orbit in
its bearing (eccentricity [µm] coloured by time [s]).

Both take a :class:`jaxarray.Result` (one run, with its generalized coordinates ``q``) and rebuild
positions with :mod:`jaxarray.kinematics`.
"""

from __future__ import annotations

import os
from pathlib import Path

import numpy as np

from ..config import Config
from ..kinematics import body_outlines_series, journal_eccentricity_series
from ..params import Params
from ..results import atomic_path
from ..simulate import Result
from ._style import TIME_LABEL, new_figure, save_file

__all__ = ["frame_indices", "animate_deployment", "plot_journal_orbit"]

_COLOURS = ("tab:blue", "tab:orange", "tab:green", "tab:red", "tab:purple", "tab:brown")


def _one_run(result: Result) -> tuple[np.ndarray, np.ndarray]:
    t, q = np.asarray(result.t), np.asarray(result.q)
    if t.ndim != 1 or q.ndim != 2:
        raise ValueError(f"takes one run; result.t has shape {t.shape} and result.q {q.shape}")
    return t, q


def frame_indices(n_samples: int, frames: int) -> np.ndarray:
    """``frames`` distinct sample indices spread evenly from the first to the last sample (fewer when
    the run has fewer than ``frames`` samples)."""
    if frames < 1:
        raise ValueError(f"frames = {frames!r} must be >= 1")
    if frames == 1:
        return np.array([n_samples - 1])
    return np.unique(np.round(np.linspace(0, n_samples - 1, min(frames, n_samples))).astype(int))


def animate_deployment(result: Result, params: Params, config: Config, path: str | os.PathLike,
                       frames: int = 60, fps: int = 15, dpi: int = 80, points_per_element: int = 8) -> Path:
    """Animate one deployment to a GIF at ``path`` (matplotlib FuncAnimation + PillowWriter).

    Each frame draws the hub (its square outline, filled), every panel's centreline (rigid: root to
    tip; ANCF: the beam through its shape functions, ``points_per_element`` per element), the hinges'
    journal centres, and the path of the outermost tip so far, in the global frame (x [m], y [m],
    equal aspect, limits fixed to the whole motion). The title gives the time t [s] and the latches
    engaged. ``frames`` samples are spread evenly over the run (every sample if it has fewer), so
    the GIF has that many frames, shown at ``fps`` frames per second. Returns the path.
    """
    from matplotlib.animation import FuncAnimation, PillowWriter
    from matplotlib.patches import Polygon

    t, q = _one_run(result)
    geo = {k: np.asarray(v) for k, v in body_outlines_series(config, q, params, points_per_element).items()}
    hub, panels, journals = geo["hub"], geo["panels"], geo["journals"]
    latch = np.atleast_1d(np.asarray(result.latch_time, float))
    failure = float(np.asarray(result.failure_time))
    idx = frame_indices(len(t), frames)

    pts = np.concatenate([hub.reshape(-1, 2), panels.reshape(-1, 2)])
    lo, hi = pts.min(axis=0), pts.max(axis=0)
    pad = 0.08 * float(max(hi - lo)) + 0.05
    fig = new_figure((6.4, 5.2))
    ax = fig.subplots()
    ax.set_xlim(lo[0] - pad, hi[0] + pad)
    ax.set_ylim(lo[1] - pad, hi[1] + pad)
    ax.set_aspect("equal")
    ax.set_xlabel("x [m]")
    ax.set_ylabel("y [m]")
    ax.grid(True, alpha=0.3)
    hub_patch = Polygon(hub[0], closed=True, facecolor="0.8", edgecolor="0.3", lw=1.5, label="hub")
    ax.add_patch(hub_patch)
    lines = [ax.plot([], [], "-", lw=3, color=_COLOURS[k % len(_COLOURS)], label=f"panel {k + 1}")[0]
             for k in range(panels.shape[1])]
    tip = panels[:, -1, -1, :]
    (trace,) = ax.plot([], [], ":", lw=1, color="0.4", label="outer tip path")
    (hinges,) = ax.plot([], [], "o", ms=4, color="k", label="hinges (journal centres)")
    ax.legend(loc="lower right", fontsize="small")
    title = ax.set_title("")

    def draw(i: int):
        hub_patch.set_xy(hub[i])
        for k, line in enumerate(lines):
            line.set_data(panels[i, k, :, 0], panels[i, k, :, 1])
        trace.set_data(tip[: i + 1, 0], tip[: i + 1, 1])
        hinges.set_data(journals[i, :, 0], journals[i, :, 1])
        engaged = [str(k + 1) for k, tl in enumerate(latch) if np.isfinite(tl) and tl <= t[i] + 1e-12]
        text = f"t = {t[i]:.3f} s"
        text += f", latch {', '.join(engaged)} engaged" if engaged else ", deploying"
        if np.isfinite(failure) and t[i] >= failure:
            text += " (run failed)"
        title.set_text(text)
        return [hub_patch, *lines, trace, hinges, title]

    anim = FuncAnimation(fig, draw, frames=[int(i) for i in idx], blit=False, repeat=False)
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    with atomic_path(path) as tmp:
        anim.save(tmp, writer=PillowWriter(fps=fps), dpi=dpi)
    return path


def plot_journal_orbit(result: Result, params: Params, config: Config, path: str | os.PathLike,
                       title: str | None = None) -> Path:
    """Each clearance joint's journal orbit inside its bearing, one panel per joint, to ``path``.

    The eccentricity e = r_J - r_B (global frame, :func:`jaxarray.kinematics.journal_eccentricity`)
    in µm, coloured by time t [s] (colour bar), over the clearance circle |e| = c = R_B - R_J
    (dashed; outside it the journal penetrates the bearing); start (circle) and end (square) marked.
    With ideal joints the orbit is the pin constraint's violation (~0). Returns the path.
    """
    from matplotlib.collections import LineCollection
    from matplotlib.colors import Normalize

    t, q = _one_run(result)
    e = np.asarray(journal_eccentricity_series(config, q, params)) * 1e6  # (n, j, 2) [µm]
    c = float(np.asarray(params.clearance)) * 1e6
    n_j = e.shape[1]
    fig = new_figure((4.6 * n_j + 0.8, 4.4))
    axes = np.atleast_1d(fig.subplots(1, n_j))
    norm = Normalize(float(t[0]), float(t[-1]))
    phase = np.linspace(0.0, 2.0 * np.pi, 361)
    lc = None
    for k, ax in enumerate(axes):
        xy = e[:, k, :]
        radius = np.linalg.norm(xy, axis=-1)
        segments = np.stack([xy[:-1], xy[1:]], axis=1)
        lc = LineCollection(segments, cmap="viridis", norm=norm, lw=1.0)
        lc.set_array(0.5 * (t[:-1] + t[1:]))
        ax.add_collection(lc)
        ax.plot(c * np.cos(phase), c * np.sin(phase), "k--", lw=1.0, label=f"clearance c = {c:.3g} µm")
        ax.plot(*xy[0], "o", color="k", mfc="none", label="start")
        ax.plot(*xy[-1], "s", color="k", mfc="none", label="end")
        lim = 1.15 * max(c, float(np.max(radius)) if radius.size else 0.0)
        ax.set_xlim(-lim, lim)
        ax.set_ylim(-lim, lim)
        ax.set_aspect("equal")
        ax.set_xlabel("eccentricity e_x [µm]")
        ax.set_ylabel("eccentricity e_y [µm]")
        ax.grid(True, alpha=0.3)
        depth = float(np.max(radius)) - c
        ax.set_title(f"joint {k + 1}: max |e| = {np.max(radius):.3g} µm"
                     + (f" ({depth:.2g} µm into the bearing)" if depth > 0 else ""), fontsize="medium")
        ax.legend(loc="upper right", fontsize="x-small")
    if lc is not None:
        fig.colorbar(lc, ax=list(axes), label=TIME_LABEL)
    fig.suptitle(title if title is not None else
                 f"journal orbits in the bearings ({config.system} panels, {config.joints} joints)")
    return save_file(fig, path, dpi=110)
