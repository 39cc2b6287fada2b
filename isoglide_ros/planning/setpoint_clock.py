"""The grid of planned setpoint times a stream publishes on: t_k = t_0 + k / rate."""

from typing import NamedTuple

from isoglide_ros.constants import NS_PER_S

JUMP_BACK = NS_PER_S   # ns: the clock going back further re-anchors the grid


class Tick(NamedTuple):
    """One setpoint of the grid.

    Attributes:
        t: its planned time [ns, on the node's clock].
        skipped: grid points passed without a setpoint (woken too late for them: skipped,
            never sent late).
        shift: how far the grid moved back [ns, <= 0] because the clock went back by more
            than JUMP_BACK (e.g. a simulation restarted); 0 otherwise. Planned times of
            what runs on the grid (a move's start) move by the same.
    """

    t: int
    skipped: int
    shift: int


class SetpointClock:
    """Planned times t_k = t_0 + k / rate [ns]: the first tick is t_0; k skips a period only
    if a tick came a whole period late; stamps never repeat, and run ahead of the clock by
    less than a period (a timer that fires early stamps the next grid point).

    Args:
        rate: setpoints per second [Hz].
    """

    def __init__(self, rate: float) -> None:
        self.rate = float(rate)
        self.last: int | None = None   # planned time of the last setpoint [ns]
        self._t0: int | None = None
        self._k = 0

    def tick(self, now: int, catch_up: bool = False) -> Tick | None:
        """The setpoint due at clock time `now` [ns]; None if there is none: the clock not
        started (0, simulated time not received yet) or a second tick within one period.
        With `catch_up` the next grid point, however late (a stop streamed in a loop of its
        own: none of its setpoints is skipped)."""
        if now == 0:
            return None
        skipped = shift = 0
        if self._t0 is None or self.last is None:
            self._t0, self._k = now, 0
        elif now < self.last - JUMP_BACK:
            shift = now - self.last - round(NS_PER_S / self.rate)
            self._t0, self._k = now, 0
        elif now < self.last:
            return None
        else:
            k = self._k + 1 if catch_up else max(
                self._k + 1, int((now - self._t0) * self.rate // NS_PER_S))
            skipped = k - self._k - 1
            self._k = k
        t = self._t0 + round(self._k * NS_PER_S / self.rate)
        self.last = t
        return Tick(t, skipped, shift)

    def next_after(self, t: int) -> int:
        """The first grid time at or after `t` [ns] (the last setpoint's if none yet)."""
        if self._t0 is None or self.last is None:
            return t
        period = NS_PER_S / self.rate
        k = max(self._k + 1, -(-(t - self._t0) * self.rate // NS_PER_S))
        return self._t0 + round(k * period)

    def set_rate(self, rate: float) -> None:
        """A new rate from the next setpoint: the new grid continues from the last one."""
        self.rate = float(rate)
        if self.last is not None:
            self._t0, self._k = self.last, 0


__all__ = ['JUMP_BACK', 'SetpointClock', 'Tick']
