"""The report of a robust design study (:class:`~jaxarray.uncertainty.RobustStudy`): the robust vs nominal
optimum comparison (Markdown + CSV), the nominal optimum's penalty across the tolerance band, the
statistics' convergence and the first-order Sobol indices at both optima (JSON + CSV), the grid
statistics, a JSON summary and the figures (:func:`jaxarray.plots.save_robust_figures`).
Values in each index's SI unit (:data:`jaxarray.indices.INDEX_UNITS`).
"""

from __future__ import annotations

import dataclasses
import json
import math
from pathlib import Path
from typing import Any

import numpy as np

from .._version import __version__
from ..formatting import fmt, signed_pct
from ..indices import INDEX_NAMES, INDEX_SYMBOLS, INDEX_UNITS
from ..results import jsonable, write_table, write_text
from .spec import Normal, Relative, Uniform

__all__ = ["comparison_rows", "comparison_markdown", "penalty", "study_summary", "sensitivity_ranking",
           "robust_report"]


def comparison_rows(study: Any) -> list[dict[str, Any]]:
    """One row per optimum (robust, nominal): design, nominal-parameter indices (simulated), mean, std and
    quantile over the fresh samples, the robust objective and P(T_l in range)."""
    s = study.settings
    rows = []
    qn = f"q{round(100 * s.q)}"
    for i, opt in enumerate((study.robust, study.nominal)):
        row: dict[str, Any] = {"optimum": opt.kind, "stiffness [N m/rad]": float(opt.x[0]),
                               "residual_preload [pi rad]": float(opt.x[1]),
                               "feasible_on_surrogate": bool(opt.feasible)}
        for k in dict.fromkeys(("latch_time",) + tuple(s.objectives)):
            u = INDEX_UNITS[k]
            row[f"{k}_nominal [{u}]"] = float(study.fresh.nominal[k][i])
            row[f"{k}_mean [{u}]"] = float(study.fresh_stats.mean[k][i])
            row[f"{k}_std [{u}]"] = float(study.fresh_stats.std[k][i])
            row[f"{k}_{qn} [{u}]"] = float(study.fresh_stats.quantile[k][i])
            if k in s.objectives:
                row[f"{k}_robust [{u}]"] = study.robust_objective(i, k)
        row["p_latch_in_range"] = float(study.fresh_stats.p_latch[i])
        rows.append(row)
    return rows


def penalty(study: Any) -> dict[str, dict[str, float]]:
    """How much worse the nominal optimum does across the tolerance band: per objective, the nominal
    optimum's re-simulated robust objective, mean, std and quantile over the robust optimum's (ratio - 1),
    and the difference of P(T_l in range) (robust - nominal)."""
    s = study.settings
    out: dict[str, dict[str, float]] = {}
    st = study.fresh_stats
    for k in s.objectives:
        r, n = study.robust_objective(0, k), study.robust_objective(1, k)
        with np.errstate(all="ignore"):
            out[k] = {"robust_objective": n / r - 1.0, "mean": st.mean[k][1] / st.mean[k][0] - 1.0,
                      "std": st.std[k][1] / st.std[k][0] - 1.0,
                      "quantile": st.quantile[k][1] / st.quantile[k][0] - 1.0}
        out[k] = {a: float(b) for a, b in out[k].items()}
    out["p_latch"] = {"robust_minus_nominal": float(st.p_latch[0] - st.p_latch[1])}
    return out


def comparison_markdown(study: Any) -> str:
    """The comparison table and the penalty of the nominal optimum, as Markdown."""
    s = study.settings
    spec = study.spec
    qn = f"q{round(100 * s.q)}"
    lines = [f"# Robust vs nominal optimum ({study.config.system}/{study.config.joints}, t_end = "
             f"{study.config.t_end:g} s)", "",
             f"Uncertain parameters ({spec.method}, {spec.n_samples} samples per grid design, seed {spec.seed}): "
             + ", ".join(f"{k} ~ {_describe(d)}" for k, d in spec.parameters.items()) + ".", "",
             f"Robust objectives: {s.label} of {', '.join(INDEX_SYMBOLS[k] for k in s.objectives)} over the samples; "
             f"chance constraint P({s.latch_range[0]:g} s <= T_l <= {s.latch_range[1]:g} s) >= {s.p_min:g} "
             f"(P model between grid designs: {s.chance}). "
             f"Nominal optimum: the same surrogates/NSGA-II/weighted choice (weights {s.weights}) on the "
             f"nominal-parameter indices with T_l in range. Grid {s.grid_shape[0]} x {s.grid_shape[1]} over "
             f"K in [{s.stiffness_range[0]:g}, {s.stiffness_range[1]:g}] N m/rad, theta_r in "
             f"[{s.preload_range_pi[0]:g}, {s.preload_range_pi[1]:g}] pi.", "",
             f"Both optima re-simulated with {s.n_fresh} fresh samples (seed {spec.seed + 1}):", "",
             "| quantity | robust optimum | nominal optimum | nominal / robust − 1 |", "|---|---|---|---|"]
    r, n = study.robust, study.nominal
    lines.append(f"| K [N m/rad] | {fmt(r.x[0])} | {fmt(n.x[0])} | |")
    lines.append(f"| θ_r [π rad] | {fmt(r.x[1])} | {fmt(n.x[1])} | |")
    st = study.fresh_stats
    for k in dict.fromkeys(("latch_time",) + tuple(s.objectives)):
        u = INDEX_UNITS[k]
        nom = study.fresh.nominal[k]
        lines.append(f"| {INDEX_SYMBOLS[k]} at nominal parameters [{u}] | {fmt(nom[0])} | {fmt(nom[1])} | "
                     f"{signed_pct(nom[1], nom[0])} |")
        for label, arr in (("mean", st.mean[k]), ("std", st.std[k]), (qn, st.quantile[k])):
            lines.append(f"| {INDEX_SYMBOLS[k]} {label} [{u}] | {fmt(arr[0])} | {fmt(arr[1])} | "
                         f"{signed_pct(arr[1], arr[0])} |")
        if k in s.objectives:
            a, b = study.robust_objective(0, k), study.robust_objective(1, k)
            lines.append(f"| **{INDEX_SYMBOLS[k]} {s.label}** [{u}] | **{fmt(a)}** | **{fmt(b)}** | "
                         f"**{signed_pct(b, a)}** |")
    lines.append(f"| P(T_l in range) | {st.p_latch[0]:.3f} | {st.p_latch[1]:.3f} | "
                 f"{st.p_latch[1] - st.p_latch[0]:+.3f} (difference) |")
    lines += ["", "Surrogate predictions at the optima (grid samples): robust optimum "
              + ", ".join(f"{k} {fmt(v)}" for k, v in r.predicted.items())
              + f" (feasible on the surrogate: {'yes' if r.feasible else 'no'}); nominal optimum "
              + ", ".join(f"{k} {fmt(v)}" for k, v in n.predicted.items())
              + f" (feasible: {'yes' if n.feasible else 'no'}).", ""]
    lines += ["## First-order Sobol indices at the optima (given-data correlation ratio, fresh samples)", "",
              "| optimum | index | " + " | ".join(spec.names) + " |", "|---|---|" + "---|" * len(spec.names)]
    for kind in ("robust", "nominal"):
        for k, v in study.sensitivity[kind].items():
            lines.append(f"| {kind} | {INDEX_SYMBOLS[k]} | " + " | ".join(fmt(float(x), 3) for x in v) + " |")
    lines += ["", "## Convergence of the statistics at the robust optimum (nested Sobol prefixes)", "",
              "| n | " + " | ".join(f"{INDEX_SYMBOLS[k]} mean | {INDEX_SYMBOLS[k]} std" for k in s.objectives)
              + " | P |",
              "|---|" + "---|---|" * len(s.objectives) + "---|"]
    for row in study.convergence["robust"]:
        cells = [str(row["n_samples"])]
        for k in s.objectives:
            cells += [fmt(row[f"{k}_mean"]) + _chg(row, f"{k}_mean"), fmt(row[f"{k}_std"]) + _chg(row, f"{k}_std")]
        cells.append(f"{row['p_latch']:.3f}")
        lines.append("| " + " | ".join(cells) + " |")
    lines += ["", "(in parentheses: relative change from the previous n)", ""]
    t = study.timings
    lines.append("Wall time: " + ", ".join(f"{k.removesuffix('_s').replace('_', ' ')} {v:.0f} s" for k, v in t.items())
                 + ".")
    return "\n".join(lines) + "\n"


def _chg(row: dict, key: str) -> str:
    c = row.get(f"change_{key}")
    return "" if c is None or not math.isfinite(c) else f" ({c:.1%})"


def _describe(d: Any) -> str:
    if isinstance(d, Uniform):
        return f"U({d.low:g}, {d.high:g})"
    if isinstance(d, Normal):
        t = f", truncated [{d.low:g}, {d.high:g}]" if d.truncated else ""
        return f"N({d.mean:g}, {d.std:g}{t})"
    if isinstance(d, Relative):
        return f"{d.kind} ±{100 * d.fraction:g} %" + ("" if d.center is None else f" of {d.center:g}")
    return repr(d)


def study_summary(study: Any) -> dict[str, Any]:
    """A JSON-ready record of the study (settings, spec, optima, re-evaluation, penalty, convergence,
    sensitivity, grid statistics, timings)."""
    s = study.settings
    grid_rows = []
    for i, x in enumerate(study.grid.x):
        grid_rows.append({"stiffness": float(x[0]), "residual_preload_pi": float(x[1]),
                          **{f"nominal_{k}": float(study.grid.nominal[k][i]) for k in INDEX_NAMES},
                          **study.grid_stats.row(i)})
    return jsonable({
        "kind": "jaxarray robust study", "version": __version__, "config": dataclasses.asdict(study.config),
        "settings": s.as_dict(), "uncertainty": study.spec.as_dict(), "robust_measure": s.label,
        "optima": {o.kind: {"x": o.x, "feasible_on_surrogate": o.feasible, "predicted": o.predicted,
                            "pareto_size": len(o.front_x)} for o in (study.robust, study.nominal)},
        "comparison": comparison_rows(study), "nominal_penalty": penalty(study),
        "convergence": study.convergence,
        "sensitivity": {kind: {k: dict(zip(study.spec.names, v.tolist(), strict=True)) for k, v in d.items()}
                        for kind, d in study.sensitivity.items()},
        "sensitivity_ranking": sensitivity_ranking(study),
        "grid": grid_rows, "timings": study.timings,
    })


def sensitivity_ranking(study: Any) -> dict[str, dict[str, list[str]]]:
    """Per optimum and index, the uncertain parameters by decreasing first-order index (NaN last)."""
    out: dict[str, dict[str, list[str]]] = {}
    for kind, d in study.sensitivity.items():
        out[kind] = {}
        for k, v in d.items():
            order = np.argsort(np.where(np.isfinite(v), -v, np.inf), kind="stable")
            out[kind][k] = [study.spec.names[j] for j in order]
    return out


def _table(rows: list[dict[str, Any]]) -> tuple[list[str], list[list[Any]]]:
    """Header (every key, in first-seen order) and cells of dict rows (missing keys as None)."""
    header = list(dict.fromkeys(k for r in rows for k in r))
    return header, [[r.get(h) for h in header] for r in rows]


def robust_report(study: Any, out_dir: str | Path, *, figures: bool = True) -> dict[str, Path]:
    """Write the study to ``out_dir``: ``comparison.md``/``.csv`` (robust vs nominal optimum),
    ``convergence.csv``/``.json``, ``sensitivity.csv``/``.json``, ``grid_statistics.csv``,
    ``summary.json`` and, with ``figures``, ``figures/*.png`` (:func:`jaxarray.plots.save_robust_figures`)."""
    out = Path(out_dir)
    out.mkdir(parents=True, exist_ok=True)
    summary = study_summary(study)
    conv = [{"optimum": kind, **row} for kind, rows in summary["convergence"].items() for row in rows]
    sens = [{"optimum": kind, "index": k, **v} for kind, d in summary["sensitivity"].items() for k, v in d.items()]
    sens_json = {"estimator": "first-order Sobol index, given-data correlation ratio over equal-count bins "
                              "(jaxarray.uncertainty.first_order_indices)",
                 "indices": summary["sensitivity"], "ranking": summary["sensitivity_ranking"]}
    paths = {
        "summary": write_text(out / "summary.json", json.dumps(summary, indent=1)),
        "comparison_md": write_text(out / "comparison.md", comparison_markdown(study)),
        "comparison_csv": write_table(out / "comparison.csv", *_table(summary["comparison"])),
        "convergence_csv": write_table(out / "convergence.csv", *_table(conv)),
        "convergence_json": write_text(out / "convergence.json", json.dumps(summary["convergence"], indent=1)),
        "sensitivity_csv": write_table(out / "sensitivity.csv", *_table(sens)),
        "sensitivity_json": write_text(out / "sensitivity.json", json.dumps(sens_json, indent=1)),
        "grid_csv": write_table(out / "grid_statistics.csv", *_table(summary["grid"])),
    }
    if figures:
        from ..plots import save_robust_figures

        paths.update(save_robust_figures(study, out / "figures"))
    return paths
