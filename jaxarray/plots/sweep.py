"""Figures of grid sweeps over (K [N m/rad], θ_r [π rad]): response surfaces of each index, time series
at one stiffness by residual preload, two systems compared, and relative surrogate errors [%]."""

from __future__ import annotations

import math
import os
from collections.abc import Sequence
from pathlib import Path
from typing import TYPE_CHECKING

import numpy as np

from ..formatting import pi_text
from ..indices import INDEX_NAMES, NOT_SETTLED, index_label
from ..results import SweepResult
from ._style import (
    K_LABEL,
    LINESTYLES,
    NAN_REASONS,
    THETA_LABEL,
    TIME_LABEL,
    nan_reasons,
    nearest_stiffness,
    new_figure,
    save_formats,
    sweep_series,
)

if TYPE_CHECKING:
    from matplotlib.figure import Figure

__all__ = ["figure_surface", "plot_response_surfaces", "plot_series_by_preload", "plot_system_comparison",
           "plot_surrogate_errors"]


def _system_text(result: SweepResult) -> str:
    return f"{result.config.system} panels, {result.config.joints} joints"


def _grid_axes(result: SweepResult) -> tuple[np.ndarray, np.ndarray]:
    """The grid's stiffness values K (n_K,) [N m/rad] and preloads (n_theta,) [π rad]; checks the grid."""
    if result.grid_shape is None:
        raise ValueError("this sweep has no grid_shape: response surfaces need a (K, theta_r) grid sweep "
                         "(run it with grid_shape=(n_K, n_theta))")
    shape = tuple(int(s) for s in result.grid_shape)
    kk = np.asarray(result.designs["stiffness"], float).reshape(shape)
    tt = np.asarray(result.designs["residual_preload"], float).reshape(shape) / math.pi
    k, t = kk[:, 0], tt[0, :]
    if not (np.allclose(kk, k[:, None]) and np.allclose(tt, t[None, :])):
        raise ValueError(f"the designs are not a K-major (K, theta_r) grid of shape {shape}")
    return k, t


def _sorted_grid(result: SweepResult, values: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """K, θ_r/π and ``values`` reshaped to the grid, with both axes in increasing order."""
    k, t = _grid_axes(result)
    ik, it = np.argsort(k), np.argsort(t)
    grid = np.asarray(values).reshape(result.grid_shape)
    return k[ik], t[it], grid[np.ix_(ik, it)]


def _log_axis(v: np.ndarray) -> bool:
    return bool(v.size > 1 and np.all(v > 0) and v.max() / v.min() >= 20.0)


def _edges(v: np.ndarray, log: bool) -> np.ndarray:
    """Cell edges around the increasing centres ``v`` (geometric midpoints on a log axis)."""
    if v.size == 1:
        return v[0] * np.array([0.9, 1.1]) if log or v[0] != 0 else np.array([-0.5, 0.5])
    w = np.log(v) if log else v
    mid = 0.5 * (w[1:] + w[:-1])
    e = np.concatenate([[2 * w[0] - mid[0]], mid, [2 * w[-1] - mid[-1]]])
    return np.exp(e) if log else e


def _draw_surface(fig: Figure, ax, result: SweepResult, name: str, annotate: bool | None = None) -> list:
    """One response surface of index ``name`` on ``ax`` (with its colourbar); returns the legend handles
    of the designs without a value ("x" markers, one entry per reason)."""
    from matplotlib import colormaps
    from matplotlib.colors import Normalize
    from matplotlib.patches import Rectangle
    from matplotlib.ticker import MaxNLocator

    k, t, z = _sorted_grid(result, np.asarray(result.indices[name], float))
    finite = np.isfinite(z)
    lo, hi = (float(z[finite].min()), float(z[finite].max())) if finite.any() else (0.0, 1.0)
    if hi <= lo:
        pad = 0.05 * abs(lo) if lo != 0 else 0.5
        lo, hi = lo - pad, hi + pad
    norm = Normalize(lo, hi)
    cmap = colormaps["viridis"]
    log = _log_axis(k)
    if log:
        ax.set_xscale("log")
    # Hatched background: shows through where the surface has no value.
    ax.add_patch(Rectangle((0, 0), 1, 1, transform=ax.transAxes, fill=False, hatch="//", edgecolor="0.8",
                           lw=0, zorder=0))
    zm = np.ma.masked_invalid(z)
    small = z.size <= 64 or min(z.shape) < 2
    if small:
        mappable = ax.pcolormesh(_edges(k, log), _edges(t, False), zm.T, cmap=cmap, norm=norm, shading="flat",
                                 edgecolors="white", linewidth=0.5)
        if annotate is None or annotate:
            for i, kv in enumerate(k):
                for j, tv in enumerate(t):
                    if finite[i, j]:
                        r, g, b, _ = cmap(norm(z[i, j]))
                        ink = "black" if 0.299 * r + 0.587 * g + 0.114 * b > 0.5 else "white"
                        ax.text(kv, tv, f"{z[i, j]:.3g}", ha="center", va="center", fontsize="small", color=ink)
        if k.size <= 8:
            ax.set_xticks(k, [f"{v:g}" for v in k])
        if t.size <= 12:
            ax.set_yticks(t, [f"{v:.3g}" for v in t])
    else:
        levels = MaxNLocator(12).tick_values(lo, hi)
        mappable = ax.contourf(k, t, zm.T, levels=levels, cmap=cmap, norm=norm)
        kk, tt = np.meshgrid(k, t, indexing="ij")
        ax.plot(kk[finite], tt[finite], ".", color="white", ms=3.5, mec="0.2", mew=0.4, zorder=3)
        ax.set_xlim(k[0], k[-1])
        ax.set_ylim(t[0], t[-1])
    fig.colorbar(mappable, ax=ax, label=index_label(name))
    if not finite.any():
        ax.text(0.5, 0.5, "no design has a value", transform=ax.transAxes, ha="center", va="center")

    handles = []
    kd = np.asarray(result.designs["stiffness"], float)
    td = np.asarray(result.designs["residual_preload"], float) / math.pi
    for text, colour, mask in nan_reasons(result, name):
        (h,) = ax.plot(kd[mask], td[mask], "x", color=colour, ms=9, mew=2.0, zorder=4, clip_on=False,
                       label=f"no value: {text} ({int(mask.sum())})")
        handles.append(h)
    ax.set_xlabel(K_LABEL)
    ax.set_ylabel(THETA_LABEL)
    return handles


def figure_surface(result: SweepResult, name: str) -> Figure:
    """The response surface of index ``name`` over (K [N m/rad], θ_r [π rad]) of a grid sweep, values
    annotated on small grids, designs without a value marked "x" by reason; the figure, unsaved."""
    fig = new_figure((7.0, 5.6))
    ax = fig.subplots()
    handles = _draw_surface(fig, ax, result, name)
    if handles:
        fig.legend(handles=handles, loc="outside lower center", ncols=min(len(handles), 3), fontsize="small")
    ax.set_title(f"{index_label(name)} — {_system_text(result)}")
    return fig


def _figure_surfaces(result: SweepResult) -> Figure:
    """All five response surfaces (2 x 3 panels; the sixth holds the legend)."""
    fig = new_figure((16.0, 9.5))
    axes = fig.subplots(2, 3).ravel()
    legend: dict[str, object] = {}
    for ax, name in zip(axes, INDEX_NAMES, strict=False):
        for h in _draw_surface(fig, ax, result, name, annotate=False):
            legend.setdefault(h.get_label().split(" (")[0], h)
        ax.set_title(index_label(name))
    spare = axes[len(INDEX_NAMES)]
    spare.axis("off")
    if legend:
        spare.legend(handles=list(legend.values()), labels=list(legend), loc="center", title="designs marked x")
    fig.suptitle(f"response surfaces — {_system_text(result)}")
    return fig


def plot_response_surfaces(result: SweepResult, out_dir: str | os.PathLike,
                           formats: Sequence[str] = ("png",)) -> list[Path]:
    """Response surface of each index over stiffness K [N m/rad] x residual preload θ_r [π rad] of a grid
    sweep: ``surface_<index>.<fmt>`` (values annotated on small grids; designs without a value marked "x",
    by reason, over a hatched background) and the overview ``surfaces.<fmt>``. Returns the written paths.

    Raises ValueError if the sweep has no ``grid_shape``.
    """
    _grid_axes(result)
    paths = []
    for name in INDEX_NAMES:
        paths += save_formats(figure_surface(result, name), out_dir, f"surface_{name}", formats)
    paths += save_formats(_figure_surfaces(result), out_dir, "surfaces", formats)
    return paths


def _figure_series(result: SweepResult, stiffness: float) -> Figure:
    """Contact-force peaks [N], lock torques [N m] and CCL torque [N m] vs time [s] at one K, one colour per θ_r
    (no CCL panel for a chain without a cable loop: one panel)."""
    from matplotlib import colormaps
    from matplotlib.lines import Line2D

    s = sweep_series(result)
    t = np.asarray(s["t"], float)
    kd = np.asarray(result.designs["stiffness"], float)
    idx = np.flatnonzero(np.isclose(kd, stiffness, rtol=1e-9, atol=0.0))
    idx = idx[np.argsort(np.asarray(result.designs["residual_preload"], float)[idx])]
    status = np.asarray(result.status).astype(int)
    colours = colormaps["viridis"](np.linspace(0.0, 0.9, len(idx)))

    force = np.asarray(s["contact_force_peak"], float)
    lock = np.asarray(s["lock_torque"], float)
    ccl = np.asarray(s["ccl_torque"], float)
    loops = ccl.shape[-1]
    fig = new_figure((9.0, 10.0 if loops else 7.0))
    axes = fig.subplots(3 if loops else 2, 1, sharex=True)
    ax_f, ax_lk = axes[:2]
    handles = []
    for c, i in zip(colours, idx, strict=True):
        th = float(result.designs["residual_preload"][i]) / math.pi
        note = "; ".join(text for bit, text, _ in NAN_REASONS if status[i] & bit and bit < NOT_SETTLED)
        label = f"θ_r = {pi_text(th)}" + (f" ({note})" if note else "")
        for k in range(force.shape[-1]):
            ax_f.plot(t, force[i, :, k], color=c, lw=1.0, ls=LINESTYLES[k % 4])
        for h in range(lock.shape[-1]):
            ax_lk.plot(t, lock[i, :, h], color=c, lw=1.0, ls=LINESTYLES[h % 4])
        for m in range(loops):
            axes[2].plot(t, ccl[i, :, m], color=c, lw=1.0, ls=LINESTYLES[m % 4])
        handles.append(Line2D([], [], color=c, lw=1.5, label=label))

    def keys(ax, what: str, n: int) -> None:
        if n > 1:
            ax.legend(handles=[Line2D([], [], color="0.3", ls=LINESTYLES[q % 4], label=f"{what} {q + 1}")
                               for q in range(n)], loc="upper right", fontsize="small")

    keys(ax_f, "joint", force.shape[-1])
    keys(ax_lk, "hinge", lock.shape[-1])
    ax_f.set_ylabel("contact force peak [N]")
    ax_f.set_title("normal contact force at each joint (peak per output interval)")
    ax_lk.set_ylabel("lock torque [N·m]")
    ax_lk.set_title("latch (lock) torque of each hinge")
    if loops:
        keys(axes[2], "loop", loops)
        axes[2].set_ylabel("CCL torque [N·m]")
        axes[2].set_title("closed cable loop torque")
    axes[-1].set_xlabel(TIME_LABEL)
    for ax in axes:
        ax.grid(True, alpha=0.3)
    if t.size:
        axes[-1].set_xlim(t[0], t[-1])
    if handles:
        fig.legend(handles=handles, loc="outside lower center", ncols=min(len(handles), 4), fontsize="small",
                   title="residual preload")
    fig.suptitle(f"K = {stiffness:g} N·m/rad — {_system_text(result)}")
    return fig


def plot_series_by_preload(result: SweepResult, out_dir: str | os.PathLike, stiffness: Sequence[float] = (0.1, 0.2),
                           formats: Sequence[str] = ("png",)) -> list[Path]:
    """Time series at given stiffnesses K [N m/rad] (each taken as the sweep's nearest K), one line per
    residual preload θ_r: contact-force peaks [N], lock torques [N m] and CCL torque [N m] vs time [s]
    (seed Figs 12, 13, 15), to ``series_K<K>.<fmt>``. Returns the written paths.

    Raises ValueError if the sweep kept no time series.
    """
    sweep_series(result)
    paths: list[Path] = []
    done: set[float] = set()
    for req in np.atleast_1d(np.asarray(stiffness, float)):
        k = nearest_stiffness(result, req)
        if k in done:
            continue
        done.add(k)
        paths += save_formats(_figure_series(result, k), out_dir, f"series_K{k:g}", formats)
    return paths


def _check_same_grid(results: dict[str, SweepResult]) -> tuple[np.ndarray, np.ndarray]:
    if not results:
        raise ValueError("plot_system_comparison needs at least one sweep")
    items = list(results.items())
    k, t = _grid_axes(items[0][1])
    for key, r in items[1:]:
        k2, t2 = _grid_axes(r)
        if k2.shape != k.shape or t2.shape != t.shape or not (np.allclose(k2, k) and np.allclose(t2, t)):
            raise ValueError(f"sweep {key!r} is over a different (K, theta_r) grid than {items[0][0]!r}")
    return k, t


def _figure_compare(results: dict[str, SweepResult], name: str) -> Figure:
    """Index ``name`` vs θ_r [π rad], one colour per K, one line style per sweep (solid: the first)."""
    from matplotlib import colormaps
    from matplotlib.lines import Line2D

    k, _ = _check_same_grid(results)
    order = np.argsort(k)
    colours = colormaps["viridis"](np.linspace(0.0, 0.9, len(k)))
    fig = new_figure((8.5, 5.5))
    ax = fig.subplots()
    styles = []
    for s, (key, r) in enumerate(results.items()):
        ls = LINESTYLES[s % 4]
        kr, tr, z = _sorted_grid(r, np.asarray(r.indices[name], float))
        for c, i in zip(colours, range(len(kr)), strict=True):
            ax.plot(tr, z[i], color=c, ls=ls, marker="o" if s == 0 else "s", ms=4, lw=1.4,
                    mfc=c if s == 0 else "none")
        styles.append(Line2D([], [], color="0.3", ls=ls, marker="o" if s == 0 else "s",
                             mfc="0.3" if s == 0 else "none", label=f"{key} ({_system_text(r)})"))
    ks = [Line2D([], [], color=c, lw=2.0, label=f"K = {kv:g} N·m/rad")
          for c, kv in zip(colours, k[order], strict=True)]
    first = ax.legend(handles=ks, loc="upper left", fontsize="small", title="stiffness")
    ax.add_artist(first)
    ax.legend(handles=styles, loc="upper right", fontsize="small", title="sweep")
    ax.set_xlabel(THETA_LABEL)
    ax.set_ylabel(index_label(name))
    ax.set_title(f"{index_label(name)} vs residual preload (gaps: no value)")
    ax.grid(True, alpha=0.3)
    return fig


def plot_system_comparison(results: dict[str, SweepResult], out_dir: str | os.PathLike,
                           formats: Sequence[str] = ("png",)) -> list[Path]:
    """Each index vs residual preload θ_r [π rad] for sweeps over the same grid (e.g. ``{"flexible": r1,
    "rigid": r2}``; seed Figs 10, 14, 16): one colour per stiffness K, solid lines for the first sweep,
    dashed for the second, to ``compare_<index>.<fmt>``. Returns the written paths.

    Raises ValueError if a sweep has no grid or the grids differ.
    """
    _check_same_grid(results)
    paths = []
    for name in INDEX_NAMES:
        paths += save_formats(_figure_compare(results, name), out_dir, f"compare_{name}", formats)
    return paths


def plot_surrogate_errors(errors: dict[str, dict[str, np.ndarray]], out_dir: str | os.PathLike,
                          stem: str = "surrogate_errors", accept: Sequence[float] = (0.05, 0.15),
                          title: str | None = None, formats: Sequence[str] = ("png",)) -> list[Path]:
    """Relative surrogate errors on designs not used for fitting (seed Figs 11, 17 analogs).

    ``errors``: label (e.g. "flexible, 5×5") -> index name -> relative errors (m,) at the test designs.
    One panel per index: each label's errors against the test-design number [%], with the acceptance
    levels ``accept`` dashed.
    """
    labels = list(errors)
    names = [n for n in INDEX_NAMES if any(n in errors[lb] for lb in labels)]
    ncol = min(3, len(names))
    nrow = math.ceil(len(names) / ncol)
    fig = new_figure((4.2 * ncol, 3.2 * nrow))
    axes = np.atleast_1d(fig.subplots(nrow, ncol)).ravel()
    markers = "os^vD<>"
    for ax, name in zip(axes, names, strict=False):
        for j, lb in enumerate(labels):
            e = np.asarray(errors[lb].get(name, []), float) * 100
            ax.plot(np.arange(1, len(e) + 1), e, markers[j % len(markers)], ms=4, label=lb)
        for level in accept:
            ax.axhline(100 * level, color="0.4", ls="--", lw=0.8)
        ax.set_title(index_label(name))
        ax.set_xlabel("test design [-]")
        ax.set_ylabel("relative error [%]")
        ax.set_yscale("symlog", linthresh=1.0)
        ax.set_ylim(bottom=0.0)
    for ax in axes[len(names):]:
        ax.set_visible(False)
    axes[0].legend(fontsize=7)
    if title:
        fig.suptitle(title)
    return save_formats(fig, out_dir, stem, formats)
