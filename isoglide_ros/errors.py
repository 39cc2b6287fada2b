"""Exceptions of the isoglide_ros model library.

Every error is a ``ValueError`` so that callers that only know the standard library
can still catch bad input; the subclasses say what was wrong.
"""

from typing import TYPE_CHECKING

from isoglide_ros.reasons import MESSAGE_REASONS, STAMP_REASONS, Reason

if TYPE_CHECKING:
    import numpy as np
    from numpy.typing import NDArray


class IsoglideError(ValueError):
    """Base class of every error raised by isoglide_ros."""


class ParameterError(IsoglideError):
    """A robot parameter is invalid; the message names the parameter and the reason."""


class StateError(IsoglideError):
    """A state (q, qd, qdd or a force) has the wrong shape or is not finite."""


class ReasonedError(StateError):
    """An input dropped for a registered reason (reasons.py); `reason` is one of the
    subclass's REASONS (a name outside them raises ValueError where the error is made)."""

    REASONS: tuple = ()

    def __init__(self, reason: 'Reason | str', message: str) -> None:
        super().__init__(message)
        self.reason = Reason(reason)
        if self.reason not in self.REASONS:
            raise ValueError(f'{self.reason}: not a reason of {type(self).__name__}')


class MessageError(ReasonedError):
    """A message that cannot become a state (reasons.MESSAGE_REASONS)."""

    REASONS = MESSAGE_REASONS


class StampError(ReasonedError):
    """A setpoint whose stamp cannot be served (reasons.STAMP_REASONS)."""

    REASONS = STAMP_REASONS


class ImplausibleStateError(StateError):
    """A state that no real stream can have: an acceleration beyond what the drives can
    produce (a stamp glitch, wrong units)."""


class TrajectoryError(IsoglideError):
    """A move cannot be planned: bad limits, a start state beyond them, or a duration
    Ruckig cannot compute."""


class WorkspaceError(IsoglideError):
    """A state the robot cannot be in, or must not be driven to.

    Attributes (only where a path or a trajectory was checked):
        time: the first failing sample's time [s]; q: its q (3,) [m].
        point: the trajectory point where it lies (jtc.check_trajectory).
    """

    time: float
    q: 'NDArray[np.float64]'
    point: int


class OutOfReachError(WorkspaceError):
    """An arm cannot reach its platform joint: |cos phi2| > 1."""


class SingularityError(WorkspaceError):
    """An arm is stretched or folded: |sin phi2| below the singularity margin."""


class DriveLimitError(IsoglideError):
    """A state or a move needs more than a drive is rated for: a force beyond its
    force_limit, or a speed beyond its velocity_limit.

    Attributes:
        kind: 'force' or 'velocity'.
        axis: index of the axis (0, 1, 2 for a, b, c).
        value: the force [N] or velocity [m/s] needed.
        limit: the drive's rating [N or m/s].
        index: the first failing state of a batch (None for one state).
        time: where a move is checked, its first failing time [s] (else None).
        q: the first failing state's q (3,) [m] (else None).
        point: where a trajectory was checked, the point where it lies (else absent).
    """

    point: int

    def __init__(self, message: str, kind: str, axis: int, value: float, limit: float,
                 index: int | None = None, time: float | None = None,
                 q: 'NDArray[np.float64] | None' = None) -> None:
        super().__init__(message)
        self.kind, self.axis, self.value, self.limit = kind, axis, value, limit
        self.index, self.time, self.q = index, time, q


class IdentificationError(IsoglideError):
    """A recorded run that cannot be identified from; `kind` says why (KINDS), and the
    `identify` command exits with EXIT_STATUS[kind]:

    - 'input': the file cannot be read, is not a run (bag or CSV), or lacks the topic;
    - 'data': joints missing, no efforts (or positions, velocities), values not finite,
      states out of the workspace;
    - 'samples': too few samples;
    - 'excitation': the data do not excite the robot enough to identify anything.
    """

    KINDS = ('input', 'data', 'samples', 'excitation')
    EXIT_STATUS = {'input': 3, 'data': 4, 'samples': 5, 'excitation': 6}

    def __init__(self, kind: str, message: str) -> None:
        super().__init__(message)
        self.kind = kind


__all__ = [
    'DriveLimitError', 'IdentificationError', 'ImplausibleStateError', 'IsoglideError',
    'MessageError', 'OutOfReachError', 'ParameterError', 'ReasonedError',
    'SingularityError', 'StampError', 'StateError', 'TrajectoryError', 'WorkspaceError',
]
