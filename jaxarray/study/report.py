"""The study's report (``report.md``, ``report.json``): each finding of MODEL.md §6 with its verdict and
numbers in words, the settings, the figures, the surrogate errors, the optima and the stage times.
"""

from __future__ import annotations

import datetime
import math
import os
import platform
from pathlib import Path
from typing import Any

import numpy as np

from ..config import Config
from ..findings import FINDINGS
from ..formatting import fmt, pct
from ..indices import INDEX_NAMES
from ..optimize.report import optimization_summary, optimum_markdown, redesign_markdown
from .artifacts import ARTIFACTS, SYSTEMS

__all__ = ["study_report", "finding_sentence"]


_FIGURES_OF = {1: ("fig10", "fig16"), 2: ("fig10",), 3: ("fig10", "fig12", "fig15"), 4: ("fig14", "fig13"),
               5: ("fig10", "fig16"), 6: ("fig10", "fig16"), 7: ("fig10", "fig16"), 8: ("fig18", "fig19")}
_COMPARE_OF = {1: "latch_time", 5: "latch_time", 6: "stabilization_time", 7: "impulse_sum", 3: "max_contact_force",
               4: "max_lock_torque"}


def finding_sentence(item: dict[str, Any]) -> str:
    """The numbers behind one finding of :func:`jaxarray.findings.check`, in words."""
    n, k = item["numbers"], item["finding"]
    if k == 1:
        return ("latch time decreases between " + ", ".join(
            f"{pct(n[s]['decreasing_pairs'])} of neighbouring {s} designs" for s in SYSTEMS)
            + "; the drop per θ_r step goes from " + ", ".join(
            f"{fmt(n[s]['first_step_drop_s'], 3)} to {fmt(n[s]['last_step_drop_s'], 3)} s ({s})" for s in SYSTEMS))
    if k == 2:
        return (f"rigid T_s: Spearman rank correlation {fmt(n['spearman_K'], 2)} with K and "
                f"{fmt(n['spearman_theta_r'], 2)} with θ_r; {pct(n['decreasing_pairs'])} of neighbouring pairs "
                "decrease")
    if k == 3:
        return (f"rigid F_max ({n.get('statistic', 'single run')}) vs K·θ_r: Spearman {fmt(n['spearman_torque'], 2)}; "
                "its maximum, "
                f"{fmt(n['worst_F_max_N'])} N, is at K = {fmt(n['worst_K'], 3)} N·m/rad, "
                f"θ_r = {fmt(n['worst_theta_r_pi'], 3)}π; the CCL torque RMS "
                f"after latching there is {fmt(n['ccl_rms_at_worst_Nm'], 3)} N·m (median over the grid "
                f"{fmt(n['ccl_rms_median_Nm'], 3)} N·m)")
    if k == 4:
        return "; ".join(f"{s}: {pct(n[s]['increasing_pairs'])} of neighbouring pairs increase, Spearman with "
                         f"K·θ_r {fmt(n[s]['spearman_torque'], 2)}" for s in SYSTEMS)
    if k == 5:
        return (f"the flexible system latches earlier in {pct(n['fraction_flexible_earlier'])} of the designs; "
                f"median T_l(flexible) − T_l(rigid) = {fmt(n['median_difference_s'], 3)} s")
    if k == 6:
        return (f"median ratio T_s(flexible) / T_s(rigid) = {fmt(n['median_ratio'], 3)} (smallest "
                f"{fmt(n['min_ratio'], 3)}); medians {fmt(n['flexible_median_s'], 3)} s vs "
                f"{fmt(n['rigid_median_s'], 3)} s")
    if k == 7:
        rng = n.get("range") or [None, None]
        return (f"median ratio I_Σ(flexible) / I_Σ(rigid) = {fmt(n['median_ratio'], 3)} (range {fmt(rng[0], 3)}–"
                f"{fmt(rng[1], 3)}); medians {fmt(n['flexible_median_Ns'], 4)} vs {fmt(n['rigid_median_Ns'], 4)} N·s")
    if k == 8:
        return (f"flexible optimum K = {fmt(n['flexible_K'], 4)} N·m/rad, θ_r = {fmt(n['flexible_theta_r_pi'], 4)}π; "
                f"rigid optimum K = {fmt(n['rigid_K'], 4)} N·m/rad, θ_r = {fmt(n['rigid_theta_r_pi'], 4)}π; "
                f"shifts flexible − rigid of {fmt(n['K_shift_of_box'], 2)} (K) and {fmt(n['theta_r_shift_of_box'], 2)} "
                "(θ_r) of the box")
    raise ValueError(k)


def _img(study: Any, key: str) -> str:
    files = [Path(f) for f in study.figures()[key] if f.endswith(".png")]
    return f"![{ARTIFACTS[key][0]}]({files[0].as_posix()})" if files else ""


def _error_rows(errors: dict[str, Any]) -> list[str]:
    sets = list(errors)
    lines = ["| index | " + " | ".join(f"{s} (median / max)" for s in sets) + " |", "|---" * (len(sets) + 1) + "|"]
    for name in INDEX_NAMES:
        cells = []
        for s in sets:
            e = np.asarray(errors[s].get(name, []), float)
            e = e[np.isfinite(e)]
            cells.append(f"{pct(np.median(e))} / {pct(np.max(e))} ({e.size})" if e.size else "–")
        lines.append(f"| {name} | " + " | ".join(cells) + " |")
    return lines


def study_report(study: Any) -> tuple[str, dict[str, Any]]:
    """``report.md`` text and ``report.json`` data of a finished :class:`jaxarray.study.Study`."""
    s = study.settings
    findings = study.findings()
    errors = study.surrogate_errors()
    opts = {sys: study.optimization(sys) for sys in SYSTEMS}
    summaries = {sys: optimization_summary(o) for sys, o in opts.items()}
    study.figures()
    rec = study.record
    walls = {k: v.get("wall_s", 0.0) for k, v in rec["stages"].items()}
    total = sum(walls.values())
    mode = "quick preview (--quick)" if s.quick else "full study"
    out = [f"# The study of Li et al. (2022) on the jaxarray model — {mode}", ""]
    if s.quick:
        out += ["> **Quick preview.** A coarse 3 × 3 grid, a shorter horizon and small optimizer budgets: the "
                "pipeline and every figure, not the study's numbers. Run `jaxarray reproduce --out DIR` (no "
                "`--quick`) for the seed's 5 × 5 study.", ""]
    out += [f"jaxarray {rec['version']}; {datetime.date.today().isoformat()}; {platform.platform()}, "
            f"{os.cpu_count()} CPU(s). Compute time of all stages: **{total:.0f} s** ({total / 60:.1f} min; per "
            "stage below).", "",
            "## Settings", "",
            f"- designs: {s.grid[0]} × {s.grid[1]} grid, K ∈ [{fmt(s.stiffness_range[0])}, "
            f"{fmt(s.stiffness_range[1])}] N·m/rad, θ_r ∈ [{fmt(s.preload_range[0] / math.pi)}, "
            f"{fmt(s.preload_range[1] / math.pi)}]π rad; {s.n_fresh} held-out Sobol designs per system",
            f"- simulation: t_end = {fmt(s.t_end)} s, dt = {fmt(Config().dt)} s, clearance joints, default parameters "
            "(MODEL.md §2) unless listed in `reproduce.json`",
            f"- optimization: latch range {s.optimization.latch_range[0]}–{s.optimization.latch_range[1]} s; "
            f"objectives {', '.join(s.optimization.objectives)} (weights {s.optimization.weights}); ASA "
            f"{s.optimization.asa_chains} chains × {s.optimization.asa_evaluations} evaluations; NSGA-II population "
            f"{s.optimization.population_size}, {s.optimization.generations} generations; {s.optimization.n_verify} "
            f"verified Pareto designs; tolerance {pct(s.optimization.tolerance)}; at most {s.optimization.max_rounds} "
            f"round(s); each verified design run {s.optimization_settings('flexible').verify_members} (flexible) and "
            f"{s.optimization_settings('rigid').verify_members} (rigid) time(s), K perturbed by round-off amounts, "
            "judged on the median", ""]
    out += ["## Findings of the seed (MODEL.md §6) in our model", "",
            "| # | finding | holds here? | numbers | figures |", "|---|---|---|---|---|"]
    for item in findings:
        k = item["finding"]
        figs = ", ".join(f"Fig. {int(f[3:])}" for f in _FIGURES_OF[k])
        if k in _COMPARE_OF:
            figs += f", `figures/compare/compare_{_COMPARE_OF[k]}.png`"
        out.append(f"| {k} | {FINDINGS[k]} | {'**yes**' if item['holds'] else '**no**'} | "
                   f"{finding_sentence(item)} | {figs} |")
    out += ["", "Criteria (what \"holds\" means for each finding):", ""]
    out += [f"{item['finding']}. {item['criterion']}" for item in findings]
    out += ["", "## Deployment of the example design (Figs 8, 9)", "",
            f"The grid design nearest K = {fmt(s.example_design[0])} N·m/rad, θ_r = "
            f"{fmt(s.example_design[1] / math.pi)}π (seed §4.1); solid: rigid-flexible, dashed: rigid.", "",
            _img(study, "fig08"), "", _img(study, "fig09"), ""]
    out += ["## Response surfaces (Figs 10, 14, 16)", "", _img(study, "fig10"), "", _img(study, "fig14"), "",
            _img(study, "fig16"), ""]
    out += ["## Series over the residual preload (Figs 12, 13, 15)", "", _img(study, "fig12"), "",
            _img(study, "fig13"), "", _img(study, "fig15"), ""]
    out += ["## Surrogates and their errors (Figs 11, 17)", "",
            "Relative errors |s − y| / |y| of the round-1 RBF surrogates (the sweep's designs less gross errors): "
            "leave-one-out at the training designs; at held-out Sobol designs; at the verification designs "
            "(simulated after the optimization, not used in the fit). The seed accepts 15 %.", ""]
    for sys in ("rigid", "flexible"):
        out += [f"**{sys} system**", ""] + _error_rows(errors[sys]) + [""]
    out += [_img(study, "fig11"), "", _img(study, "fig17"), ""]
    out += ["## Hierarchical optimization (Figs 18, 19; Tables 2, 3, 4)", ""]
    for sys, title, fig in (("rigid", "Table 2 — rigid system", "fig18"),
                            ("flexible", "Table 3 — rigid-flexible system", "fig19")):
        sm = summaries[sys]
        final = sm["rounds"][-1]
        v = final["verification"]
        out += [f"### {title}", "",
                f"{sm['rounds_used']} round(s); {len(final['pareto_front']['x'])} Pareto design(s); feasible share "
                f"of the box {pct(final['feasible_region']['grid_fraction'])}; verification: largest scaled error "
                f"{pct(v['max_error']) if v else '–'} — "
                f"{'accepted' if sm['converged'] else 'not within the tolerance'}.", ""]
        out += optimum_markdown(sm) + ["", _img(study, fig), ""]
    lines = redesign_markdown(summaries["rigid"], summaries["flexible"])
    out += ["### Table 4 — redesign of the rigid system", "",
            "The rigid system's weighted choice as the weight of T_s is raised (seed: the rigid optimum moves "
            "toward the rigid-flexible one; distances in the box normalized to [0, 1]²).", ""] + lines + [""]
    out += ["More figures: `figures/compare/` (both systems over the grid), `optimize/<system>/` (Pareto front, "
            "verification parity, redesign path; CSV tables and `optimization.json`).", ""]
    out += ["## Stages and wall time", "", "| stage | wall time [s] | this run |", "|---|---|---|"]
    for name, _fn in study.stages():
        st = rec["stages"].get(name, {})
        out.append(f"| {name} | {fmt(st.get('wall_s'), 4)} | {'reused' if st.get('reused') else 'computed'} |")
    out += ["", "Files: `reproduce.json` (settings, parameters, stage times), `findings.json`, `report.json`, "
            "`sweeps/<system>/` (`results.npz`, `indices.csv`), `tables/*.csv`.", ""]
    data = {"settings": s.as_dict(), "findings": findings, "surrogate_errors": errors, "optima": {
        sys: sm["optimum"] for sys, sm in summaries.items()}, "stage_wall_s": walls, "total_wall_s": total}
    return "\n".join(out), data
