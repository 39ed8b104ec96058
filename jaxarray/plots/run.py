"""The figure of one run: hinge and chord angles [π rad], hub angle [rad, mrad or µrad], joint contact
forces [N] and latch torques [N·m] against time [s], with the latch and failure times marked."""

from __future__ import annotations

import math
import os
from collections.abc import Sequence
from pathlib import Path

import numpy as np

from ..simulate import Result
from ._style import TIME_LABEL, new_figure, save_file

__all__ = ["plot_run"]

_COLOURS = ("tab:blue", "tab:orange", "tab:purple", "tab:brown")
_LATCH_COLOURS = ("tab:green", "tab:olive", "tab:cyan", "tab:pink")


def _latch_lines(axes: Sequence, latch_time: np.ndarray, failure_time: float) -> None:
    for i, tl in enumerate(latch_time):
        if np.isfinite(tl):
            for k, ax in enumerate(axes):
                ax.axvline(tl, color=_LATCH_COLOURS[i % len(_LATCH_COLOURS)], ls="--", lw=1.0,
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

    fig = new_figure((9.0, 11.0))
    ax_ang, ax_hub, ax_f, ax_lk = fig.subplots(4, 1, sharex=True)

    for i in range(theta.shape[1]):
        c = _COLOURS[i % len(_COLOURS)]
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
        c = _COLOURS[k % len(_COLOURS)]
        ax_f.fill_between(t, 0.0, force_peak[:, k], step="pre", color=c, alpha=0.25, lw=0,
                          label=f"joint {k + 1} peak per interval")
        ax_f.plot(t, force[:, k], color=c, lw=0.8, label=f"joint {k + 1} sampled")
    ax_f.set_ylabel("joint force [N]")
    ax_f.set_title("normal contact force at each joint (reaction force for ideal joints)")

    for i in range(lock.shape[1]):
        c = _COLOURS[i % len(_COLOURS)]
        ax_lk.plot(t, lock_peak[:, i], color=c, lw=0.6, ls="--", alpha=0.7,
                   label=f"|T_L{i + 1}| peak per interval")
        ax_lk.plot(t, lock[:, i], color=c, lw=1.2, label=f"latch torque T_L{i + 1}")
    ax_lk.set_ylabel("lock torque [N·m]")
    ax_lk.set_xlabel(TIME_LABEL)
    ax_lk.set_title("latch (lock) torques")

    axes = (ax_ang, ax_hub, ax_f, ax_lk)
    _latch_lines(axes, latch, failure)
    for ax in axes:
        ax.grid(True, alpha=0.3)
        ax.legend(loc="best", fontsize="small", ncols=2)
    ax_lk.set_xlim(t[0], t[-1])
    fig.suptitle(title if title is not None else "jaxarray deployment")
    return save_file(fig, path, dpi=110)
