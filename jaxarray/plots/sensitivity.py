"""Figure of a sensitivity map: each smooth index's response surface over (K [N m/rad], θ_r [π rad]) with
arrows along its autodiff gradient (:func:`jaxarray.sensitivity.sensitivity_map`)."""

from __future__ import annotations

import math
import os
from collections.abc import Sequence
from pathlib import Path

import numpy as np

from ..indices import INDEX_LABELS, INDEX_NAMES, index_label
from ..sensitivity import SensitivityMap
from ._style import K_LABEL, THETA_LABEL, new_figure, save_file

__all__ = ["plot_sensitivity_map"]


def plot_sensitivity_map(smap: SensitivityMap, path: str | os.PathLike, names: Sequence[str] = INDEX_NAMES,
                         title: str | None = None) -> Path:
    """One panel per index: filled contours of the smooth index over K [N m/rad] x theta_r / pi, and
    unit arrows along its gradient (dI/dK, dI/dtheta_r) scaled by the grid span, i.e. the direction of
    steepest ascent in the normalized design box (the contour spacing shows the magnitude).
    Needs ``smap.wrt`` to start with ("stiffness", "residual_preload"). Writes ``path``; returns it."""
    if tuple(smap.wrt[:2]) != ("stiffness", "residual_preload"):
        raise ValueError(f"the map's wrt {smap.wrt} must start with ('stiffness', 'residual_preload')")
    k = np.asarray(smap.stiffness, float)
    th = np.asarray(smap.residual_preload, float) / math.pi
    kk, tt = np.meshgrid(k, th, indexing="ij")
    span_k = max(np.ptp(k), 1e-12)
    span_t = max(np.ptp(th), 1e-12)
    n = len(names)
    cols = min(3, n)
    rows = math.ceil(n / cols)
    fig = new_figure((4.6 * cols, 3.8 * rows), layout=None)
    axes = fig.subplots(rows, cols, squeeze=False)
    for ax, name in zip(axes.ravel(), names, strict=False):
        i = INDEX_NAMES.index(name)
        z = np.asarray(smap.values[..., i], float)
        g_k = np.asarray(smap.jacobian[..., i, 0], float)
        g_t = np.asarray(smap.jacobian[..., i, 1], float) * math.pi  # per unit of theta_r / pi
        if np.isfinite(z).sum() >= 4 and min(z.shape) >= 2:
            cs = ax.contourf(kk, tt, np.ma.masked_invalid(z), levels=12, cmap="viridis")
            fig.colorbar(cs, ax=ax, label=index_label(name))
        else:
            sc = ax.scatter(kk, tt, c=z, cmap="viridis")
            fig.colorbar(sc, ax=ax, label=index_label(name))
        u, v = g_k * span_k, g_t * span_t  # index change across the whole box along each axis
        with np.errstate(invalid="ignore", divide="ignore"):
            norm = np.hypot(u, v)
            u, v = np.where(norm > 0, u / norm, 0.0), np.where(norm > 0, v / norm, 0.0)
        ax.quiver(kk, tt, u * span_k, v * span_t, angles="xy", scale_units="xy", scale=1 / 0.2,
                  color="white", edgecolor="black", linewidth=0.5, width=0.012)
        ax.set_xlabel(K_LABEL)
        ax.set_ylabel(THETA_LABEL)
        ax.set_title(INDEX_LABELS[name])
    for ax in axes.ravel()[n:]:
        ax.axis("off")
    fig.suptitle(title or "smooth indices and their gradients (arrows: steepest ascent, box-normalized)")
    fig.tight_layout()
    return save_file(fig, path, dpi=120)
