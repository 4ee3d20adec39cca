"""Errors raised by the planners."""


class PlanningError(RuntimeError):
    """The planning problem is ill-posed or the solver failed; the message names the cause."""
