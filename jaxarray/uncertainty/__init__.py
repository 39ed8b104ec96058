"""Parameter uncertainty and robust design of the driving spring.

- :mod:`~jaxarray.uncertainty.spec`: distributions over scalar Params fields, the TOML spec, QMC sampling;
- :mod:`~jaxarray.uncertainty.sobol`: first-order and total-effect Sobol sensitivity indices;
- :mod:`~jaxarray.uncertainty.evaluation`: designs x samples in one batch, robust statistics, convergence;
- :mod:`~jaxarray.uncertainty.robust`: the robust optimization (surrogates, NSGA-II);
- :mod:`~jaxarray.uncertainty.runner`: :func:`run_robust`, the study end to end;
- :mod:`~jaxarray.uncertainty.report`: comparison tables, summary, files and figures of a study.
"""

from .evaluation import BatchSimulator as BatchSimulator
from .evaluation import Evaluation as Evaluation
from .evaluation import RobustIndices as RobustIndices
from .evaluation import RobustStats as RobustStats
from .evaluation import batch_id as batch_id
from .evaluation import convergence as convergence
from .evaluation import evaluate as evaluate
from .evaluation import robust_indices as robust_indices
from .evaluation import sensitivity as sensitivity
from .evaluation import statistics as statistics
from .evaluation import sweep_simulator as sweep_simulator
from .report import comparison_markdown as comparison_markdown
from .report import comparison_rows as comparison_rows
from .report import penalty as penalty
from .report import robust_report as robust_report
from .report import sensitivity_ranking as sensitivity_ranking
from .report import study_summary as study_summary
from .robust import OBJECTIVES as OBJECTIVES
from .robust import NormalChance as NormalChance
from .robust import Optimum as Optimum
from .robust import RobustSettings as RobustSettings
from .robust import RobustStudy as RobustStudy
from .robust import robust_optimize as robust_optimize
from .runner import run_robust as run_robust
from .sobol import first_order_indices as first_order_indices
from .sobol import saltelli_indices as saltelli_indices
from .spec import MAX_SAMPLES as MAX_SAMPLES
from .spec import OUTSIDE_TOLERANCE as OUTSIDE_TOLERANCE
from .spec import PHYSICAL_RANGE as PHYSICAL_RANGE
from .spec import UNCERTAIN_NAMES as UNCERTAIN_NAMES
from .spec import Distribution as Distribution
from .spec import Normal as Normal
from .spec import Relative as Relative
from .spec import SpecError as SpecError
from .spec import UncertaintySpec as UncertaintySpec
from .spec import Uniform as Uniform
from .spec import apply_samples as apply_samples
from .spec import bind as bind
from .spec import load_spec as load_spec
from .spec import nominal_value as nominal_value
from .spec import parse_spec as parse_spec
from .spec import sample as sample
from .spec import unit_samples as unit_samples
