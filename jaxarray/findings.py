"""The seed's qualitative findings (MODEL.md §6): one numerical criterion per finding.

:func:`check` takes the 5 x 5 sweeps of both systems (``{"flexible": r, "rigid": r}``; findings 3 uses
the time series) and, for finding 8, both systems' optima; it returns whether the finding holds in our
model, the criterion in words and the numbers behind it. Used by ``jaxarray reproduce`` and
``experiments/findings.py``.
"""

from __future__ import annotations

import math

import numpy as np
from scipy.stats import spearmanr

from .design import ENSEMBLE_PERTURBATIONS, nan_median
from .results import SweepResult

__all__ = ["FINDINGS", "check", "check_optima", "spearman", "monotone_fraction", "driving_torque", "ccl_unsettled",
           "latch_and_later_peaks"]

SYSTEMS = ("flexible", "rigid")


def spearman(x: np.ndarray, y: np.ndarray) -> float:
    """Spearman rank correlation over the finite pairs, ties given their mean rank
    (``scipy.stats.spearmanr``); NaN if fewer than 3 pairs or a constant variable."""
    x, y = np.asarray(x, float), np.asarray(y, float)
    ok = np.isfinite(x) & np.isfinite(y)
    if ok.sum() < 3 or np.ptp(x[ok]) == 0 or np.ptp(y[ok]) == 0:
        return float("nan")
    return float(spearmanr(x[ok], y[ok]).statistic)


def monotone_fraction(grid: np.ndarray, decreasing: bool) -> float:
    """Fraction of adjacent grid pairs (along K and along theta_r) that move the stated way."""
    diffs = np.concatenate([np.diff(grid, axis=0).ravel(), np.diff(grid, axis=1).ravel()])
    diffs = diffs[np.isfinite(diffs)]
    if diffs.size == 0:
        return float("nan")
    return float(np.mean(diffs < 0 if decreasing else diffs > 0))


def driving_torque(r: SweepResult) -> np.ndarray:
    """Spring 1's torque at its lock angle, K * theta_r [N m] (what is left to drive the latch)."""
    return r.designs["stiffness"] * r.designs["residual_preload"]


def ccl_unsettled(r: SweepResult) -> np.ndarray:
    """RMS of the cable-loop torque about its final value over the impulse window after latching [N m]."""
    if r.series is None:
        return np.full(len(r), np.nan)
    t = r.series["t"]
    out = np.full(len(r), np.nan)
    window = float(np.asarray(r.params.impulse_window))
    for i, tl in enumerate(r.indices["latch_time"]):
        if np.isfinite(tl):
            sel = (t >= tl) & (t <= tl + window)
            c = r.series["ccl_torque"][i, sel, 0]
            out[i] = float(np.sqrt(np.mean((c - r.series["ccl_torque"][i, -1, 0]) ** 2)))
    return out


def latch_and_later_peaks(r: SweepResult, transient: float = 0.2) -> tuple[np.ndarray, np.ndarray]:
    """Per design, the peak contact force [N] within ``transient`` s of either hinge latching (the latch
    shocks) and after the last latch + ``transient`` (the post-latch vibration the seed's finding 3 blames)."""
    n = len(r)
    shock, later = np.full(n, np.nan), np.full(n, np.nan)
    if r.series is None or "contact_force_peak" not in r.series:
        return shock, later
    t = r.series["t"]
    peak = np.max(r.series["contact_force_peak"], axis=-1)
    for i in range(n):
        hinge = np.asarray(r.hinge_latch_time[i], float)
        if not np.all(np.isfinite(hinge)):
            continue
        near = np.any(np.abs(t[:, None] - hinge[None, :]) <= transient, axis=1)
        shock[i] = float(np.max(peak[i, near]))
        after = t > hinge.max() + transient
        later[i] = float(np.max(peak[i, after])) if after.any() else np.nan
    return shock, later


def check(finding: int, res: dict[str, SweepResult], optima: dict | None = None,
          fmax_median: np.ndarray | None = None) -> dict:
    """Criterion and numbers of finding 1-8 for sweeps ``res`` (by system) over one grid; finding 8 needs
    ``optima``: system -> {"x": (K [N m/rad], theta_r [pi rad]), "lower": ..., "upper": ...} (the design box).
    fmax_median: finding 3's chaos-robust F_max of the rigid grid designs, the median over an ensemble of
    runs with K perturbed by :data:`jaxarray.design.ENSEMBLE_PERTURBATIONS`
    (:func:`jaxarray.design.ensemble_median`); without it the single runs' F_max is used (and the numbers say so)."""
    if finding == 8:
        return check_optima(optima) | {"text": FINDINGS[8]}
    f, r = res.get("flexible"), res.get("rigid")
    if finding == 1:
        nums = {s: {"decreasing_pairs": monotone_fraction(res[s].grid("latch_time"), True),
                    "first_step_drop_s": float(np.nanmean(-np.diff(res[s].grid("latch_time"), axis=1)[:, 0])),
                    "last_step_drop_s": float(np.nanmean(-np.diff(res[s].grid("latch_time"), axis=1)[:, -1]))}
                for s in SYSTEMS}
        holds = all(nums[s]["decreasing_pairs"] == 1.0 and nums[s]["last_step_drop_s"] < nums[s]["first_step_drop_s"]
                    for s in SYSTEMS)
        rule = "latch time decreases between every pair of neighbouring designs (in K and in theta_r), " \
               "and its drop along theta_r shrinks (flattens) from the first to the last step, both systems"
    elif finding == 2:
        ts = r.indices["stabilization_time"]
        nums = {"spearman_K": spearman(r.designs["stiffness"], ts),
                "spearman_theta_r": spearman(r.designs["residual_preload"], ts),
                "decreasing_pairs": monotone_fraction(r.grid("stabilization_time"), True)}
        holds = nums["spearman_K"] < 0 and nums["spearman_theta_r"] < 0
        rule = "rigid T_s has negative rank correlation with both K and theta_r"
    elif finding == 3:
        robust = fmax_median is not None
        fm = np.asarray(fmax_median, float) if robust else r.indices["max_contact_force"]
        i = int(np.nanargmax(fm))
        k, tr = float(r.designs["stiffness"][i]), float(r.designs["residual_preload"][i] / math.pi)
        ccl = ccl_unsettled(r)
        nums = {"statistic": f"median over {len(ENSEMBLE_PERTURBATIONS)} perturbed runs" if robust else "single run",
                "spearman_torque": spearman(driving_torque(r), fm), "worst_K": k, "worst_theta_r_pi": tr,
                "worst_F_max_N": float(fm[i]), "median_F_max_N": float(nan_median(fm)),
                "ccl_rms_at_worst_Nm": float(ccl[i]), "ccl_rms_median_Nm": float(nan_median(ccl))}
        shock, later = latch_and_later_peaks(r)
        nums.update(latch_shock_median_N=float(nan_median(shock)),
                    post_latch_peak_median_N=float(nan_median(later)),
                    post_latch_above_shock=int(np.sum(later > shock)),
                    spearman_torque_post_latch_peak=spearman(driving_torque(r), later))
        in_region = 0.1 <= k <= 0.25 + 1e-9 and 0.5 <= tr <= 1.0 + 1e-9
        tied = np.isfinite(ccl[i]) and ccl[i] >= 2 * nan_median(ccl)
        holds = abs(nums["spearman_torque"]) < 0.9 and in_region and bool(tied)
        nums.update(non_monotone=abs(nums["spearman_torque"]) < 0.9, worst_in_region=in_region, ccl_tied=bool(tied))
        rule = "rigid F_max (median over perturbed runs per design) is not monotone in K theta_r (|Spearman| < 0.9), " \
               "its maximum lies in K in [0.1, 0.25], theta_r in [0.5, 1] pi, and there the CCL torque RMS after " \
               "latching is >= 2x the median"
    elif finding == 4:
        nums = {s: {"spearman_torque": spearman(driving_torque(res[s]), res[s].indices["max_lock_torque"]),
                    "increasing_pairs": monotone_fraction(res[s].grid("max_lock_torque"), False)} for s in SYSTEMS}
        holds = all(nums[s]["increasing_pairs"] == 1.0 for s in SYSTEMS)
        rule = "max lock torque increases between every pair of neighbouring designs, both systems"
    elif finding == 5:
        d = f.indices["latch_time"] - r.indices["latch_time"]
        nums = {"fraction_flexible_earlier": float(np.mean(d[np.isfinite(d)] < 0)),
                "median_difference_s": float(nan_median(d))}
        holds = nums["fraction_flexible_earlier"] == 1.0
        rule = "T_l(flexible) < T_l(rigid) for every design"
    elif finding == 6:
        with np.errstate(divide="ignore", invalid="ignore"):
            q = f.indices["stabilization_time"] / r.indices["stabilization_time"]
        q = q[np.isfinite(q)]
        nums = {"median_ratio": float(np.median(q)) if q.size else float("nan"),
                "min_ratio": float(np.min(q)) if q.size else float("nan"),
                "flexible_median_s": float(nan_median(f.indices["stabilization_time"])),
                "rigid_median_s": float(nan_median(r.indices["stabilization_time"]))}
        holds = bool(q.size) and nums["median_ratio"] >= 3.0
        rule = "median T_s(flexible) / T_s(rigid) >= 3"
    elif finding == 7:
        q = f.indices["impulse_sum"] / r.indices["impulse_sum"]
        q = q[np.isfinite(q)]
        nums = {"median_ratio": float(np.median(q)) if q.size else float("nan"),
                "range": [float(np.min(q)), float(np.max(q))] if q.size else None,
                "flexible_median_Ns": float(nan_median(f.indices["impulse_sum"])),
                "rigid_median_Ns": float(nan_median(r.indices["impulse_sum"]))}
        holds = bool(q.size) and nums["median_ratio"] >= 5.0
        rule = "median impulse sum ratio flexible / rigid >= 5 ('about an order of magnitude')"
    else:
        raise ValueError(f"finding must be 1-8, got {finding!r}")
    return {"finding": finding, "holds": bool(holds), "criterion": rule, "numbers": nums, "text": FINDINGS[finding]}


#: Relative shift (of the design box) below which two optima count as the same in finding 8.
SAME_OPTIMUM = 0.02


def check_optima(optima: dict | None) -> dict:
    """Finding 8: the flexible optimum has a larger residual preload and a smaller stiffness than the rigid
    one, each by more than :data:`SAME_OPTIMUM` of the box. ``optima``: system -> {"x", "lower", "upper"}."""
    if not optima or any(s not in optima for s in SYSTEMS):
        raise ValueError("finding 8 needs the optima of both systems")
    f, r = (np.asarray(optima[s]["x"], float) for s in SYSTEMS)
    span = np.asarray(optima["flexible"]["upper"], float) - np.asarray(optima["flexible"]["lower"], float)
    dk, dt = (f - r) / span
    nums = {"flexible_K": float(f[0]), "flexible_theta_r_pi": float(f[1]), "rigid_K": float(r[0]),
            "rigid_theta_r_pi": float(r[1]), "K_shift_of_box": float(dk), "theta_r_shift_of_box": float(dt),
            "distance_of_box": float(math.hypot(dk, dt))}
    holds = dt > SAME_OPTIMUM and dk < -SAME_OPTIMUM
    rule = (f"theta_r(flexible optimum) - theta_r(rigid optimum) > {SAME_OPTIMUM:g} and K(flexible) - K(rigid) < "
            f"-{SAME_OPTIMUM:g}, both as fractions of the design box")
    return {"finding": 8, "holds": bool(holds), "criterion": rule, "numbers": nums}


FINDINGS = {
    1: "Latch time falls monotonically as K and theta_r grow, flattening at large values (both systems).",
    2: "Stabilization time falls as K and theta_r grow (rigid system).",
    3: "F_max is not monotone in the driving torque; the rigid system's worst F_max sits at small K, "
       "theta_r in [0.5, 1] pi, tied to a CCL torque that fails to settle.",
    4: "Maximum lock torque rises monotonically with driving torque.",
    5: "The flexible system latches earlier than the rigid one with the same spring.",
    6: "The flexible system's stabilization time is much longer than the rigid one's.",
    7: "The flexible system's impulse sum is about an order of magnitude above the rigid one's.",
    8: "Optima differ: the flexible system favours larger preload and smaller stiffness.",
}
