"""Figures of a robust design study over the design box (K [N m/rad], θ_r [π rad]):

- :func:`design_space_figure`: surrogates of P(T_l in range) and of each robust objective over
  (K, theta_r), the chance-constraint boundary, the nominal latch-range boundary and both optima;
- :func:`distributions_figure`: every index at both optima over the fresh samples (box plots, the
  nominal-parameter value marked);
- :func:`convergence_figure`: mean and std at both optima against the number of samples;
- :func:`sensitivity_figure`: first-order Sobol indices [-] of the uncertain parameters at both optima.

``study`` is a :class:`jaxarray.uncertainty.RobustStudy`: ``settings`` (``stiffness_range``,
``preload_range_pi``, ``latch_range``, ``p_min``, ``objectives``, ``label``, ``n_fresh``), ``surrogates``
(name -> callable of x = (K, θ_r/π)), ``grid.x``, ``robust`` and ``nominal`` optima (``.x``), ``fresh``
(``values``, ``nominal``), ``convergence``, ``sensitivity``, ``spec.names`` and ``config``.
"""

from __future__ import annotations

import math
import os
from pathlib import Path
from typing import TYPE_CHECKING, Any

import jax
import jax.numpy as jnp
import numpy as np

from ..indices import INDEX_LABELS, INDEX_TEX, INDEX_UNITS, UNIT_TEXT, index_label
from ._style import K_LABEL, THETA_LABEL, new_figure, save_formats

if TYPE_CHECKING:
    from matplotlib.figure import Figure

__all__ = ["design_space_figure", "distributions_figure", "convergence_figure", "sensitivity_figure",
           "save_robust_figures"]


def _named(name: str, what: str) -> str:
    """``"latch time $T_l$: <what> [s]"``: the index with its symbol, ``what`` and its unit."""
    unit = INDEX_UNITS[name]
    return f"{INDEX_LABELS[name]} {INDEX_TEX[name]}: {what} [{UNIT_TEXT.get(unit, unit)}]"


def _mark_optima(ax, study: Any) -> None:
    ax.plot(*study.robust.x, marker="*", ms=14, color="crimson", mec="k", ls="none", label="robust optimum")
    ax.plot(*study.nominal.x, marker="o", ms=9, color="gold", mec="k", ls="none", label="nominal optimum")


def design_space_figure(study: Any, n: int = 81) -> Figure:
    """Surrogates over the design box: P(T_l in range) and each robust objective (filled contours), the
    line P = p_min (dashed), the nominal latch-range boundary (dotted), grid designs and both optima."""
    s = study.settings
    k = np.linspace(s.stiffness_range[0], s.stiffness_range[1], n)
    t = np.linspace(s.preload_range_pi[0], s.preload_range_pi[1], n)
    kk, tt = np.meshgrid(k, t, indexing="ij")
    xs = jnp.asarray(np.stack([kk.ravel(), tt.ravel()], axis=1))

    def ev(sur: Any) -> np.ndarray:
        return np.asarray(jax.vmap(sur)(xs)).reshape(kk.shape)

    p = np.clip(ev(study.surrogates["p_latch"]), 0.0, 1.0)
    latch = ev(study.surrogates["nominal_latch_time"])
    panels = [("p_latch", p, f"P({s.latch_range[0]:g} s ≤ $T_l$ ≤ {s.latch_range[1]:g} s)")]
    panels += [(name, ev(study.surrogates[f"robust_{name}"]), _named(name, s.label)) for name in s.objectives]
    cols = min(len(panels), 2)
    rows = math.ceil(len(panels) / cols)
    fig = new_figure((5.2 * cols, 4.0 * rows))
    axes = fig.subplots(rows, cols, squeeze=False).ravel()
    for ax, (_, z, title) in zip(axes, panels, strict=False):
        cs = ax.contourf(kk, tt, z, levels=20, cmap="viridis")
        fig.colorbar(cs, ax=ax)
        if np.nanmin(p) < s.p_min < np.nanmax(p):
            ax.contour(kk, tt, p, levels=[s.p_min], colors="w", linestyles="--", linewidths=1.5)
        for level in s.latch_range:
            if np.nanmin(latch) < level < np.nanmax(latch):
                ax.contour(kk, tt, latch, levels=[level], colors="orange", linestyles=":", linewidths=1.5)
        ax.plot(study.grid.x[:, 0], study.grid.x[:, 1], "k+", ms=6, label="grid designs")
        _mark_optima(ax, study)
        ax.set_xlabel(K_LABEL)
        ax.set_ylabel(THETA_LABEL)
        ax.set_title(title, fontsize=10)
    for ax in axes[len(panels):]:
        ax.set_visible(False)
    axes[0].legend(loc="best", fontsize=7)
    fig.suptitle(f"{study.config.system}: surrogates (white dashed: P = {s.p_min:g}; orange dotted: nominal "
                 f"$T_l$ = {s.latch_range[0]:g}, {s.latch_range[1]:g} s)", fontsize=10)
    return fig


def distributions_figure(study: Any) -> Figure:
    """Each index at the robust and the nominal optimum over the fresh samples (box plots with the samples
    as dots); the nominal-parameter value as a diamond."""
    names = list(dict.fromkeys(("latch_time",) + tuple(study.settings.objectives)))
    fig = new_figure((3.2 * len(names), 3.6))
    axes = fig.subplots(1, len(names), squeeze=False).ravel()
    for ax, name in zip(axes, names, strict=True):
        v = study.fresh.values[name]
        data = [v[i][np.isfinite(v[i])] for i in range(2)]
        ax.boxplot(data, tick_labels=["robust", "nominal"], widths=0.5)
        for i, d in enumerate(data):
            jitter = np.linspace(-0.12, 0.12, len(d)) if len(d) > 1 else np.zeros(len(d))
            ax.plot(i + 1 + jitter, d, ".", color="gray", alpha=0.6)
            ax.plot(i + 1, study.fresh.nominal[name][i], "D", color="crimson", ms=6,
                    label="nominal parameters" if i == 0 else None)
        if name == "latch_time":
            for level in study.settings.latch_range:
                ax.axhline(level, color="orange", ls=":", lw=1)
        ax.set_ylabel(index_label(name, symbol=True))
        ax.set_xlabel("optimum")
    axes[0].legend(fontsize=7, loc="best")
    fig.suptitle(f"{study.config.system}: indices over {study.settings.n_fresh} fresh samples of the "
                 "uncertain parameters", fontsize=10)
    return fig


def convergence_figure(study: Any) -> Figure:
    """Mean and standard deviation of each objective at both optima against the number of samples
    (nested Sobol prefixes of the fresh samples)."""
    names = study.settings.objectives
    fig = new_figure((3.4 * len(names), 5.6))
    axes = fig.subplots(2, len(names), squeeze=False)
    for j, name in enumerate(names):
        for kind, style in (("robust", "-o"), ("nominal", "--s")):
            rows = study.convergence[kind]
            n = [r["n_samples"] for r in rows]
            axes[0, j].plot(n, [r[f"{name}_mean"] for r in rows], style, label=f"{kind} optimum")
            axes[1, j].plot(n, [r[f"{name}_std"] for r in rows], style, label=f"{kind} optimum")
        for i, stat in enumerate(("mean", "std")):
            ax = axes[i, j]
            ax.set_xscale("log", base=2)
            ax.set_xlabel("number of samples n")
            ax.set_ylabel(f"{stat} of {index_label(name, symbol=True)}", fontsize=8)
    axes[0, 0].legend(fontsize=7)
    fig.suptitle(f"{study.config.system}: convergence of the statistics", fontsize=10)
    return fig


def sensitivity_figure(study: Any) -> Figure:
    """First-order Sobol indices of every uncertain parameter, per index, at both optima (bars)."""
    names = list(study.sensitivity["robust"])
    params = list(study.spec.names)
    fig = new_figure((max(6.0, 1.6 * len(names) + 2), 4.0))
    axes = fig.subplots(1, 2, sharey=True)
    width = 0.8 / len(params)
    for ax, kind in zip(axes, ("robust", "nominal"), strict=True):
        for j, p in enumerate(params):
            vals = [study.sensitivity[kind][k][j] for k in names]
            ax.bar(np.arange(len(names)) + (j - (len(params) - 1) / 2) * width, np.nan_to_num(vals), width,
                   label=p)
        ax.set_xticks(np.arange(len(names)), [INDEX_LABELS[k] for k in names], rotation=30, ha="right",
                      fontsize=8)
        ax.set_title(f"{kind} optimum", fontsize=10)
        ax.axhline(0, color="k", lw=0.5)
        ax.set_xlabel("index")
    axes[0].set_ylabel("first-order Sobol index $S_i$ [-]")
    axes[1].legend(fontsize=7, loc="best")
    fig.suptitle(f"{study.config.system}: sensitivity to the uncertain parameters ({study.settings.n_fresh} "
                 "samples, given-data estimator)", fontsize=10)
    return fig


def save_robust_figures(study: Any, out_dir: str | os.PathLike, dpi: int = 120) -> dict[str, Path]:
    """Write the four figures as PNG files to ``out_dir``; returns ``"figure_<name>"`` -> path."""
    paths = {}
    for name, make in (("design_space", design_space_figure), ("distributions", distributions_figure),
                       ("convergence", convergence_figure), ("sensitivity", sensitivity_figure)):
        (paths[f"figure_{name}"],) = save_formats(make(study), out_dir, name, ("png",), dpi=dpi)
    return paths
