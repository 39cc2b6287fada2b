"""What a setpoint stream does at each tick, as the trajectory node runs it (no ROS).

A stream starts where the robot stands (the first fresh measured state, held at rest) or at
a given position; then each tick of its grid (SetpointClock) gives one setpoint of what it
follows (Motion). Goals are planned from the current setpoint's state (planner.plan, or
JTC's take-over for a whole trajectory). While a move runs, the Supervisor compares the
measured state with what was planned for its stamp; a violation aborts the move: the stream
brakes to rest within the drives' ratings (time_optimal.plan_stop) and holds there, as a
stop asked for does. Braking and holding setpoints are setpoints like any other: they get
their forces.

The node hands in what it receives and publishes what comes out; the stream reports what
it does through `report(**fields)` (the ``~/status`` fields, STATUS_KEYS) and
`log(level, text)`.
"""

from collections.abc import Callable
from typing import Any, NamedTuple

import numpy as np

from isoglide_ros.constants import AXES, NS_PER_S, S_PER_NS, q_text
from isoglide_ros.errors import IsoglideError
from isoglide_ros.model.types import State
from isoglide_ros.planning.motion import Motion
from isoglide_ros.planning.planner import (
    Limits, plan, plan_trajectory, refusal_fields, resends_goal)
from isoglide_ros.planning.setpoint_clock import SetpointClock
from isoglide_ros.planning.supervisor import (
    MeasuredState, SupervisionLimits, Supervisor, Violation)
from isoglide_ros.planning.takeover import Tolerances
from isoglide_ros.planning.time_optimal import plan_stop

TRAJECTORY = 'joint_trajectory'   # the source, and the generator shown, of trajectory goals
STATUS_KEYS = ('state', 'motion', 'reason', 'goal', 'start_time', 'duration', 'generator',
               'failing_time', 'failing_q', 'failing_axis', 'failing_value')
# ~/status 'state': its level (the rest OK)
STATE_LEVELS = {'waiting_for_state': 'warn', 'refused': 'warn', 'aborted': 'error'}


class Setpoint(NamedTuple):
    """One setpoint: planned time t [ns] and (q, qd, qdd) [m, m/s, m/s^2]; `skipped` grid
    points before it (a late wake-up)."""

    t: int
    q: np.ndarray
    qd: np.ndarray
    qdd: np.ndarray
    skipped: int


class Stream:
    """The trajectory node's stream.

    Args:
        params: RobotParams.
        settings: TrajectoryNodeSettings (or anything with its fields).
        start: the position to start at, held at rest; None: the first fresh measured
            state's (nothing is published until one comes).
        report: called with ~/status fields whenever they change.
        log: log(level, text), level 'info', 'warn' or 'error'.
        accepted: accepted(move, start [ns]) of every goal's move (not the stops).
        now: the clock [ns] (for stops asked between two ticks); default the last tick's.
    """

    def __init__(self, params: Any, settings: Any, start: Any,
                 report: Callable[..., None], log: Callable[[str, str], None],
                 accepted: Callable[[Any, int], None] | None = None,
                 now: Callable[[], int] | None = None) -> None:
        self.params, self.settings = params, settings
        self.grid = SetpointClock(settings.rate)
        self.supervisor = Supervisor(SupervisionLimits.of(settings))
        self.measured: MeasuredState | None = None
        self.motion: Motion | None = None
        self.queue = [('start-up', goal) for goal in np.reshape(settings.goals, (-1, 3))]
        self.aborts = 0
        self.state = ''
        self._on_report, self._log = report, log
        self._accepted = accepted
        self.now = now or (lambda: self.grid.last or 0)
        if start is not None:
            self._begin(start, 'holding')
        else:
            self._report(state='waiting_for_state', motion='at rest')

    # --- inputs -----------------------------------------------------------------------

    def measure(self, state: MeasuredState) -> None:
        """The newest measured state."""
        self.measured = state

    def retune(self, params: Any, settings: Any) -> None:
        """A new robot or new settings: limits from the next goal, a rate from the next
        setpoint, tolerances at once."""
        self.params = params
        if settings.rate != self.settings.rate:
            self.grid.set_rate(settings.rate)
        self.settings = settings
        self.supervisor.limits = SupervisionLimits.of(settings)

    def goal(self, source: str, goal: Any) -> None:
        """A user's goal (q, or a trajectory's (TrajectoryArrays, stamp [ns])): it replaces
        the start-up goals and whatever move runs; while waiting for a state it waits too."""
        move = None if self.motion is None else self.motion.move
        if source != TRAJECTORY and resends_goal(self.settings.generator, move, goal):
            return
        self.queue = [(source, goal)]
        if self.motion is not None and self.grid.last is not None:
            self._start_next(self.grid.last)

    def refuse(self, reason: str, error: Any = None) -> None:
        """A goal that could not even be read (its message), or planned."""
        self._log('warn', f'goal refused: {reason}')
        self._report(state='refused', reason=reason, **refusal_fields(error))

    # --- the tick ---------------------------------------------------------------------

    def tick(self, now: int, catch_up: bool = False) -> Setpoint | None:
        """The setpoint due at clock time `now` [ns], or None (none due, or still waiting
        for a fresh measured state); `catch_up`: the next one, however late."""
        if self.motion is None and not self._start_from_measured(now):
            return None
        tick = self.grid.tick(now, catch_up)
        if tick is None:
            return None
        motion = self.motion
        assert motion is not None
        if tick.shift:
            self._log('warn', f'clock went back by {-tick.shift / NS_PER_S:.6g} s: the '
                              'setpoint stamps restart at the new time')
            motion.shift(tick.shift)
        violation = self.supervisor.check(now, self.measured, motion.planned_at)
        if violation is not None:
            self.abort(violation, tick.t)
        elif self.supervisor.goal_reached and motion.move is None:
            self.supervisor.goal_reached = False
            if self.state == 'moving':
                self._report(state='arrived')
        end = motion.arrive_by(tick.t)        # a queued goal starts where a move ended
        if end is not None:
            self._report(motion='at rest')
            if self.state == 'stopping':
                self._report(state='stopped')
        if self.queue and motion.move is None:
            self._start_next(tick.t if end is None else end)
        return Setpoint(tick.t, *motion.state_at(tick.t), tick.skipped)

    def _start_from_measured(self, now: int) -> bool:
        """Hold the measured state once it is fresh (received within state_timeout)."""
        measured, timeout = self.measured, self.settings.state_timeout
        if measured is None or (timeout > 0 and now - measured.received > timeout * NS_PER_S):
            return False
        self._begin(measured.q, 'holding')
        self._log('info', f'started from the measured state q={q_text(measured.q)}')
        return True

    def _begin(self, q: Any, state: str) -> None:
        self.motion = Motion(q)
        self._report(state=state, motion='at rest', goal=q_text(self.motion.hold))

    def _report(self, **fields: str) -> None:
        self.state = fields.get('state', self.state)
        self._on_report(**fields)

    # --- moves, stops, aborts -----------------------------------------------------------

    def _start_next(self, start: int) -> None:
        """Plan the next queued goal from the state at planned time `start` [ns]."""
        assert self.motion is not None
        source, goal = self.queue.pop(0)
        state, s = self.motion.state_at(start), self.settings
        target = goal[0].positions[-1] if source == TRAJECTORY else goal
        generator, move_start = (TRAJECTORY if source == TRAJECTORY else s.generator), start
        move: Any
        try:
            if source == TRAJECTORY:
                arrays, stamp = goal
                tolerances = Tolerances(s.start_tolerance, s.start_velocity_tolerance)
                move, move_start = plan_trajectory(self.params, arrays, stamp, start, state,
                                                   tolerances)
            else:
                move = plan(s.generator, self.params, state, goal, Limits.of(s))
        except IsoglideError as error:
            if self.queue:
                self._log('warn', f'{len(self.queue)} later start-up goal(s) dropped')
                self.queue = []
            return self.refuse(f'{source} q={q_text(target)}: {error}', error)
        self._follow(move, move_start, 'moving', generator, target)
        self.supervisor.watch(move, move_start, move_start + round(move.duration * NS_PER_S))
        self._log('info', f'{source} q={q_text(target)} accepted: {generator}, '
                          f'{move.duration:.4g} s')
        if self._accepted is not None:
            self._accepted(move, move_start)

    def _follow(self, move: Any, start: int, state: str, generator: str, target: Any) -> None:
        assert self.motion is not None
        self.motion.follow(move, start)
        self._report(state=state, motion='moving' if move.duration else 'at rest', reason='',
                     goal=q_text(target), start_time=str(start),
                     duration=f'{move.duration:.9g}', generator=generator,
                     **refusal_fields(None))

    def stop(self, reason: str, t: int | None = None) -> float:
        """Brake to rest from the setpoint of planned time `t` [ns] within the drives'
        ratings, then hold there; the stop's duration [s]. Default `t`: the grid time two
        periods after `now` (the clock), so that the stop's first setpoints are not already
        past when its planning ends."""
        if self.motion is None or self.grid.last is None:
            return 0.0
        if t is None:   # two periods ahead: planning a stop takes a few ms
            t = self.grid.next_after(self.now() + 2 * round(NS_PER_S / self.settings.rate))
        state: State = self.motion.state_at(t)
        self.queue = []
        self.supervisor.release()
        try:
            move = plan_stop(self.params, *state)
        except IsoglideError as error:   # cannot brake along its line: hold where it is
            self._log('error', f'no stop within the limits ({error}): holding q='
                               f'{q_text(state[0])} at once')
            self.motion.hold_at(state[0], t)
            return 0.0
        self._follow(move, t, 'stopping', 'stop', move.goal)
        self._report(reason=reason)
        self._log('warn', f'stopping ({reason}): at rest in {move.duration:.4g} s at q='
                          f'{q_text(move.goal)}')
        return float(move.duration)

    def abort(self, violation: Violation, t: int) -> None:
        """Abort the running move: stop, then hold; report why (failing_time: from the
        move's start [s])."""
        self.aborts += 1
        started = self.supervisor.start
        self._log('error', f'move aborted: {violation.text}')
        self.stop(violation.text, t)
        self._report(state='aborted', reason=violation.text,
                     failing_time=f'{(violation.time - started) * S_PER_NS:.9g}',
                     failing_q='' if self.measured is None else q_text(self.measured.q),
                     failing_axis='' if violation.axis is None else AXES[violation.axis],
                     failing_value=f'{violation.value:.6g} '
                                   f'{"s" if violation.axis is None else "m"}')

    @property
    def moving(self) -> bool:
        return self.motion is not None and self.motion.move is not None


__all__ = ['STATE_LEVELS', 'STATUS_KEYS', 'Setpoint', 'Stream', 'TRAJECTORY']
