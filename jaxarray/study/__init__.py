"""The seed's whole study on our model (``jaxarray reproduce``; seed §4, MODEL.md §5-6)."""

from .artifacts import ARTIFACTS, SYSTEMS
from .report import finding_sentence, study_report
from .reproduce import STAGES, ReproduceMismatchError, Study, StudySettings
from .script import run_artifact

__all__ = ["ARTIFACTS", "STAGES", "SYSTEMS", "ReproduceMismatchError", "Study", "StudySettings", "finding_sentence",
           "run_artifact", "study_report"]
