"""Figures of runs, sweeps, optimizations, studies and sensitivity maps, on matplotlib Figures with
their own Agg canvas (no pyplot, no global backend change). Every public name is importable from here."""

from __future__ import annotations

from ._style import (
    K_LABEL,
    LINESTYLES,
    NAN_REASONS,
    THETA_LABEL,
    TIME_LABEL,
    nan_reasons,
    nearest_stiffness,
    new_figure,
    save_file,
    save_formats,
    supported_formats,
    sweep_series,
)
from .kinematics import (
    animate_deployment,
    frame_indices,
    plot_journal_orbit,
)
from .optimization import (
    plot_feasible_region,
    plot_optimization,
    plot_pareto_front,
    plot_redesign,
    plot_verification,
)
from .robust import (
    convergence_figure,
    design_space_figure,
    distributions_figure,
    save_robust_figures,
    sensitivity_figure,
)
from .run import plot_run
from .sensitivity import plot_sensitivity_map
from .study import (
    nearest_design,
    plot_contact_forces,
    plot_deployment_angles,
    plot_preload_series,
)
from .sweep import (
    figure_surface,
    plot_response_surfaces,
    plot_series_by_preload,
    plot_surrogate_errors,
    plot_system_comparison,
)

__all__ = [
    "K_LABEL",
    "LINESTYLES",
    "NAN_REASONS",
    "THETA_LABEL",
    "TIME_LABEL",
    "animate_deployment",
    "convergence_figure",
    "design_space_figure",
    "distributions_figure",
    "figure_surface",
    "frame_indices",
    "nan_reasons",
    "nearest_design",
    "nearest_stiffness",
    "new_figure",
    "plot_contact_forces",
    "plot_deployment_angles",
    "plot_feasible_region",
    "plot_journal_orbit",
    "plot_optimization",
    "plot_pareto_front",
    "plot_preload_series",
    "plot_redesign",
    "plot_response_surfaces",
    "plot_run",
    "plot_sensitivity_map",
    "plot_series_by_preload",
    "plot_surrogate_errors",
    "plot_system_comparison",
    "plot_verification",
    "save_file",
    "save_formats",
    "save_robust_figures",
    "sensitivity_figure",
    "supported_formats",
    "sweep_series",
]
