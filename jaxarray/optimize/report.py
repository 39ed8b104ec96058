"""What an :class:`~jaxarray.optimize.hierarchical.Optimization` reports: its JSON summary, the optimum
table (seed Tables 2/3), the T_s-weight redesign (Table 4), the Pareto front, the verification and the
layer-1 samples as CSV, and the same as Markdown. One writer per table, used by ``jaxarray optimize``
and ``jaxarray reproduce``.
"""

from __future__ import annotations

import os
from pathlib import Path
from typing import Any

import numpy as np

from .._version import __version__
from ..design import distance_between
from ..formatting import fmt, pct
from ..indices import FAILED, INDEX_NAMES, INDEX_UNITS
from ..results import jsonable, write_json, write_table, write_text

__all__ = ["X_NAMES", "X_UNITS", "column_head", "fit_targets", "simulated_at", "optimization_summary",
           "optimum_rows", "optimum_markdown", "redesign_rows", "redesign_markdown", "save_optimization",
           "optimization_markdown"]

#: The design variables as the tables name them, with their units.
X_NAMES = ("stiffness", "residual_preload_pi")
X_UNITS = {"stiffness": "N m/rad", "residual_preload_pi": "pi rad"}
#: Descriptive labels of the design variables (the study's tables).
X_LABELS = {"stiffness": "stiffness K [N m/rad]", "residual_preload_pi": "residual preload theta_r [pi rad]"}


def column_head(name: str) -> str:
    """``"latch_time [s]"``: a design variable's or index's name with its unit (CSV headers)."""
    unit = INDEX_UNITS.get(name) or X_UNITS.get(name)
    return f"{name} [{unit}]" if unit else name


def optimization_summary(opt: Any) -> dict[str, Any]:
    """JSON-ready record of an :class:`~jaxarray.optimize.hierarchical.Optimization` (every round)."""
    rounds = []
    for rd in opt.rounds:
        v = rd.verification
        rounds.append({
            "round": rd.number,
            "training_designs": len(rd.data),
            "rejected": {str(i): reasons for i, reasons in rd.rejected.items()},
            "rejected_designs": [rd.data.x[i].tolist() for i in rd.rejected],
            "surrogates": {k: {"width": float(s.width), "regularization": float(s.regularization),
                               "loo_max_relative": float(np.nanmax(np.abs(np.asarray(s.loo_errors))
                                                                   / np.maximum(np.abs(fit_targets(rd, k)), 1e-300)))}
                           for k, s in rd.surrogates.items()},
            "feasible_region": {"latch_range": list(rd.region.latch_range), "lower": rd.region.lower,
                                "upper": rd.region.upper, "grid_fraction": rd.region.grid_fraction,
                                "asa_coverage": rd.region.coverage, "asa_samples": int(len(rd.region.feasible)),
                                "asa_feasible": int(rd.region.feasible.sum())},
            "pareto_front": {"x": rd.front.x, "f": rd.front.f, "latch_time": rd.front.latch_time},
            "choices": [{"ts_factor": c.ts_factor, "weights": list(c.weights), "x": c.x, "predicted": c.predicted,
                         "simulated": simulated_at(rd, c.x)}
                        for c in rd.choices],
            "verification": None if v is None else {
                "x": v.x, "role": v.role, "predicted": v.predicted, "simulated": v.simulated,
                "relative": v.relative, "scaled": v.scaled, "status": v.status, "checked": list(v.checked),
                "max_error": v.max_error},
        })
    return jsonable({
        "kind": "jaxarray optimization", "version": __version__, "system": opt.system, "joints": opt.joints,
        "design_variables": {n: X_UNITS[n] for n in X_NAMES}, "lower": opt.lower, "upper": opt.upper,
        "settings": opt.settings.as_dict(), "objectives": list(opt.settings.objectives), "units": INDEX_UNITS,
        "converged": opt.converged, "rounds_used": len(opt.rounds), "rounds": rounds,
        "optimum": {"x": opt.choice.x, "predicted": opt.choice.predicted,
                    "simulated": simulated_at(opt.final, opt.choice.x)},
    })


def fit_targets(rd: Any, name: str) -> np.ndarray:
    """The values of index ``name`` the round's surrogate was fitted to (rejected and failed rows left out)."""
    keep = np.ones(len(rd.data), bool)
    keep[list(rd.rejected)] = False
    keep &= (rd.data.status & FAILED) == 0
    y = rd.data.y[name][keep]
    return y[np.isfinite(y)]


def simulated_at(rd: Any, x: np.ndarray) -> dict[str, float] | None:
    """The full-model indices of the round's verification at design ``x`` (None if it was not simulated)."""
    v = rd.verification
    if v is None:
        return None
    i = int(np.argmin(np.linalg.norm(v.x - np.asarray(x), axis=1)))
    if not np.allclose(v.x[i], x, rtol=0, atol=1e-12):
        return None
    return {k: float(v.simulated[k][i]) for k in INDEX_NAMES}


def optimum_rows(summary: dict[str, Any], labels: str = "short") -> tuple[list[str], list[list[Any]]]:
    """The optimum table (seed Tables 2/3): (header, rows) of quantity, surrogate, simulation and relative
    error at the chosen design. ``labels``: ``"short"`` (``stiffness [N m/rad]``, as the optimization's
    files) or ``"long"`` (``stiffness K [N m/rad]``, as the study's tables)."""
    opt = summary["optimum"]
    sim = opt["simulated"] or {}
    names = {n: (column_head(n) if labels == "short" else X_LABELS[n]) for n in X_NAMES}
    rows: list[list[Any]] = [[names[n], opt["x"][i], None, None] for i, n in enumerate(X_NAMES)]
    for k in INDEX_NAMES:
        p, s = opt["predicted"].get(k), sim.get(k)
        rows.append([column_head(k), p, s, None if (p is None or s in (None, 0)) else abs(p - s) / abs(s)])
    return ["quantity", "surrogate", "simulation", "relative_error"], rows


def optimum_markdown(summary: dict[str, Any]) -> list[str]:
    """:func:`optimum_rows` as Markdown table lines."""
    _, rows = optimum_rows(summary)
    lines = ["| quantity | surrogate | simulation | relative error |", "|---|---|---|---|",
             f"| K [N·m/rad] | {fmt(rows[0][1])} | | |", f"| θ_r [π rad] | {fmt(rows[1][1])} | | |"]
    lines += [f"| {q} | {fmt(p)} | {fmt(s)} | {pct(e)} |" for q, p, s, e in rows[2:]]
    return lines


def redesign_rows(summary: dict[str, Any], reference: dict[str, Any] | None = None
                  ) -> tuple[list[str], list[list[Any]]]:
    """The T_s-weight redesign (seed Table 4): (header, rows), one row per T_s weight factor of the final
    round: weights, design, surrogate and simulated objectives, and the distance (in the box normalized to
    [0, 1]^2) to ``reference``'s optimum (another system's :func:`optimization_summary`; None without)."""
    objectives = summary["objectives"]
    ref_x = None if reference is None else np.asarray(reference["optimum"]["x"], float)
    rows = []
    for c in summary["rounds"][-1]["choices"]:
        s = c["simulated"] or {}
        dist = None if ref_x is None else distance_between(c["x"], ref_x, summary["lower"], summary["upper"])
        rows.append([c["ts_factor"], *c["weights"], *c["x"], *(c["predicted"][k] for k in objectives),
                     *(s.get(k) for k in objectives), dist])
    header = (["ts_weight_factor"] + [f"weight_{k}" for k in objectives] + [column_head(n) for n in X_NAMES]
              + [f"surrogate_{column_head(k)}" for k in objectives]
              + [f"simulation_{column_head(k)}" for k in objectives] + ["distance_to_reference_optimum [-]"])
    return header, rows


def redesign_markdown(summary: dict[str, Any], reference: dict[str, Any] | None = None) -> list[str]:
    """:func:`redesign_rows` as Markdown table lines."""
    objectives = summary["objectives"]
    n = len(objectives)
    ref = "" if reference is None else f" | distance to the {reference['system']} optimum"
    lines = ["| T_s weight factor | weights | K [N·m/rad] | θ_r [π rad] | " + " | ".join(
        f"{column_head(k)} (surrogate / simulation)" for k in objectives) + ref + " |",
        "|---" * (4 + n + (reference is not None)) + "|"]
    for row in redesign_rows(summary, reference)[1]:
        w, x, p, s = row[1:1 + n], row[1 + n:3 + n], row[3 + n:3 + 2 * n], row[3 + 2 * n:3 + 3 * n]
        cells = [fmt(row[0]), "/".join(f"{v:.2f}" for v in w), fmt(x[0]), fmt(x[1])]
        cells += [f"{fmt(a)} / {fmt(b)}" for a, b in zip(p, s, strict=True)]
        if reference is not None:
            cells.append(fmt(row[-1], 3))
        lines.append("| " + " | ".join(cells) + " |")
    return lines


def save_optimization(path: str | os.PathLike, opt: Any, reference: dict[str, Any] | None = None) -> dict[str, Path]:
    """Write an optimization's files into the folder ``path``; return them by role.

    ``optimization.json`` (:func:`optimization_summary`); ``optimum.csv`` (:func:`optimum_rows`);
    ``redesign.csv`` (:func:`redesign_rows`, ``reference`` being another system's summary);
    ``pareto_front.csv``; ``verification.csv`` (every round); ``feasible_samples.csv`` (layer-1 ASA
    samples of the final round); ``tables.md``.
    """
    path = Path(path)
    path.mkdir(parents=True, exist_ok=True)
    summary = optimization_summary(opt)
    files: dict[str, Path] = {"json": write_json(path / "optimization.json", summary)}
    rd = opt.final
    objectives = list(opt.settings.objectives)
    files["optimum"] = write_table(path / "optimum.csv", *optimum_rows(summary))
    files["redesign"] = write_table(path / "redesign.csv", *redesign_rows(summary, reference))
    files["pareto"] = write_table(
        path / "pareto_front.csv",
        [column_head(n) for n in X_NAMES] + [column_head(k) for k in objectives] + ["surrogate_latch_time [s]"],
        [[*x, *f, t] for x, f, t in zip(rd.front.x, rd.front.f, rd.front.latch_time, strict=True)])
    rows = []
    for r in opt.rounds:
        v = r.verification
        if v is None:
            continue
        for i in range(len(v.x)):
            vals = [val for k in INDEX_NAMES for val in (v.predicted[k][i], v.simulated[k][i], v.relative[k][i])]
            rows.append([r.number, v.role[i], *v.x[i], int(v.status[i]), *vals])
    header = (["round", "role"] + [column_head(n) for n in X_NAMES] + ["status"]
              + [f"{p}_{column_head(k)}" for k in INDEX_NAMES for p in ("surrogate", "simulation", "relerr")])
    files["verification"] = write_table(path / "verification.csv", header, rows)
    files["samples"] = write_table(
        path / "feasible_samples.csv", [column_head(n) for n in X_NAMES] + ["surrogate_latch_time [s]", "feasible"],
        [[*x, t, int(f)] for x, t, f in zip(rd.region.samples, rd.region.latch_time, rd.region.feasible, strict=True)])
    files["markdown"] = write_text(path / "tables.md", optimization_markdown(summary, reference))
    return files


def optimization_markdown(summary: dict[str, Any], reference: dict[str, Any] | None = None) -> str:
    """Markdown tables of an :func:`optimization_summary`: the optimum (Tables 2/3), the T_s-weight
    redesign (Table 4; distance to ``reference``'s optimum when given), the verification rounds."""
    objectives = summary["objectives"]
    final = summary["rounds"][-1]
    out = [f"# Hierarchical optimization: {summary['system']} system ({summary['joints']} joints)", ""]
    reg = final["feasible_region"]
    out += [f"Latch range {reg['latch_range'][0]}–{reg['latch_range'][1]} s; objectives "
            f"{', '.join(objectives)}; {summary['rounds_used']} round(s); surrogate verified within "
            f"{summary['settings']['tolerance']:.0%}: {'yes' if summary['converged'] else 'no'}.", ""]
    out += [f"Layer 1 (ASA): feasible share of the design box {reg['grid_fraction']:.1%}; "
            f"{reg['asa_feasible']} of {reg['asa_samples']} ASA samples feasible, covering "
            f"{reg['asa_coverage']:.0%} of the feasible cells; region K ∈ [{fmt(reg['lower'][0])}, "
            f"{fmt(reg['upper'][0])}] N m/rad, θ_r ∈ [{fmt(reg['lower'][1])}, {fmt(reg['upper'][1])}] π.", ""]
    out += [f"Layer 2 (NSGA-II): {len(final['pareto_front']['x'])} distinct Pareto design(s).", ""]
    out += ["## Optimal design (weighted choice)", "", *optimum_markdown(summary)]
    out += ["", "## Redesign: weight of the stabilization time raised", "", *redesign_markdown(summary, reference)]
    checked = list(dict.fromkeys(["latch_time"] + objectives))
    out += ["", "## Verification of the surrogates (full-model re-simulation)", "",
            "| round | designs | largest scaled error | " + " | ".join(f"max rel. err. {k}" for k in checked)
            + " |", "|---" * (3 + len(checked)) + "|"]
    for r in summary["rounds"]:
        vv = r["verification"]
        if vv is None:
            continue
        errs = []
        for k in checked:
            e = [x for x in vv["relative"][k] if x is not None]
            errs.append(f"{max(e):.1%}" if e else "–")
        me = vv["max_error"]
        me = "–" if me is None else f"{me:.1%}"
        out.append(f"| {r['round']} | {len(vv['x'])} | {me} | " + " | ".join(errs) + " |")
    return "\n".join(out) + "\n"
