"""jaxarray: a differentiable simulator of deployable solar arrays with clearance joints."""

import jax

jax.config.update("jax_enable_x64", True)

from .config import Config  # noqa: E402
from .params import Design, InvalidParameterError, Params, validate_design, validate_params  # noqa: E402
from .simulate import Result, simulate  # noqa: E402
from .system import ArraySystem  # noqa: E402

__version__ = "0.1.0"

__all__ = [
    "ArraySystem",
    "Config",
    "Design",
    "InvalidParameterError",
    "Params",
    "Result",
    "simulate",
    "validate_design",
    "validate_params",
]

from .indices import Indices, compute_indices, describe_status  # noqa: E402

__all__ += ["Indices", "compute_indices", "describe_status"]

from .design import design_grid  # noqa: E402
from .results import SweepResult, load_sweep  # noqa: E402
from .sweeps import expand, sweep  # noqa: E402

__all__ += ["SweepResult", "design_grid", "expand", "load_sweep", "sweep"]
