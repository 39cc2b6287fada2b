"""A Simulator run against a clock, as a drive would: commands act at their stamps.

The simulated time runs ``delay`` behind the clock. Each call to :meth:`advance` integrates
the steps up to now - delay, each under the command in effect at its start (zero-order
hold), so a command arriving late by less than the delay still acts at its stamp, as in a
drive that buffers its setpoints; one arriving later acts from the next step (late), or not
at all if a newer one is due by then (superseded). Until the first command takes effect the
robot stands still, brakes on; a step that would leave the workspace is not taken: the
simulation stops (fault) and the robot stays braked at its last good pose.
"""

import collections
import time

from isoglide_ros.constants import NS_PER_S
from isoglide_ros.errors import IsoglideError
from isoglide_ros.sim.simulator import Command, Simulator

MAX_CATCH_UP = 1.0     # s of simulated time per advance at most; beyond, the simulation slips
STAMP_WINDOW = 1.0     # s: a command stamped further ahead of the clock acts at once
MAX_PENDING = 1000     # commands waiting for their stamp at most
COUNTS = ('steps', 'slipped_steps', 'late_commands', 'superseded_commands')


class RealTimeSimulation:
    """`simulator` run `delay` [ns] behind a clock, advanced at least every `tick` [ns].

    Attributes:
        simulator: the Simulator (its state, robot and drive).
        command_in_force: the command in force, None while braked.
        start: clock time of step 0 of the current run [ns], None while braked.
        fault: why the simulation stopped, '' while it runs.
        counts: COUNTS since start; step_time: CPU seconds in steps since the last take.
    """

    def __init__(self, simulator: Simulator, delay: int, tick: int) -> None:
        self.simulator = simulator
        self.delay, self.tick = int(delay), int(tick)
        self.counts: dict[str, int] = dict.fromkeys(COUNTS, 0)
        self.step_time = 0.0
        self.reset(simulator)

    def reset(self, simulator: Simulator) -> None:
        """Start again from `simulator`'s state, braked until the next command."""
        self.simulator = simulator
        # (the time it takes effect [ns], the command), in time order
        self._pending: collections.deque[tuple[int, Command]] = collections.deque()
        self.command_in_force: Command | None = None
        self.start: int | None = None
        self._steps = 0
        self.fault = ''

    def command(self, stamp: int, now: int, command: Command) -> None:
        """Queue `command` stamped `stamp` [ns], received at clock time `now` [ns]: it acts
        at its stamp, or at once if the stamp is 0 or more than STAMP_WINDOW ahead."""
        window = STAMP_WINDOW * NS_PER_S
        effect = stamp if 0 < stamp <= now + window else now - self.delay
        if self._pending:   # never before the one queued last
            effect = max(effect, self._pending[-1][0])
        if self.start is not None and effect < self.now():
            self.counts['late_commands'] += 1   # its time has passed in the simulation
        self._pending.append((effect, command))
        if len(self._pending) > MAX_PENDING:
            self.command_in_force = self._pending.popleft()[1]

    def advance(self, now: int) -> str | None:
        """Integrate up to clock time `now` - delay [ns]; returns a warning if the
        simulation slipped (fell more than MAX_CATCH_UP behind), else None."""
        target = now - self.delay
        if self.fault:
            return None
        if self.start is None and self._pending and self._pending[0][0] <= target:
            effect, self.command_in_force = self._pending.popleft()   # brakes released
            self.start = max(effect, target - self.tick)
            self._steps = 0
        if self.start is None:
            return None
        rate = self.simulator.rate
        due = int((target - self.start) * rate / NS_PER_S) - self._steps
        limit = max(1, int(MAX_CATCH_UP * rate))
        warning = None
        if due > limit:   # far behind (starved CPU, a clock jump): slip rather than race
            slipped = due - limit
            self.start += int(slipped * NS_PER_S / rate)
            self.counts['slipped_steps'] += slipped
            warning = (f'simulation behind the clock: skipped {slipped} steps '
                       f'({slipped / rate * 1e3:.1f} ms)')
            due = limit
        begin, first = time.perf_counter(), self._steps
        try:
            for _ in range(due):
                self._take_effect(self.now())
                self.simulator.step(self._in_force())
                self._steps += 1
        except IsoglideError as error:
            sim = self.simulator
            self.fault = f'refused the step to t={sim.t + sim.dt:.4f} s: {error}'
        self._take_effect(self.now())
        self.counts['steps'] += self._steps - first
        self.step_time += time.perf_counter() - begin
        return warning

    def _take_effect(self, t: int) -> None:
        """Make the last command due at `t` [ns] the one in force; those due before it never
        act (superseded: the newest is served)."""
        pending, taken = self._pending, 0
        while pending and pending[0][0] <= t:
            self.command_in_force = pending.popleft()[1]
            taken += 1
        if taken > 1:
            self.counts['superseded_commands'] += taken - 1

    def _in_force(self) -> Command:
        assert self.command_in_force is not None   # the brakes are released by a command
        return self.command_in_force

    def now(self) -> int:
        """The simulated time of the current state on the clock [ns]."""
        assert self.start is not None
        return self.start + int(round(self._steps * NS_PER_S / self.simulator.rate))

    @property
    def braked(self) -> bool:
        """Brakes on, drives off: before the first command and after a fault."""
        return self.start is None or bool(self.fault)

    def measured(self, now: int) -> tuple[int, tuple]:
        """(stamp [ns], (q, qd, force)) of what the drives report at clock time `now`:
        braked at rest before the first command and where it stopped after a fault (stamped
        `delay` behind the clock), else the state and the applied (saturated) force."""
        sim = self.simulator
        zero = (0.0,) * 3
        if self.braked:   # stamped on the clock, as it runs
            return now - self.delay, (sim.q, zero, zero)
        return self.now(), (sim.q, sim.qd, sim.applied_force(self._in_force()))


__all__ = ['COUNTS', 'MAX_CATCH_UP', 'MAX_PENDING', 'RealTimeSimulation', 'STAMP_WINDOW']
