"""Every reason a message, a setpoint or a trajectory is dropped, refused or flagged.

One registry: errors carry a :class:`Reason`, counters and /diagnostics keys are its
values, so a reason cannot be raised that nobody counts. Groups say what happened to the
input (see each group's comment); a node counts the groups it can meet.
"""

import enum


class Reason(str, enum.Enum):
    """A reason code; its value is the key in logs, counters and /diagnostics."""

    # a message that cannot become a state: dropped
    MISSING_JOINT = 'missing_joint'
    UNKNOWN_JOINT = 'unknown_joint'
    DUPLICATE_JOINT = 'duplicate_joint'
    LENGTH_MISMATCH = 'length_mismatch'
    NOT_FINITE = 'not_finite'
    POINT_COUNT = 'point_count'
    MIXED_FIELDS = 'mixed_fields'
    MALFORMED = 'malformed'              # bytes that are not a message of the topic's type
    # a setpoint's stamp out of order: dropped
    STAMP_BACKWARDS = 'stamp_backwards'
    STAMP_REPEATED = 'stamp_repeated'
    STAMP_OUT_OF_RANGE = 'stamp_out_of_range'
    STAMP_TOO_CLOSE = 'stamp_too_close'
    # a state no drive may be commanded: refused, no force
    VELOCITY_OVER_LIMIT = 'velocity_over_limit'
    ACCELERATION_IMPLAUSIBLE = 'acceleration_implausible'
    OUT_OF_REACH = 'out_of_reach'
    SINGULARITY = 'singularity'
    MODEL_ERROR = 'model_error'
    INTERNAL_ERROR = 'internal_error'    # a bug met by one message: the node goes on
    # a whole trajectory refused (beside the message reasons and the state refusals)
    TIMES = 'times'
    FORCE_OVER_LIMIT = 'force_over_limit'
    TOLERANCE = 'tolerance'
    # published, but flagged
    FORCE_SATURATED = 'force_saturated'
    # the node fell behind: no force
    STALE = 'stale'
    QUEUE_DROPS = 'queue_drops'

    def __str__(self) -> str:
        return self.value


MESSAGE_REASONS = (Reason.MISSING_JOINT, Reason.UNKNOWN_JOINT, Reason.DUPLICATE_JOINT,
                   Reason.LENGTH_MISMATCH, Reason.NOT_FINITE, Reason.POINT_COUNT,
                   Reason.MIXED_FIELDS, Reason.MALFORMED)
STAMP_REASONS = (Reason.STAMP_BACKWARDS, Reason.STAMP_REPEATED, Reason.STAMP_OUT_OF_RANGE,
                 Reason.STAMP_TOO_CLOSE)
DROP_REASONS = MESSAGE_REASONS + STAMP_REASONS
REFUSE_REASONS = (Reason.VELOCITY_OVER_LIMIT, Reason.ACCELERATION_IMPLAUSIBLE,
                  Reason.OUT_OF_REACH, Reason.SINGULARITY, Reason.MODEL_ERROR)
TRAJECTORY_REASONS = MESSAGE_REASONS + (
    Reason.TIMES, Reason.OUT_OF_REACH, Reason.SINGULARITY, Reason.FORCE_OVER_LIMIT,
    Reason.VELOCITY_OVER_LIMIT, Reason.TOLERANCE, Reason.INTERNAL_ERROR)
FLAG_REASONS = (Reason.FORCE_SATURATED,)
OVERLOAD_REASONS = (Reason.STALE, Reason.QUEUE_DROPS)

__all__ = ['DROP_REASONS', 'FLAG_REASONS', 'MESSAGE_REASONS', 'OVERLOAD_REASONS',
           'REFUSE_REASONS', 'Reason', 'STAMP_REASONS', 'TRAJECTORY_REASONS']
