"""Probe study of the assumed post-latch values (issue 8): which findings hold under which values.

Each *setting* is a set of Params overrides (any assumed field; over MODEL.md §2's values, the
``model`` preset, unless ``--params`` says otherwise) plus the cable-loop form; all the
settings of one form run as one vmapped batch over the (K, theta_r) grid, and every stabilization-time
definition (``Config.settle_angle`` x ``settle_measure``) is evaluated on the same runs. For each
setting the script prints and stores (``--out``, JSON) the criteria of findings 2, 3 and 7 (tie-corrected
Spearman correlations, the worst F_max's design, the CCL RMS ratio, the impulse ratio when both
systems run). Usage::

    python experiments/probe_post_latch.py --system rigid --grid 5x5 --t-end 8 \\
        --setting base: --setting hc:latch_free_play=0.03,latch_damping_depth=0.01 --out probe.json
"""

from __future__ import annotations

import argparse
import dataclasses
import json
import math
import time

import jax
import jax.numpy as jnp
import numpy as np
from scipy.stats import spearmanr

import jaxarray as ja
from jaxarray.indices import compute_indices
from jaxarray.params_file import load_params
from jaxarray.simulate import simulate_unchecked

WINDOWS = (0.5, 1.0, 2.0, 3.5)
SETTLE = (("chord", "lock"), ("hinge", "lock"), ("absolute", "lock"), ("chord", "final"), ("chord", "window"))


def parse_setting(text: str) -> tuple[str, dict[str, float], str]:
    """``NAME:field=value,field=value[,ccl=cables]`` -> (name, overrides, cable-loop form)."""
    name, _, rest = text.partition(":")
    over, ccl = {}, "linear"
    for item in filter(None, rest.split(",")):
        key, _, value = item.partition("=")
        if key == "ccl":
            ccl = value
        else:
            over[key] = float(value)
    return name, over, ccl


def _kernel(config: ja.Config, fields: tuple[str, ...]):
    axes = ja.Params(**{f.name: (0 if f.name in fields else None) for f in dataclasses.fields(ja.Params)})

    def one(p: ja.Params, k, tr):
        r = simulate_unchecked(p, ja.Design(k, tr), config)
        out = {}
        for angle, measure in SETTLE:
            ind = compute_indices(r, p, config.replace(settle_angle=angle, settle_measure=measure))
            out[f"T_s[{angle},{measure}]"] = ind.stabilization_time
        ind = compute_indices(r, p, config)
        out.update(latch_time=ind.latch_time, max_contact_force=ind.max_contact_force,
                   impulse_sum=ind.impulse_sum, max_lock_torque=ind.max_lock_torque, failed=r.failed,
                   hinge_latch=r.latch_time)
        t = r.t
        sel = (t >= ind.latch_time) & (t <= ind.latch_time + p.impulse_window)
        c = r.ccl_torque[:, 0]
        out["ccl_rms"] = jnp.sqrt(jnp.sum(jnp.where(sel, (c - c[-1]) ** 2, 0.0)) / jnp.maximum(jnp.sum(sel), 1))
        for w in WINDOWS:
            end = jnp.minimum(ind.latch_time + w, t[-1])
            ends = jnp.stack([jnp.interp(x, t, jnp.sum(r.impulse, axis=-1)) for x in (ind.latch_time, end)])
            out[f"impulse[{w:g}]"] = jnp.where(ind.latch_time + w <= t[-1] + 1e-12, ends[1] - ends[0], jnp.nan)
        # When the largest force happens, relative to the latch time.
        peak = jnp.max(r.contact_force_peak, axis=-1)
        out["t_fmax_after_latch"] = t[jnp.argmax(peak)] - ind.latch_time
        return out

    return jax.jit(jax.vmap(one, in_axes=(axes, 0, 0)))


def run(system: str, settings: list[tuple[str, dict, str]], grid: tuple[int, int], t_end: float,
        chunk: int = 50, base: ja.Params | None = None) -> dict[str, dict]:
    designs = ja.design_grid(shape=grid)
    n = len(designs.stiffness)
    results = {}
    for ccl in sorted({s[2] for s in settings}):
        group = [s for s in settings if s[2] == ccl]
        fields = tuple(sorted({k for s in group for k in s[1]})) or ("friction",)
        config = ja.Config(system=system, t_end=t_end, ccl=ccl)
        base = load_params("model")[0] if base is None else base
        values = {f: np.concatenate([np.full(n, s[1].get(f, getattr(base, f)), float) for s in group]) for f in fields}
        k = np.tile(np.asarray(designs.stiffness), len(group))
        tr = np.tile(np.asarray(designs.residual_preload), len(group))
        fn = _kernel(config, fields)
        parts = []
        start = time.perf_counter()
        for a in range(0, len(k), chunk):
            sl = slice(a, a + chunk)
            m = len(k[sl])
            def pad(x, m=m):
                return np.concatenate([x, np.repeat(x[-1:], chunk - m)]) if m < chunk else x
            p = base.replace(**{f: pad(v[sl]) for f, v in values.items()})
            out = jax.tree_util.tree_map(lambda x, m=m: np.asarray(x)[:m], fn(p, pad(k[sl]), pad(tr[sl])))
            parts.append(out)
        wall = time.perf_counter() - start
        merged = {key: np.concatenate([p[key] for p in parts]) for key in parts[0]}
        for j, (name, over, _) in enumerate(group):
            sel = slice(j * n, (j + 1) * n)
            results[name] = {"overrides": over, "ccl": ccl, "system": system, "wall_s": wall / len(group),
                             "K": np.asarray(designs.stiffness).tolist(),
                             "theta_r_pi": (np.asarray(designs.residual_preload) / math.pi).tolist(),
                             **{key: np.asarray(v[sel]).tolist() for key, v in merged.items()}}
    return results


def _rho(x, y) -> float:
    x, y = np.asarray(x, float), np.asarray(y, float)
    ok = np.isfinite(x) & np.isfinite(y)
    if ok.sum() < 3:
        return float("nan")
    return float(spearmanr(x[ok], y[ok]).statistic)


def summarize(res: dict) -> dict:
    k, tr = np.asarray(res["K"]), np.asarray(res["theta_r_pi"]) * math.pi
    fm = np.asarray(res["max_contact_force"], float)
    out = {"failed": int(np.sum(res["failed"])), "not_latched": int(np.sum(~np.isfinite(res["latch_time"])))}
    for angle, measure in SETTLE:
        ts = np.asarray(res[f"T_s[{angle},{measure}]"], float)
        out[f"T_s[{angle},{measure}]"] = {"rho_K": _rho(k, ts), "rho_theta": _rho(tr, ts),
                                          "unsettled": int(np.sum(~np.isfinite(ts))),
                                          "median": float(np.nanmedian(ts)) if np.isfinite(ts).any() else None}
    if np.isfinite(fm).any():
        i = int(np.nanargmax(fm))
        ccl = np.asarray(res["ccl_rms"], float)
        out["F3"] = {"rho_torque": _rho(k * tr, fm), "worst_K": float(k[i]), "worst_theta_r_pi": float(tr[i] / math.pi),
                     "worst_F": float(fm[i]), "median_F": float(np.nanmedian(fm)),
                     "ccl_ratio": float(ccl[i] / np.nanmedian(ccl)),
                     "t_after_latch": float(res["t_fmax_after_latch"][i])}
    out["impulse_median"] = float(np.nanmedian(res["impulse_sum"]))
    return out


def table(paths: list[str]) -> str:
    """A Markdown table of the stored probes: one row per setting."""
    rows = ["| setting | system | overrides | T_s ρ_K | T_s ρ_θr | T_s median [s] | unsettled "
            "| F_max worst at (K, θ_r/π) | F_max ρ(Kθ_r) | I_Σ median, 2 s [N s] | I_Σ median, 3.5 s [N s] |",
            "|" + "---|" * 11]
    for path in paths:
        with open(path) as f:
            data = json.load(f)
        for name, r in data.items():
            s = summarize(r)
            ts = s["T_s[chord,lock]"]
            f3 = s.get("F3", {})
            over = ", ".join(f"{k}={v:g}" for k, v in r["overrides"].items())
            over += ", ccl=cables" if r["ccl"] == "cables" else ""
            i35 = np.nanmedian(r["impulse[3.5]"]) if "impulse[3.5]" in r else float("nan")
            nan = float("nan")
            rows.append(f"| {name} | {r['system']} | {over or r.get('base', '(base)')} | {ts['rho_K']:+.2f} | "
                        f"{ts['rho_theta']:+.2f} | {ts['median']:.2f} | {ts['unsettled']} | "
                        f"({f3.get('worst_K', nan):.2g}, {f3.get('worst_theta_r_pi', nan):.2g}) | "
                        f"{f3.get('rho_torque', nan):+.2f} | {s['impulse_median']:.1f} | {i35:.1f} |")
    return "\n".join(rows) + "\n"


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--system", default="rigid", choices=("rigid", "flexible"))
    ap.add_argument("--grid", default="5x5")
    ap.add_argument("--t-end", type=float, default=8.0)
    ap.add_argument("--chunk", type=int, default=50)
    ap.add_argument("--setting", action="append")
    ap.add_argument("--params", default="model",
                    help="the values the overrides start from: a preset or TOML file (default: model, MODEL.md §2)")
    ap.add_argument("--out")
    ap.add_argument("--table", nargs="+", metavar="PROBE.json", help="print a Markdown table of stored probes")
    args = ap.parse_args()
    if args.table:
        print(table(args.table), end="")
        return
    if not args.setting:
        ap.error("--setting is required (or --table)")
    grid = tuple(int(x) for x in args.grid.split("x"))
    settings = [parse_setting(s) for s in args.setting]
    res = run(args.system, settings, grid, args.t_end, args.chunk, load_params(args.params)[0])
    for name, r in res.items():
        r["base"] = args.params
        r["summary"] = summarize(r)
        print(name, json.dumps(r["summary"], default=float))
    if args.out:
        with open(args.out, "w") as f:
            json.dump(res, f, default=float)


if __name__ == "__main__":
    main()
