"""Errors raised by the analysis when its input cannot be analysed."""


class AnalysisInputError(ValueError):
    """Input that the analysis refuses, with a message that names the problem."""
