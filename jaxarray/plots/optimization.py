"""Figures of a hierarchical optimization: the feasible region of the latch time [s] in the design box
(K [N m/rad], θ_r [π rad]), the NSGA-II Pareto front, the surrogates against simulation, the redesign.

``opt`` is a :class:`jaxarray.optimize.hierarchical.Optimization`: its ``final`` round (``region``,
``data``, ``front``, ``verification``, ``choices``), ``rounds``, ``choice``, ``settings`` (``objectives``,
``tolerance``), ``system`` and the design box ``lower``/``upper`` (K, θ_r/π).
"""

from __future__ import annotations

import math
import os
from collections.abc import Sequence
from pathlib import Path
from typing import Any

import numpy as np

from ..indices import index_label
from ._style import K_LABEL, THETA_LABEL, new_figure, save_formats

__all__ = ["plot_feasible_region", "plot_pareto_front", "plot_verification", "plot_redesign", "plot_optimization"]


def _latch_contours(ax, rd: Any) -> None:
    reg = rd.region
    kk, tt = np.meshgrid(reg.grid[0], reg.grid[1], indexing="ij")
    cs = ax.contour(kk, tt, reg.grid_latch_time, levels=list(reg.latch_range), colors="k", linewidths=1.2)
    ax.clabel(cs, fmt=lambda v: f"T_l = {v:g} s", fontsize=7)


def plot_feasible_region(opt: Any, out_dir: str | os.PathLike, formats: Sequence[str] = ("png",)) -> list[Path]:
    """Layer 1 (seed Figs 18, 19 analogs): the ASA samples in the design box coloured by their latch
    time [s] (feasible ones filled), the latch-range boundary of the surrogate, the training designs;
    and the probability density of the latch time over the feasible samples [1/s]."""
    rd = opt.final
    reg = rd.region
    fig = new_figure((10.5, 4.2))
    ax, hx = fig.subplots(1, 2, width_ratios=(1.3, 1))
    s = reg.samples
    ax.scatter(s[~reg.feasible, 0], s[~reg.feasible, 1], s=2, c="0.8", label="ASA sample, infeasible")
    sc = ax.scatter(s[reg.feasible, 0], s[reg.feasible, 1], s=2, c=reg.latch_time[reg.feasible], cmap="viridis",
                    label="ASA sample, feasible")
    fig.colorbar(sc, ax=ax, label="surrogate latch time [s]")
    _latch_contours(ax, rd)
    ax.plot(rd.data.x[:, 0], rd.data.x[:, 1], "k+", ms=6, label="simulated design")
    ax.plot(*opt.choice.x, "r*", ms=12, label="optimum")
    ax.set_xlabel(K_LABEL)
    ax.set_ylabel(THETA_LABEL)
    ax.set_title(f"feasible region, {opt.system} system")
    ax.legend(fontsize=7, loc="upper right", markerscale=2)
    lo, hi = reg.latch_range
    hx.hist(reg.latch_time[reg.feasible], bins=40, range=(lo, hi), density=True, color="tab:blue", alpha=0.8)
    hx.set_xlabel("latch time T_l [s]")
    hx.set_ylabel("probability density [1/s]")
    hx.set_title(f"latch time in the feasible region ({int(reg.feasible.sum())} samples)")
    return save_formats(fig, out_dir, f"feasible_region_{opt.system}", formats)


def plot_pareto_front(opt: Any, out_dir: str | os.PathLike, formats: Sequence[str] = ("png",)) -> list[Path]:
    """Layer 2: the Pareto front in each pair of objectives (surrogate values) with the re-simulated
    values of the verified designs, and the Pareto designs in the design box; the optimum starred."""
    rd = opt.final
    names = list(opt.settings.objectives)
    pairs = [(a, b) for i, a in enumerate(names) for b in names[i + 1:]]
    n = len(pairs) + 1
    ncol = min(n, 2)
    nrow = math.ceil(n / ncol)
    fig = new_figure((5.0 * ncol, 3.9 * nrow))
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
        ax.set_xlabel(index_label(a))
        ax.set_ylabel(index_label(b))
    ax = axes[len(pairs)]
    ax.plot(rd.front.x[:, 0], rd.front.x[:, 1], "o", ms=4, color="tab:blue", label="Pareto design")
    if v is not None:
        ax.plot(v.x[:, 0], v.x[:, 1], "x", color="tab:red", label="verified design")
    ax.plot(*c.x, "*", ms=12, color="gold", mec="k", label="optimum")
    _latch_contours(ax, rd)
    ax.set_xlim(opt.lower[0], opt.upper[0])
    ax.set_ylim(opt.lower[1], opt.upper[1])
    ax.set_xlabel(K_LABEL)
    ax.set_ylabel(THETA_LABEL)
    ax.legend(fontsize=7)
    axes[0].legend(fontsize=7)
    for extra in axes[n:]:
        extra.set_visible(False)
    fig.suptitle(f"NSGA-II Pareto front, {opt.system} system ({len(rd.front.x)} distinct designs)")
    return save_formats(fig, out_dir, f"pareto_front_{opt.system}", formats)


def plot_verification(opt: Any, out_dir: str | os.PathLike, formats: Sequence[str] = ("png",)) -> list[Path]:
    """Surrogate vs full simulation at the verified designs of every round (one panel per checked
    index, the diagonal is perfect agreement; shaded band: the acceptance tolerance)."""
    rounds = [r for r in opt.rounds if r.verification is not None]
    if not rounds:
        return []
    names = list(rounds[-1].verification.checked)
    fig = new_figure((3.8 * len(names), 3.6))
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
        ax.set_xlabel(f"simulation: {index_label(name)}")
        ax.set_ylabel("surrogate")
    axes[0].legend(fontsize=7)
    fig.suptitle(f"verification of the surrogates, {opt.system} system")
    return save_formats(fig, out_dir, f"verification_{opt.system}", formats)


def plot_redesign(opt: Any, out_dir: str | os.PathLike, reference: tuple[str, Sequence[float]] | None = None,
                  formats: Sequence[str] = ("png",)) -> list[Path]:
    """The weighted choice for each T_s weight factor in the design box (seed Table 4 as a figure),
    with ``reference`` = (label, x) another system's optimum, e.g. ("flexible optimum", (K, θ_r/π))."""
    rd = opt.final
    fig = new_figure((5.6, 4.4))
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
    _latch_contours(ax, rd)
    ax.set_xlim(opt.lower[0], opt.upper[0])
    ax.set_ylim(opt.lower[1], opt.upper[1])
    ax.set_xlabel(K_LABEL)
    ax.set_ylabel(THETA_LABEL)
    ax.set_title(f"redesign of the {opt.system} system: raising the T_s weight")
    ax.legend(fontsize=7)
    return save_formats(fig, out_dir, f"redesign_{opt.system}", formats)


def plot_optimization(opt: Any, out_dir: str | os.PathLike, reference: tuple[str, Sequence[float]] | None = None,
                      formats: Sequence[str] = ("png",)) -> list[Path]:
    """Every optimization figure: feasible region, Pareto front, verification, redesign."""
    return (plot_feasible_region(opt, out_dir, formats) + plot_pareto_front(opt, out_dir, formats)
            + plot_verification(opt, out_dir, formats) + plot_redesign(opt, out_dir, reference, formats))
