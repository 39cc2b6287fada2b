"""Which setpoints of a stream may reach the model, by their stamps: in order, not too close,
a valid time, not stale.

A setpoint is planned for a time (its header stamp, plus a trajectory point's
time_from_start). Its force is only worth publishing if it comes after the last one served
(older: the stream restarted, or a second publisher), not closer than a stamp glitch, and,
when the node has fallen behind, not so old that the drive is past it (stale).
"""

from collections.abc import Iterable

from isoglide_ros.constants import NS_PER_S
from isoglide_ros.errors import StampError
from isoglide_ros.reasons import Reason

TIME_LIMIT_NS = 2 ** 31 * NS_PER_S   # builtin_interfaces/Time: sec is an int32


class StampFilter:
    """The ordering of one setpoint stream.

    Args:
        min_spacing: closest spacing of two setpoints served [ns].
        stale_after: in a backlog, a setpoint older than the newest by more than this is
            stale [ns]; 0: never.

    Attributes:
        last: planned time of the last setpoint admitted [ns], None at a (re)start.
    """

    def __init__(self, min_spacing: int, stale_after: int) -> None:
        self.min_spacing = int(min_spacing)
        self.stale_after = int(stale_after)
        self.last: int | None = None

    @staticmethod
    def planned(stamp: int, offset: int = 0) -> int:
        """The planned time [ns] of a setpoint stamped `stamp` [ns] (0 already replaced by
        the receive time) with a time_from_start `offset` [ns].

        Raises:
            StampError('stamp_out_of_range'): not a valid builtin_interfaces/Time.
        """
        planned = stamp + offset
        if not 0 < planned < TIME_LIMIT_NS:
            raise StampError(Reason.STAMP_OUT_OF_RANGE, f'planned time {planned} ns (stamp '
                             f'{stamp} + time_from_start {offset}) is not in (0, 2^31 s)')
        return planned

    def admit(self, planned: int) -> None:
        """Make `planned` [ns] the last setpoint if it comes after the last by at least
        min_spacing.

        Raises:
            StampError: 'stamp_backwards' (older than the last: the stream restarts, the
                next setpoint is admitted whatever its time), 'stamp_repeated',
                'stamp_too_close'.
        """
        last = self.last
        if last is not None and planned < last:
            self.last = None
            raise StampError(Reason.STAMP_BACKWARDS, f'planned time {planned} ns is older '
                             f'than the last ({last} ns)')
        if last is not None and planned == last:
            raise StampError(Reason.STAMP_REPEATED, f'planned time {planned} ns repeats the '
                             'last one')
        if last is not None and planned - last < self.min_spacing:
            raise StampError(Reason.STAMP_TOO_CLOSE, f'planned time {planned} ns is '
                             f'{(planned - last) * 1e-3:.3f} us after the last, closer than '
                             f'min_stamp_spacing {self.min_spacing * 1e-3:g} us (a stamp '
                             'glitch, or two publishers on one topic)')
        self.last = planned

    def stale_before(self, planned_times: Iterable[int | None]) -> int | None:
        """The planned time [ns] before which the setpoints of one backlog (taken in one
        wake-up, oldest first) are stale, or None if none is: a force published for them
        now would reach the drive too late. A time of None (a setpoint stamped 0: it is for
        now) is never stale and moves no other."""
        times = [t for t in planned_times if t is not None]
        if len(times) < 2 or not self.stale_after:
            return None
        return max(times) - self.stale_after


__all__ = ['StampFilter', 'TIME_LIMIT_NS']
