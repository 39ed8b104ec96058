"""Figures of a run (the only module that imports matplotlib).

Figures are built on :class:`matplotlib.figure.Figure` directly, without pyplot, so nothing here
changes the caller's matplotlib backend or global figure state.
"""

from __future__ import annotations

import math
import os
from collections.abc import Sequence
from pathlib import Path

import numpy as np

from .indices import FAILED, NOT_LATCHED, NOT_SETTLED, WINDOW_TRUNCATED
from .results import INDEX_NAMES, INDEX_UNITS, SweepResult, save_figure
from .simulate import Result

__all__ = ["plot_run", "supported_formats", "plot_response_surfaces", "plot_series_by_preload",
           "plot_system_comparison", "plot_surrogate_errors", "plot_feasible_region", "plot_pareto_front",
           "plot_verification", "plot_redesign", "plot_optimization"]


def supported_formats() -> set[str]:
    """File extensions (without the dot) that :func:`plot_run` can write."""
    from matplotlib.backends.backend_agg import FigureCanvasAgg
    from matplotlib.figure import Figure

    return set(FigureCanvasAgg(Figure()).get_supported_filetypes())


def _latch_lines(axes, latch_time: np.ndarray, failure_time: float) -> None:
    colours = ("tab:green", "tab:olive", "tab:cyan", "tab:pink")
    for i, tl in enumerate(latch_time):
        if np.isfinite(tl):
            for k, ax in enumerate(axes):
                ax.axvline(tl, color=colours[i % len(colours)], ls="--", lw=1.0,
                           label=f"latch {i + 1} engaged, t = {tl:.3f} s" if k == 0 else None)
    if np.isfinite(failure_time):
        for k, ax in enumerate(axes):
            ax.axvline(failure_time, color="red", ls="-", lw=1.5,
                       label=f"run failed, t = {failure_time:.4g} s" if k == 0 else None)


def plot_run(result: Result, path: str | os.PathLike, title: str | None = None,
             lock_angle: tuple[float, ...] | None = None) -> Path:
    """Plot one run to ``path`` (format from the extension, e.g. ``.png``, ``.pdf``).

    Panels (time t [s] on the shared x axis): hinge angles theta_i and chord angles psi_i in
    multiples of pi [pi rad] (with the lock angles ``lock_angle`` [rad] dotted, if given); hub
    angle phi [rad, mrad or µrad, by its size]; normal contact force at each joint [N], sampled,
    over the shaded envelope of its per-interval peak; latch (lock) torque of each hinge [N m]
    with its |peak| envelope. Dashed vertical lines mark when each latch engaged; a red line marks a failure.
    """
    from matplotlib.backends.backend_agg import FigureCanvasAgg
    from matplotlib.figure import Figure

    t = np.asarray(result.t)
    theta = np.asarray(result.theta)
    psi = np.asarray(result.psi)
    phi = np.asarray(result.phi)
    force = np.asarray(result.contact_force)
    force_peak = np.asarray(result.contact_force_peak)
    lock = np.asarray(result.lock_torque)
    lock_peak = np.asarray(result.lock_torque_peak)
    latch = np.atleast_1d(np.asarray(result.latch_time, dtype=float))
    failure = float(np.asarray(result.failure_time))
    if t.ndim != 1:
        raise ValueError(f"plot_run takes one run; result.t has shape {t.shape}")

    fig = Figure(figsize=(9.0, 11.0), layout="constrained")
    FigureCanvasAgg(fig)
    ax_ang, ax_hub, ax_f, ax_lk = fig.subplots(4, 1, sharex=True)
    colours = ("tab:blue", "tab:orange", "tab:purple", "tab:brown")

    for i in range(theta.shape[1]):
        c = colours[i % len(colours)]
        ax_ang.plot(t, theta[:, i] / math.pi, color=c, lw=1.5, label=f"hinge angle θ{i + 1}")
        ax_ang.plot(t, psi[:, i] / math.pi, color=c, lw=1.0, ls=":", label=f"chord angle ψ{i + 1}")
    if lock_angle is not None:
        for i, a in enumerate(np.atleast_1d(np.asarray(lock_angle, float))):
            ax_ang.axhline(a / math.pi, color="0.5", lw=0.8, ls="-.",
                           label="lock angles θ_L" if i == 0 else None)
    ax_ang.set_ylabel("angle [π rad]")
    ax_ang.set_title("hinge angles θ and chord angles ψ")

    big = float(np.nanmax(np.abs(phi))) if phi.size and np.any(np.isfinite(phi)) else 0.0
    scale, unit = (1.0, "rad") if big >= 0.1 else (1e3, "mrad") if big >= 1e-4 else (1e6, "µrad")
    ax_hub.plot(t, phi * scale, color="tab:gray", label="hub angle φ")
    ax_hub.set_ylabel(f"hub angle φ [{unit}]")

    for k in range(force.shape[1]):
        c = colours[k % len(colours)]
        ax_f.fill_between(t, 0.0, force_peak[:, k], step="pre", color=c, alpha=0.25, lw=0,
                          label=f"joint {k + 1} peak per interval")
        ax_f.plot(t, force[:, k], color=c, lw=0.8, label=f"joint {k + 1} sampled")
    ax_f.set_ylabel("joint force [N]")
    ax_f.set_title("normal contact force at each joint (reaction force for ideal joints)")

    for i in range(lock.shape[1]):
        c = colours[i % len(colours)]
        ax_lk.plot(t, lock_peak[:, i], color=c, lw=0.6, ls="--", alpha=0.7,
                   label=f"|T_L{i + 1}| peak per interval")
        ax_lk.plot(t, lock[:, i], color=c, lw=1.2, label=f"latch torque T_L{i + 1}")
    ax_lk.set_ylabel("lock torque [N·m]")
    ax_lk.set_xlabel("time t [s]")
    ax_lk.set_title("latch (lock) torques")

    axes = (ax_ang, ax_hub, ax_f, ax_lk)
    _latch_lines(axes, latch, failure)
    for ax in axes:
        ax.grid(True, alpha=0.3)
        ax.legend(loc="best", fontsize="small", ncols=2)
    ax_lk.set_xlim(t[0], t[-1])
    fig.suptitle(title if title is not None else "jaxarray deployment")

    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    save_figure(fig, path, dpi=110)
    return path


# --- sweep figures ---------------------------------------------------------------------------------------------

_INDEX_LABELS = {"latch_time": "latch time", "stabilization_time": "stabilization time",
                 "max_contact_force": "max contact force", "impulse_sum": "impulse sum",
                 "max_lock_torque": "max lock torque"}
_UNIT_TEXT = {"N m": "N·m", "N s": "N·s", "N m/rad": "N·m/rad"}
_K_LABEL = "torsion spring stiffness K [N·m/rad]"
_THETA_LABEL = "residual preload θ_r [π rad]"
# Why an index has no value, most decisive status bit first: (bit, legend text, marker colour).
_NAN_REASONS = ((FAILED, "run failed", "red"), (NOT_LATCHED, "not latched", "black"),
                (NOT_SETTLED, "not settled", "tab:purple"), (WINDOW_TRUNCATED, "impulse window truncated", "tab:brown"))
_LINESTYLES = ("-", "--", ":", "-.")


def _index_label(name: str) -> str:
    """``"latch time [s]"``: the index name with its unit."""
    unit = INDEX_UNITS[name]
    return f"{_INDEX_LABELS.get(name, name.replace('_', ' '))} [{_UNIT_TEXT.get(unit, unit)}]"


def _pi_text(x: float) -> str:
    """An angle given in multiples of pi as text, e.g. ``1.5π``."""
    return f"{x:.3g}π"


def _system_text(result: SweepResult) -> str:
    return f"{result.config.system} panels, {result.config.joints} joints"


def _new_figure(figsize: tuple[float, float]):
    from matplotlib.backends.backend_agg import FigureCanvasAgg
    from matplotlib.figure import Figure

    fig = Figure(figsize=figsize, layout="constrained")
    FigureCanvasAgg(fig)
    return fig


def _save(fig, out_dir: str | os.PathLike, stem: str, formats: Sequence[str]) -> list[Path]:
    """Write ``fig`` to ``out_dir/stem.<fmt>`` for each format (dpi 120); returns the paths."""
    if isinstance(formats, str):
        formats = (formats,)
    out = Path(out_dir)
    out.mkdir(parents=True, exist_ok=True)
    paths = []
    for fmt in formats:
        path = out / f"{stem}.{fmt.lstrip('.')}"
        save_figure(fig, path, dpi=120)
        paths.append(path)
    return paths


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


def _nan_reasons(result: SweepResult, name: str) -> list[tuple[str, str, np.ndarray]]:
    """For designs whose index ``name`` is NaN (or whose run failed): (reason, colour, mask over the designs)."""
    value = np.asarray(result.indices[name], float)
    status = np.asarray(result.status).astype(int)
    left = ~np.isfinite(value) | ((status & FAILED) != 0)
    out = []
    for bit, text, colour in _NAN_REASONS:
        mask = left & ((status & bit) != 0)
        if mask.any():
            out.append((text, colour, mask))
        left &= ~mask
    if left.any():
        out.append(("no status bit set", "0.4", left))
    return out


def _draw_surface(fig, ax, result: SweepResult, name: str, annotate: bool | None = None) -> list:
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
    fig.colorbar(mappable, ax=ax, label=_index_label(name))
    if not finite.any():
        ax.text(0.5, 0.5, "no design has a value", transform=ax.transAxes, ha="center", va="center")

    handles = []
    kd = np.asarray(result.designs["stiffness"], float)
    td = np.asarray(result.designs["residual_preload"], float) / math.pi
    for text, colour, mask in _nan_reasons(result, name):
        (h,) = ax.plot(kd[mask], td[mask], "x", color=colour, ms=9, mew=2.0, zorder=4, clip_on=False,
                       label=f"no value: {text} ({int(mask.sum())})")
        handles.append(h)
    ax.set_xlabel(_K_LABEL)
    ax.set_ylabel(_THETA_LABEL)
    return handles


def _figure_surface(result: SweepResult, name: str):
    """The response surface of one index over (K [N m/rad], θ_r [π rad])."""
    fig = _new_figure((7.0, 5.6))
    ax = fig.subplots()
    handles = _draw_surface(fig, ax, result, name)
    if handles:
        fig.legend(handles=handles, loc="outside lower center", ncols=min(len(handles), 3), fontsize="small")
    ax.set_title(f"{_index_label(name)} — {_system_text(result)}")
    return fig


def _figure_surfaces(result: SweepResult):
    """All five response surfaces (2 x 3 panels; the sixth holds the legend)."""
    fig = _new_figure((16.0, 9.5))
    axes = fig.subplots(2, 3).ravel()
    legend: dict[str, object] = {}
    for ax, name in zip(axes, INDEX_NAMES, strict=False):
        for h in _draw_surface(fig, ax, result, name, annotate=False):
            legend.setdefault(h.get_label().split(" (")[0], h)
        ax.set_title(_index_label(name))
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
        paths += _save(_figure_surface(result, name), out_dir, f"surface_{name}", formats)
    paths += _save(_figure_surfaces(result), out_dir, "surfaces", formats)
    return paths


def _nearest_stiffness(result: SweepResult, requested: float) -> float:
    """The sweep's stiffness value [N m/rad] closest to ``requested``."""
    k = np.unique(np.asarray(result.designs["stiffness"], float))
    return float(k[np.argmin(np.abs(k - float(requested)))])


def _figure_series(result: SweepResult, stiffness: float):
    """Contact-force peaks [N], lock torques [N m] and CCL torque [N m] vs time [s] at one K, one colour per θ_r."""
    from matplotlib import colormaps
    from matplotlib.lines import Line2D

    if result.series is None:
        raise ValueError("this sweep kept no time series; rerun it with series=True")
    s = result.series
    t = np.asarray(s["t"], float)
    kd = np.asarray(result.designs["stiffness"], float)
    idx = np.flatnonzero(np.isclose(kd, stiffness, rtol=1e-9, atol=0.0))
    idx = idx[np.argsort(np.asarray(result.designs["residual_preload"], float)[idx])]
    status = np.asarray(result.status).astype(int)
    colours = colormaps["viridis"](np.linspace(0.0, 0.9, len(idx)))

    fig = _new_figure((9.0, 10.0))
    ax_f, ax_lk, ax_c = fig.subplots(3, 1, sharex=True)
    force = np.asarray(s["contact_force_peak"], float)
    lock = np.asarray(s["lock_torque"], float)
    ccl = np.asarray(s["ccl_torque"], float)
    handles = []
    for c, i in zip(colours, idx, strict=True):
        th = float(result.designs["residual_preload"][i]) / math.pi
        note = "; ".join(text for bit, text, _ in _NAN_REASONS if status[i] & bit and bit < 4)
        label = f"θ_r = {_pi_text(th)}" + (f" ({note})" if note else "")
        for k in range(force.shape[-1]):
            ax_f.plot(t, force[i, :, k], color=c, lw=1.0, ls=_LINESTYLES[k % 4])
        for h in range(lock.shape[-1]):
            ax_lk.plot(t, lock[i, :, h], color=c, lw=1.0, ls=_LINESTYLES[h % 4])
        for m in range(ccl.shape[-1]):
            ax_c.plot(t, ccl[i, :, m], color=c, lw=1.0, ls=_LINESTYLES[m % 4])
        handles.append(Line2D([], [], color=c, lw=1.5, label=label))

    def keys(ax, what: str, n: int) -> None:
        if n > 1:
            ax.legend(handles=[Line2D([], [], color="0.3", ls=_LINESTYLES[q % 4], label=f"{what} {q + 1}")
                               for q in range(n)], loc="upper right", fontsize="small")

    keys(ax_f, "joint", force.shape[-1])
    keys(ax_lk, "hinge", lock.shape[-1])
    keys(ax_c, "loop", ccl.shape[-1])
    ax_f.set_ylabel("contact force peak [N]")
    ax_f.set_title("normal contact force at each joint (peak per output interval)")
    ax_lk.set_ylabel("lock torque [N·m]")
    ax_lk.set_title("latch (lock) torque of each hinge")
    ax_c.set_ylabel("CCL torque [N·m]")
    ax_c.set_title("closed cable loop torque")
    ax_c.set_xlabel("time t [s]")
    for ax in (ax_f, ax_lk, ax_c):
        ax.grid(True, alpha=0.3)
    if t.size:
        ax_c.set_xlim(t[0], t[-1])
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
    if result.series is None:
        raise ValueError("this sweep kept no time series; rerun it with series=True")
    paths: list[Path] = []
    done: set[float] = set()
    for req in np.atleast_1d(np.asarray(stiffness, float)):
        k = _nearest_stiffness(result, req)
        if k in done:
            continue
        done.add(k)
        paths += _save(_figure_series(result, k), out_dir, f"series_K{k:g}", formats)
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


def _figure_compare(results: dict[str, SweepResult], name: str):
    """Index ``name`` vs θ_r [π rad], one colour per K, one line style per sweep (solid: the first)."""
    from matplotlib import colormaps
    from matplotlib.lines import Line2D

    k, _ = _check_same_grid(results)
    order = np.argsort(k)
    colours = colormaps["viridis"](np.linspace(0.0, 0.9, len(k)))
    fig = _new_figure((8.5, 5.5))
    ax = fig.subplots()
    styles = []
    for s, (key, r) in enumerate(results.items()):
        ls = _LINESTYLES[s % 4]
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
    ax.set_xlabel(_THETA_LABEL)
    ax.set_ylabel(_index_label(name))
    ax.set_title(f"{_index_label(name)} vs residual preload (gaps: no value)")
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
        paths += _save(_figure_compare(results, name), out_dir, f"compare_{name}", formats)
    return paths


# ---------------------------------------------------------------------------------------------------------
# Surrogate errors and hierarchical optimization (jaxarray.optimize.hierarchical.Optimization)
# ---------------------------------------------------------------------------------------------------------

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
    fig = _new_figure((4.2 * ncol, 3.2 * nrow))
    axes = np.atleast_1d(fig.subplots(nrow, ncol)).ravel()
    markers = "os^vD<>"
    for ax, name in zip(axes, names, strict=False):
        for j, lb in enumerate(labels):
            e = np.asarray(errors[lb].get(name, []), float) * 100
            ax.plot(np.arange(1, len(e) + 1), e, markers[j % len(markers)], ms=4, label=lb)
        for level in accept:
            ax.axhline(100 * level, color="0.4", ls="--", lw=0.8)
        ax.set_title(_index_label(name))
        ax.set_xlabel("test design [-]")
        ax.set_ylabel("relative error [%]")
        ax.set_yscale("symlog", linthresh=1.0)
        ax.set_ylim(bottom=0.0)
    for ax in axes[len(names):]:
        ax.set_visible(False)
    axes[0].legend(fontsize=7)
    if title:
        fig.suptitle(title)
    return _save(fig, out_dir, stem, formats)


def _latch_contours(ax, opt, rd) -> None:
    reg = rd.region
    kk, tt = np.meshgrid(reg.grid[0], reg.grid[1], indexing="ij")
    cs = ax.contour(kk, tt, reg.grid_latch_time, levels=list(reg.latch_range), colors="k", linewidths=1.2)
    ax.clabel(cs, fmt=lambda v: f"T_l = {v:g} s", fontsize=7)


def plot_feasible_region(opt, out_dir: str | os.PathLike, formats: Sequence[str] = ("png",)) -> list[Path]:
    """Layer 1 (seed Figs 18, 19 analogs): the ASA samples in the design box coloured by their latch
    time [s] (feasible ones filled), the latch-range boundary of the surrogate, the training designs;
    and the probability density of the latch time over the feasible samples [1/s]."""
    rd = opt.final
    reg = rd.region
    fig = _new_figure((10.5, 4.2))
    ax, hx = fig.subplots(1, 2, width_ratios=(1.3, 1))
    s = reg.samples
    ax.scatter(s[~reg.feasible, 0], s[~reg.feasible, 1], s=2, c="0.8", label="ASA sample, infeasible")
    sc = ax.scatter(s[reg.feasible, 0], s[reg.feasible, 1], s=2, c=reg.latch_time[reg.feasible], cmap="viridis",
                    label="ASA sample, feasible")
    fig.colorbar(sc, ax=ax, label="surrogate latch time [s]")
    _latch_contours(ax, opt, rd)
    ax.plot(rd.data.x[:, 0], rd.data.x[:, 1], "k+", ms=6, label="simulated design")
    ax.plot(*opt.choice.x, "r*", ms=12, label="optimum")
    ax.set_xlabel(_K_LABEL)
    ax.set_ylabel(_THETA_LABEL)
    ax.set_title(f"feasible region, {opt.system} system")
    ax.legend(fontsize=7, loc="upper right", markerscale=2)
    lo, hi = reg.latch_range
    hx.hist(reg.latch_time[reg.feasible], bins=40, range=(lo, hi), density=True, color="tab:blue", alpha=0.8)
    hx.set_xlabel("latch time T_l [s]")
    hx.set_ylabel("probability density [1/s]")
    hx.set_title(f"latch time in the feasible region ({int(reg.feasible.sum())} samples)")
    return _save(fig, out_dir, f"feasible_region_{opt.system}", formats)


def plot_pareto_front(opt, out_dir: str | os.PathLike, formats: Sequence[str] = ("png",)) -> list[Path]:
    """Layer 2: the Pareto front in each pair of objectives (surrogate values) with the re-simulated
    values of the verified designs, and the Pareto designs in the design box; the optimum starred."""
    rd = opt.final
    names = list(opt.settings.objectives)
    pairs = [(a, b) for i, a in enumerate(names) for b in names[i + 1:]]
    n = len(pairs) + 1
    ncol = min(n, 2)
    nrow = math.ceil(n / ncol)
    fig = _new_figure((5.0 * ncol, 3.9 * nrow))
    axes = np.atleast_1d(fig.subplots(nrow, ncol)).ravel()
    v = rd.verification
    c = opt.choice
    for ax, (a, b) in zip(axes, pairs, strict=False):
        ia, ib = names.index(a), names.index(b)
        ax.plot(rd.front.f[:, ia], rd.front.f[:, ib], "o", ms=4, color="tab:blue", label="Pareto front (surrogate)")
        if v is not None:
            pareto = np.array([r != "region" for r in v.role])
            ax.plot(v.simulated[a][pareto], v.simulated[b][pareto], "x", color="tab:red",
                    label="verified front design (simulation)")
            if (~pareto).any():
                ax.plot(v.simulated[a][~pareto], v.simulated[b][~pareto], "+", color="tab:purple",
                        label="verified region design (simulation)")
        ax.plot(c.predicted[a], c.predicted[b], "*", ms=12, color="gold", mec="k", label="optimum (surrogate)")
        ax.set_xlabel(_index_label(a))
        ax.set_ylabel(_index_label(b))
    ax = axes[len(pairs)]
    ax.plot(rd.front.x[:, 0], rd.front.x[:, 1], "o", ms=4, color="tab:blue", label="Pareto design")
    if v is not None:
        ax.plot(v.x[:, 0], v.x[:, 1], "x", color="tab:red", label="verified design")
    ax.plot(*c.x, "*", ms=12, color="gold", mec="k", label="optimum")
    _latch_contours(ax, opt, rd)
    ax.set_xlim(opt.lower[0], opt.upper[0])
    ax.set_ylim(opt.lower[1], opt.upper[1])
    ax.set_xlabel(_K_LABEL)
    ax.set_ylabel(_THETA_LABEL)
    ax.legend(fontsize=7)
    axes[0].legend(fontsize=7)
    for extra in axes[n:]:
        extra.set_visible(False)
    fig.suptitle(f"NSGA-II Pareto front, {opt.system} system ({len(rd.front.x)} distinct designs)")
    return _save(fig, out_dir, f"pareto_front_{opt.system}", formats)


def plot_verification(opt, out_dir: str | os.PathLike, formats: Sequence[str] = ("png",)) -> list[Path]:
    """Surrogate vs full simulation at the verified designs of every round (one panel per checked
    index, the diagonal is perfect agreement; shaded band: the acceptance tolerance)."""
    rounds = [r for r in opt.rounds if r.verification is not None]
    if not rounds:
        return []
    names = list(rounds[-1].verification.checked)
    fig = _new_figure((3.8 * len(names), 3.6))
    axes = np.atleast_1d(fig.subplots(1, len(names)))
    tol = opt.settings.tolerance
    for ax, name in zip(axes, names, strict=True):
        lo, hi = np.inf, -np.inf
        for r in rounds:
            v = r.verification
            ax.plot(v.simulated[name], v.predicted[name], "o", ms=4, label=f"round {r.number}")
            vals = np.concatenate([v.simulated[name], v.predicted[name]])
            vals = vals[np.isfinite(vals)]
            if vals.size:
                lo, hi = min(lo, vals.min()), max(hi, vals.max())
        if np.isfinite(lo):
            pad = 0.05 * (hi - lo if hi > lo else abs(hi) + 1e-12)
            line = np.array([lo - pad, hi + pad])
            ax.plot(line, line, "k-", lw=0.8)
            ax.fill_between(line, line * (1 - tol), line * (1 + tol), color="0.85", label=f"±{tol:.0%}")
        ax.set_xlabel(f"simulation: {_index_label(name)}")
        ax.set_ylabel("surrogate")
    axes[0].legend(fontsize=7)
    fig.suptitle(f"verification of the surrogates, {opt.system} system")
    return _save(fig, out_dir, f"verification_{opt.system}", formats)


def plot_redesign(opt, out_dir: str | os.PathLike, reference: tuple[str, Sequence[float]] | None = None,
                  formats: Sequence[str] = ("png",)) -> list[Path]:
    """The weighted choice for each T_s weight factor in the design box (seed Table 4 as a figure),
    with ``reference`` = (label, x) another system's optimum, e.g. ("flexible optimum", (K, θ_r/π))."""
    rd = opt.final
    fig = _new_figure((5.6, 4.4))
    ax = fig.subplots()
    ax.plot(rd.front.x[:, 0], rd.front.x[:, 1], "o", ms=3, color="0.7", label="Pareto design")
    xs = np.array([c.x for c in rd.choices])
    ax.plot(xs[:, 0], xs[:, 1], "-", color="tab:red", lw=1)
    groups: dict[tuple[float, float], list[float]] = {}
    for c in rd.choices:
        groups.setdefault((round(float(c.x[0]), 9), round(float(c.x[1]), 9)), []).append(c.ts_factor)
    for x, factors in groups.items():
        ax.plot(*x, "o", color="tab:red", ms=6)
        ax.annotate("T_s weight ×" + ", ".join(f"{f:g}" for f in factors), x, textcoords="offset points",
                    xytext=(5, 4), fontsize=7)
    if reference is not None:
        ax.plot(*reference[1], "*", ms=14, color="gold", mec="k", label=reference[0])
    _latch_contours(ax, opt, rd)
    ax.set_xlim(opt.lower[0], opt.upper[0])
    ax.set_ylim(opt.lower[1], opt.upper[1])
    ax.set_xlabel(_K_LABEL)
    ax.set_ylabel(_THETA_LABEL)
    ax.set_title(f"redesign of the {opt.system} system: raising the T_s weight")
    ax.legend(fontsize=7)
    return _save(fig, out_dir, f"redesign_{opt.system}", formats)


def plot_optimization(opt, out_dir: str | os.PathLike, reference: tuple[str, Sequence[float]] | None = None,
                      formats: Sequence[str] = ("png",)) -> list[Path]:
    """Every optimization figure: feasible region, Pareto front, verification, redesign."""
    return (plot_feasible_region(opt, out_dir, formats) + plot_pareto_front(opt, out_dir, formats)
            + plot_verification(opt, out_dir, formats) + plot_redesign(opt, out_dir, reference, formats))
