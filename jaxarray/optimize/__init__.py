"""Optimizers as evosax strategies: Ingber's adaptive simulated annealing (ASA) and NSGA-II.

The names load their module on first use: evosax creates JAX arrays when imported (it starts a backend),
and :mod:`jaxarray.optimize.settings` must stay importable before ``jax.distributed.initialize()``.
"""

import importlib

#: Names that load their module on first use (name -> module).
_LAZY = {
    "ASA": ".asa",
    "asa_minimize": ".asa",
    **{name: ".nsga2" for name in (
        "NSGA2", "NSGA2Params", "NSGA2Result", "NSGA2State", "constraint_domination_matrix",
        "constraint_violation", "crowding_distance", "non_dominated_rank", "nsga2_metrics_fn", "nsga2_minimize",
        "polynomial_mutation", "sbx_crossover", "tournament_selection")},
    "HierarchicalSettings": ".settings",
    "Optimization": ".hierarchical",
    "optimize_design": ".hierarchical",
}

__all__ = list(_LAZY)


def __getattr__(name: str) -> object:
    if name in _LAZY:
        value = getattr(importlib.import_module(_LAZY[name], __name__), name)
        globals()[name] = value
        return value
    raise AttributeError(f"module {__name__!r} has no attribute {name!r}")


def __dir__() -> list[str]:
    return sorted(set(globals()) | set(_LAZY))
