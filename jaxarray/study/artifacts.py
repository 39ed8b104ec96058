"""The seed's figures and tables (Figs 8-19, Tables 2-4) and our extras, each written from a study's stages.

Every writer takes a :class:`jaxarray.study.Study` (typed ``Any`` here so that this module does not
import the study it serves) and returns the files it wrote, under the study folder's ``figures/`` and
``tables/``.
"""

from __future__ import annotations

from collections.abc import Callable
from pathlib import Path
from typing import Any

import numpy as np

from ..optimize.report import optimization_summary, optimum_markdown, optimum_rows, redesign_markdown, redesign_rows
from ..results import SweepResult, write_bytes, write_table, write_text

__all__ = ["ARTIFACTS", "SYSTEMS"]

#: The two systems, the flexible first (the rigid redesign is compared with its optimum).
SYSTEMS = ("flexible", "rigid")


def _sweeps(study: Any) -> dict[str, SweepResult]:
    return {s: study.sweep(s) for s in ("rigid", "flexible")}


def _fig_dir(study: Any) -> Path:
    return study.out / "figures"


def _fig08(study: Any) -> list[Path]:
    from ..plots import plot_deployment_angles

    return plot_deployment_angles(_sweeps(study), study.settings.example_design, _fig_dir(study))


def _fig09(study: Any) -> list[Path]:
    from ..plots import plot_contact_forces

    return plot_contact_forces(_sweeps(study), study.settings.example_design, _fig_dir(study))


def _surfaces(system: str, stem: str) -> Callable[[Any], list[Path]]:
    def make(study: Any) -> list[Path]:
        from ..plots import plot_response_surfaces

        paths = plot_response_surfaces(study.sweep(system), _fig_dir(study) / system)
        overview = next(p for p in paths if p.stem == "surfaces")
        target = _fig_dir(study) / f"{stem}.png"
        write_bytes(target, overview.read_bytes())
        return [target] + paths

    return make


def _fig14(study: Any) -> list[Path]:
    from ..plots import figure_surface, save_formats

    return save_formats(figure_surface(study.sweep("rigid"), "max_lock_torque"), _fig_dir(study),
                        "fig14_rigid_lock_torque_surface", ("png",))


def _series(quantity: str, stem: str, all_k: bool) -> Callable[[Any], list[Path]]:
    def make(study: Any) -> list[Path]:
        from ..plots import plot_preload_series

        ks = study.settings.series_stiffness if all_k else study.settings.series_stiffness[:1]
        return plot_preload_series(_sweeps(study), quantity, ks, _fig_dir(study), stem)

    return make


def _errors(system: str, stem: str) -> Callable[[Any], list[Path]]:
    def make(study: Any) -> list[Path]:
        from ..plots import plot_surrogate_errors

        sets = study.surrogate_errors()[system]
        labels = {"leave-one-out": "leave-one-out (training designs)", "Sobol": "held-out Sobol designs",
                  "verification": "verification designs (round 1)"}
        data = {labels[k]: {n: np.asarray(v, float) for n, v in d.items()} for k, d in sets.items()}
        return plot_surrogate_errors(data, _fig_dir(study), stem=stem,
                                     title=f"RBF surrogate errors, {system} system (dashed: 5 % and 15 %)")

    return make


def _region(system: str, stem: str) -> Callable[[Any], list[Path]]:
    def make(study: Any) -> list[Path]:
        from ..plots import plot_feasible_region

        paths = plot_feasible_region(study.optimization(system), study.out / "optimize" / system)
        target = _fig_dir(study) / f"{stem}.png"
        target.parent.mkdir(parents=True, exist_ok=True)
        write_bytes(target, paths[0].read_bytes())
        return [target]

    return make


def _table_optimum(system: str, stem: str) -> Callable[[Any], list[Path]]:
    def make(study: Any) -> list[Path]:
        summary = optimization_summary(study.optimization(system))
        d = study.out / "tables"
        d.mkdir(parents=True, exist_ok=True)
        csv = write_table(d / f"{stem}.csv", *optimum_rows(summary, labels="long"))
        return [write_text(d / f"{stem}.md", "\n".join(optimum_markdown(summary)) + "\n"), csv]

    return make


def _table4(study: Any) -> list[Path]:
    rigid = optimization_summary(study.optimization("rigid"))
    flexible = optimization_summary(study.optimization("flexible"))
    d = study.out / "tables"
    d.mkdir(parents=True, exist_ok=True)
    md = write_text(d / "table4_rigid_redesign.md", "\n".join(redesign_markdown(rigid, flexible)) + "\n")
    return [md, write_table(d / "table4_rigid_redesign.csv", *redesign_rows(rigid, flexible))]


def _extras(study: Any) -> list[Path]:
    """Beyond the seed's figures: both systems over the grid, Pareto fronts, verification, redesign (the
    feasible regions are Figs 18, 19)."""
    from ..plots import plot_pareto_front, plot_redesign, plot_system_comparison, plot_verification

    paths = plot_system_comparison(_sweeps(study), _fig_dir(study) / "compare")
    flex = study.optimization("flexible")
    for system in SYSTEMS:
        opt, where = study.optimization(system), study.out / "optimize" / system
        ref = ("flexible optimum", flex.choice.x) if system == "rigid" else None
        paths += plot_pareto_front(opt, where) + plot_verification(opt, where) + plot_redesign(opt, where, ref)
    return paths


#: key -> (title, writer): the seed's figures and tables and our extras.
ARTIFACTS: dict[str, tuple[str, Callable[[Any], list[Path]]]] = {
    "fig08": ("Deployment angles of the panels, example design", _fig08),
    "fig09": ("Contact forces at the clearance joints, example design", _fig09),
    "fig10": ("Response surfaces of the evaluation indices, rigid system", _surfaces("rigid", "fig10_rigid_surfaces")),
    "fig11": ("Surrogate error analysis, rigid system", _errors("rigid", "fig11_rigid_surrogate_errors")),
    "fig12": ("Contact forces for different preloads", _series("contact_force_peak", "fig12_contact_force_series",
                                                                False)),
    "fig13": ("Lock torques for different preloads", _series("lock_torque", "fig13_lock_torque_series", False)),
    "fig14": ("Response surface of the maximum lock torque, rigid system", _fig14),
    "fig15": ("Cable-loop (CCL) torques for different preloads", _series("ccl_torque", "fig15_ccl_torque_series",
                                                                         True)),
    "fig16": ("Response surfaces of the evaluation indices, rigid-flexible system",
              _surfaces("flexible", "fig16_flexible_surfaces")),
    "fig17": ("Surrogate error analysis, rigid-flexible system",
              _errors("flexible", "fig17_flexible_surrogate_errors")),
    "fig18": ("Latch time in the feasible region, rigid system", _region("rigid", "fig18_rigid_feasible_region")),
    "fig19": ("Latch time in the feasible region, rigid-flexible system",
              _region("flexible", "fig19_flexible_feasible_region")),
    "table2": ("Multi-objective optimization result, rigid system", _table_optimum("rigid", "table2_rigid_optimum")),
    "table3": ("Multi-objective optimization result, rigid-flexible system",
               _table_optimum("flexible", "table3_flexible_optimum")),
    "table4": ("Redesign of the rigid system (T_s weight raised)", _table4),
    "extras": ("Both systems compared; Pareto fronts, verification and redesign figures", _extras),
}
