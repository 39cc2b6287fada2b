"""Exceptions of the isoglide_ros model library.

Every error is a ``ValueError`` so that callers that only know the standard library
can still catch bad input; the subclasses say what was wrong.
"""


class IsoglideError(ValueError):
    """Base class of every error raised by isoglide_ros."""


class ParameterError(IsoglideError):
    """A robot parameter is invalid; the message names the parameter and the reason."""


class StateError(IsoglideError):
    """A state (q, qd, qdd or a force) has the wrong shape or is not finite."""


class MessageError(StateError):
    """A message that cannot become a state; `reason` is one of REASONS."""

    REASONS = ('missing_joint', 'unknown_joint', 'duplicate_joint', 'length_mismatch',
               'not_finite', 'point_count')

    def __init__(self, reason, message):
        super().__init__(message)
        self.reason = reason


class TrajectoryError(IsoglideError):
    """A move cannot be planned: bad limits, a start state beyond them, or a duration
    Ruckig cannot compute."""


class WorkspaceError(IsoglideError):
    """A state the robot cannot be in, or must not be driven to."""


class OutOfReachError(WorkspaceError):
    """An arm cannot reach its platform joint: |cos phi2| > 1."""


class SingularityError(WorkspaceError):
    """An arm is stretched or folded: |sin phi2| below the singularity margin."""


__all__ = [
    'IsoglideError', 'MessageError', 'ParameterError', 'StateError', 'TrajectoryError', 'WorkspaceError',
    'OutOfReachError', 'SingularityError',
]
