"""Analysis of avlab studies: tidy answers in, tables and figures out.

Reading (:mod:`analysis.io`), roles (:mod:`analysis.roles`), the computations (confusion,
context, channels, recognition, agreement, integration, preference, survey), drawing
(:mod:`analysis.plots`), rendering (:mod:`analysis.tables`) and the report that writes
everything (:mod:`analysis.report`).
"""

from analysis.errors import AnalysisInputError, InsufficientDataError
from analysis.io import Study, read_export
from analysis.report import analyze_export, build
from analysis.roles import Roles, resolve_roles

__all__ = [
    "AnalysisInputError",
    "InsufficientDataError",
    "Roles",
    "Study",
    "analyze_export",
    "build",
    "read_export",
    "resolve_roles",
]
