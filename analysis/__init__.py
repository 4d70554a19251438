"""Analysis of avlab studies: tidy answers in, tables and figures out.

Reading (:mod:`analysis.io`, the definition through :mod:`analysis.definition`), roles and
what the design supports (:mod:`analysis.roles`, :mod:`analysis.support`), the computations
(confusion, levels, context, channels, recognition, agreement, integration, preference,
survey, compare, power), drawing (:mod:`analysis.plots`), rendering (:mod:`analysis.tables`)
and the reports that write everything (:mod:`analysis.report`: the analysis,
``report.comparison`` for ``avlab compare``, ``report.planning`` for ``avlab plan``).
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
