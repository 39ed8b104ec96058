"""Figures of the seed's study drawn from the time series of grid sweeps of both systems (seed Figs 8, 9,
12, 13, 15 analogs): hinge angles [π rad], joint contact forces [N], lock and CCL torques [N·m] vs time [s].

Every function takes ``results``: system name ("rigid", "flexible") -> :class:`~jaxarray.results.SweepResult`
with time series (``series=True``), and writes one figure.
"""

from __future__ import annotations

import math
import os
from collections.abc import Sequence
from pathlib import Path

import numpy as np

from ..formatting import pi_text
from ..results import SweepResult
from ._style import LINESTYLES, TIME_LABEL, nearest_stiffness, new_figure, save_formats, sweep_series

__all__ = ["nearest_design", "plot_deployment_angles", "plot_contact_forces", "plot_preload_series"]

_STYLE = {"rigid": "--", "flexible": "-"}
_QUANTITY = {  # series name -> (axis label, title, what the last axis counts)
    "contact_force_peak": ("contact force peak [N]", "normal contact force (peak per output interval)", "joint"),
    "lock_torque": ("lock torque [N·m]", "latch (lock) torque", "hinge"),
    "ccl_torque": ("CCL torque [N·m]", "closed cable loop torque", "loop"),
}


def nearest_design(r: SweepResult, stiffness: float, residual_preload: float) -> int:
    """Row of the sweep design nearest (K [N m/rad], theta_r [rad]) in the box normalized to [0, 1]^2."""
    k = np.asarray(r.designs["stiffness"], float)
    t = np.asarray(r.designs["residual_preload"], float)
    sk, st = max(np.ptp(k), 1e-12), max(np.ptp(t), 1e-12)
    return int(np.argmin(((k - stiffness) / sk) ** 2 + ((t - residual_preload) / st) ** 2))


def _design_text(r: SweepResult, i: int) -> str:
    return (f"K = {float(r.designs['stiffness'][i]):g} N·m/rad, "
            f"θ_r = {pi_text(float(r.designs['residual_preload'][i]) / math.pi)}")


def plot_deployment_angles(results: dict[str, SweepResult], design: tuple[float, float], out_dir: str | os.PathLike,
                           stem: str = "fig08_deployment_angles", formats: Sequence[str] = ("png",)) -> list[Path]:
    """Seed Fig. 8 analog: hinge angles theta_i [π rad] vs time [s] of the design nearest ``design`` =
    (K [N m/rad], theta_r [rad]), one line style per system, the lock angles dotted, latch times marked."""
    fig = new_figure((8.5, 5.0))
    ax = fig.subplots()
    for system, r in results.items():
        s = sweep_series(r)
        i = nearest_design(r, *design)
        t = np.asarray(s["t"], float)
        theta = np.asarray(s["theta"], float)[i] / math.pi
        for h in range(theta.shape[-1]):
            ax.plot(t, theta[:, h], ls=_STYLE.get(system, "-"), color=f"C{h}", lw=1.4,
                    label=f"θ_{h + 1}, {system} system")
        for h, tl in enumerate(np.asarray(r.hinge_latch_time, float)[i]):
            if np.isfinite(tl):
                ax.axvline(tl, color=f"C{h}", ls=_STYLE.get(system, "-"), lw=0.7, alpha=0.6)
        lock = np.atleast_1d(np.asarray(r.params.lock_angle, float)) / math.pi
    for v in lock:
        ax.axhline(v, color="0.4", ls=":", lw=1.0)
    ax.set_xlabel(TIME_LABEL)
    ax.set_ylabel("hinge angle θ_i [π rad]")
    first = next(iter(results.values()))
    ax.set_title(f"deployment angles, {_design_text(first, nearest_design(first, *design))} "
                 "(vertical lines: latch engaged; dotted: lock angles)", fontsize=9)
    ax.grid(True, alpha=0.3)
    ax.legend(fontsize=8, loc="lower right")
    return save_formats(fig, out_dir, stem, formats)


def plot_contact_forces(results: dict[str, SweepResult], design: tuple[float, float], out_dir: str | os.PathLike,
                        stem: str = "fig09_contact_forces", formats: Sequence[str] = ("png",)) -> list[Path]:
    """Seed Fig. 9 analog: the normal contact force peak per output interval [N] at each joint vs time [s]
    for the design nearest ``design``, one panel per joint, one line style per system."""
    n_joints = max(np.asarray(sweep_series(r)["contact_force_peak"]).shape[-1] for r in results.values())
    fig = new_figure((8.5, 3.0 * n_joints + 0.8))
    axes = np.atleast_1d(fig.subplots(n_joints, 1, sharex=True))
    for system, r in results.items():
        s = sweep_series(r)
        i = nearest_design(r, *design)
        t = np.asarray(s["t"], float)
        f = np.asarray(s["contact_force_peak"], float)[i]
        for j, ax in enumerate(axes[: f.shape[-1]]):
            ax.plot(t, f[:, j], ls=_STYLE.get(system, "-"), lw=1.0, label=f"{system} system")
    for j, ax in enumerate(axes):
        ax.set_ylabel(f"F_{j + 1} [N]")
        ax.set_title(f"joint {j + 1}", fontsize=9)
        ax.grid(True, alpha=0.3)
        ax.legend(fontsize=8, loc="upper right")
    axes[-1].set_xlabel(TIME_LABEL)
    first = next(iter(results.values()))
    fig.suptitle(f"contact forces at the clearance joints, {_design_text(first, nearest_design(first, *design))}")
    return save_formats(fig, out_dir, stem, formats)


def plot_preload_series(results: dict[str, SweepResult], quantity: str, stiffness: Sequence[float],
                        out_dir: str | os.PathLike, stem: str, formats: Sequence[str] = ("png",)) -> list[Path]:
    """Seed Figs 12, 13, 15 analogs: ``quantity`` ("contact_force_peak", "lock_torque" or "ccl_torque") vs
    time [s] at each stiffness in ``stiffness`` (the sweep's nearest K; one row each), one colour per
    residual preload theta_r of the grid, one column per system; line styles number the joints/hinges."""
    from matplotlib import colormaps

    label, title, part = _QUANTITY[quantity]
    systems = list(results)
    ks: list[float] = []
    for req in stiffness:
        k = nearest_stiffness(results[systems[0]], req)
        if k not in ks:
            ks.append(k)
    fig = new_figure((5.2 * len(systems), 3.4 * len(ks) + 0.9))
    axes = np.asarray(fig.subplots(len(ks), len(systems), sharex=True, squeeze=False))
    for c, system in enumerate(systems):
        r = results[system]
        s = sweep_series(r)
        t = np.asarray(s["t"], float)
        y = np.asarray(s[quantity], float)
        kd = np.asarray(r.designs["stiffness"], float)
        th = np.asarray(r.designs["residual_preload"], float)
        for row, k in enumerate(ks):
            ax = axes[row, c]
            idx = np.flatnonzero(np.isclose(kd, k, rtol=1e-9, atol=0.0))
            idx = idx[np.argsort(th[idx])]
            colours = colormaps["viridis"](np.linspace(0.0, 0.9, len(idx)))
            for col, i in zip(colours, idx, strict=True):
                for m in range(y.shape[-1]):
                    ax.plot(t, y[i, :, m], color=col, lw=0.9, ls=LINESTYLES[m % 4],
                            label=f"θ_r = {pi_text(th[i] / math.pi)}" if m == 0 else None)
            ax.set_title(f"{system} system, K = {k:g} N·m/rad", fontsize=9)
            ax.set_ylabel(label)
            ax.grid(True, alpha=0.3)
            if row == 0 and c == 0:
                key = f"solid: {part} 1, dashed: {part} 2" if y.shape[-1] > 1 else None
                ax.legend(fontsize=7, loc="upper right", title=key, title_fontsize=7)
        axes[-1, c].set_xlabel(TIME_LABEL)
    fig.suptitle(f"{title} for different residual preloads")
    return save_formats(fig, out_dir, stem, formats)
