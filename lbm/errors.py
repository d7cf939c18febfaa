"""Exceptions of the solver (importable without starting Taichi)."""


class ParameterError(ValueError):
    """A parameter outside the range where the model is valid or stable."""


class InstabilityError(RuntimeError):
    """The run produced NaN or a velocity above the stability limit."""
