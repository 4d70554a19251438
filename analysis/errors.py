"""Errors raised by the analysis when its input cannot be analysed."""


class AnalysisInputError(ValueError):
    """Input that the analysis refuses, with a message that names the problem."""


class InsufficientDataError(AnalysisInputError):
    """Valid answers that are too few or too uniform for one statistic.

    The message is the reason, worded to follow "not computed: ". The report catches this
    error per table, test or figure and writes the reason in place of the result, so that a
    partly completed study is analysed with the answers it has; every other
    :class:`AnalysisInputError` (a missing column, an unknown label ...) still stops it.
    """
