"""Optimizers as evosax strategies: Ingber's adaptive simulated annealing (ASA) and NSGA-II."""

from .asa import ASA, asa_minimize
from .nsga2 import (
    NSGA2,
    NSGA2Params,
    NSGA2Result,
    NSGA2State,
    constraint_domination_matrix,
    constraint_violation,
    crowding_distance,
    non_dominated_rank,
    nsga2_metrics_fn,
    nsga2_minimize,
    polynomial_mutation,
    sbx_crossover,
    tournament_selection,
)

__all__ = [
    "ASA",
    "asa_minimize",
    "NSGA2",
    "NSGA2Params",
    "NSGA2Result",
    "NSGA2State",
    "constraint_domination_matrix",
    "constraint_violation",
    "crowding_distance",
    "non_dominated_rank",
    "nsga2_metrics_fn",
    "nsga2_minimize",
    "polynomial_mutation",
    "sbx_crossover",
    "tournament_selection",
]

from .hierarchical import HierarchicalSettings, Optimization, optimize_design  # noqa: E402

__all__ += ["HierarchicalSettings", "Optimization", "optimize_design"]
