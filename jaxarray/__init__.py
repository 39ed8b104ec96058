"""jaxarray: a differentiable simulator of deployable solar arrays with clearance joints.

The physics and the sweeps import eagerly; the optimizers, the study and the uncertainty tools (which
import evosax, and evosax creates JAX arrays, i.e. starts a backend) load on first use of one of their
names, so that ``import jaxarray`` starts no JAX backend (a multi-host driver may import it before
``jax.distributed.initialize()``).
"""

import importlib

import jax

from . import xla_flags

xla_flags.apply()
jax.config.update("jax_enable_x64", True)

from ._version import __version__  # noqa: E402
from .config import Config  # noqa: E402
from .design import LATCH_RANGE, PRELOAD_RANGE, STIFFNESS_RANGE, design_grid, sobol_designs  # noqa: E402
from .indices import INDEX_NAMES, INDEX_UNITS, Indices, compute_indices, describe_status  # noqa: E402
from .params import Design, InvalidParameterError, Params, validate_design, validate_params  # noqa: E402
from .params_file import load_params  # noqa: E402
from .results import ResultsFileError, SweepResult, load_run, load_sweep, save_run  # noqa: E402
from .simulate import Result, simulate, simulate_unchecked  # noqa: E402
from .surrogate import RBFSurrogate, fit_rbf  # noqa: E402
from .sweeps import SweepMismatchError, expand, sweep  # noqa: E402
from .system import ArraySystem  # noqa: E402

#: Names that load their module on first use (module, name).
_LAZY = {
    "HierarchicalSettings": "jaxarray.optimize.hierarchical",
    "Optimization": "jaxarray.optimize.hierarchical",
    "optimize_design": "jaxarray.optimize.hierarchical",
    "Study": "jaxarray.study",
    "StudySettings": "jaxarray.study",
    "RobustSettings": "jaxarray.uncertainty",
    "UncertaintySpec": "jaxarray.uncertainty",
    "load_spec": "jaxarray.uncertainty",
    "robust_optimize": "jaxarray.uncertainty",
}

__all__ = [
    "ArraySystem",
    "Config",
    "Design",
    "HierarchicalSettings",
    "INDEX_NAMES",
    "INDEX_UNITS",
    "Indices",
    "InvalidParameterError",
    "LATCH_RANGE",
    "Optimization",
    "PRELOAD_RANGE",
    "Params",
    "RBFSurrogate",
    "Result",
    "ResultsFileError",
    "RobustSettings",
    "STIFFNESS_RANGE",
    "Study",
    "StudySettings",
    "SweepMismatchError",
    "SweepResult",
    "UncertaintySpec",
    "__version__",
    "compute_indices",
    "describe_status",
    "design_grid",
    "expand",
    "fit_rbf",
    "load_params",
    "load_run",
    "load_spec",
    "load_sweep",
    "optimize_design",
    "robust_optimize",
    "save_run",
    "simulate",
    "simulate_unchecked",
    "sobol_designs",
    "sweep",
    "validate_design",
    "validate_params",
]


def __getattr__(name: str):
    if name in _LAZY:
        return getattr(importlib.import_module(_LAZY[name]), name)
    raise AttributeError(f"module 'jaxarray' has no attribute {name!r}")
