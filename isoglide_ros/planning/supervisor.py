"""Whether the robot follows its setpoints: the checks of ros2_control's JTC (path and goal
tolerances, goal time) and the age of the measured state.

A move runs from its planned start to its planned end, then has `goal_time` to come to rest
within `goal_tolerance` of its goal. While it runs:

- path_tolerance [m]: the measured q at its stamp against the setpoint planned for that stamp
  (not the latest one: a state is a few ms old), per axis;
- state_timeout [s]: the newest measured state may not be older than this (by its receive
  time on the node's clock);
- goal_tolerance [m] and goal_time [s]: by planned end + goal_time the robot must be within
  goal_tolerance of the goal, at rest (|qd| within stopped_velocity_tolerance).

A value of 0 disables its check (goal_time 0 disables the goal check). The first violation is
returned; the stream then stops within the drives' limits and holds (nodes: trajectory_node).
"""

from dataclasses import dataclass
from typing import Any, NamedTuple

import numpy as np

from isoglide_ros.constants import AXES, NS_PER_S, q_text
from isoglide_ros.model.types import FloatArray


@dataclass(frozen=True)
class SupervisionLimits:
    """The tolerances of a supervised move (0 disables a check).

    Attributes:
        path_tolerance: largest following error per axis while moving [m].
        goal_tolerance: largest distance to the goal per axis at the end [m].
        goal_time: how long after the planned end the robot may take to settle [s].
        state_timeout: oldest measured state accepted while moving [s].
        stopped_velocity_tolerance: largest |qd| per axis of a robot at rest [m/s].
    """

    path_tolerance: float
    goal_tolerance: float
    goal_time: float
    state_timeout: float
    stopped_velocity_tolerance: float

    @classmethod
    def of(cls, settings: Any) -> 'SupervisionLimits':
        """The limits of a node's settings (fields of the same names)."""
        return cls(settings.path_tolerance, settings.goal_tolerance, settings.goal_time,
                   settings.state_timeout, settings.stopped_velocity_tolerance)


class MeasuredState(NamedTuple):
    """A measured joint state: its stamp and receive time [ns, node clock], q [m], qd [m/s]
    in the robot's joint order."""

    stamp: int
    received: int
    q: FloatArray
    qd: FloatArray


class Violation(NamedTuple):
    """Why a move is aborted.

    Attributes:
        check: 'path_tolerance', 'goal_tolerance' or 'state_timeout'.
        axis: index of the axis (0, 1, 2), None for the state timeout.
        value: the error [m] (or the state's age [s]).
        limit: the tolerance it broke [m or s].
        time: the planned time it refers to [ns].
        text: the reason in words.
    """

    check: str
    axis: int | None
    value: float
    limit: float
    time: int
    text: str


class Supervisor:
    """The checks of one move at a time.

    Args:
        limits: SupervisionLimits.

    Attributes:
        goal_reached: whether the current move's goal check passed.
    """

    def __init__(self, limits: SupervisionLimits) -> None:
        self.limits = limits
        self._move: Any = None
        self._start = self._end = 0
        self._goal: FloatArray = np.zeros(3)
        self.goal_reached = False

    def watch(self, move: Any, start: int, end: int) -> None:
        """Supervise `move`, planned from `start` to `end` [ns]."""
        self._move, self._start, self._end = move, start, end
        self._goal = np.array(move.goal, dtype=float)
        self.goal_reached = False

    def release(self) -> None:
        """Supervise nothing (holding after a stop or an abort)."""
        self._move = None

    @property
    def start(self) -> int:
        """The supervised move's planned start [ns]."""
        return self._start

    @property
    def active(self) -> bool:
        """Whether a move is under supervision (running, or settling within goal_time)."""
        return self._move is not None

    def check(self, now: int, measured: MeasuredState | None, planned_at: Any) -> \
            Violation | None:
        """The first violation at clock time `now` [ns], or None.

        Args:
            measured: the newest measured state, or None if none came yet.
            planned_at: planned_at(t) -> (q, qd, qdd) planned for time t [ns].
        """
        if self._move is None:
            return None
        lim = self.limits
        if lim.state_timeout > 0:
            since = self._start if measured is None else max(measured.received, self._start)
            age = (now - since) / NS_PER_S
            if age > lim.state_timeout:
                what = ('no joint_states' if measured is None else
                        f'the newest joint_states is {age:.3f} s old')
                return Violation('state_timeout', None, age, lim.state_timeout, now,
                                 f'state_timeout: {what} (state_timeout {lim.state_timeout:g}'
                                 ' s) while moving')
        if measured is None:   # nothing to compare with (state_timeout 0): done at the end
            if now > self._end:
                self.goal_reached, self._move = True, None
            return None
        if measured.stamp <= self._end:
            if lim.path_tolerance > 0 and measured.stamp >= self._start:
                error = np.abs(measured.q - planned_at(measured.stamp)[0])
                axis = int(np.argmax(error))
                if error[axis] > lim.path_tolerance:
                    return self._violation('path_tolerance', axis, float(error[axis]),
                                           lim.path_tolerance, measured,
                                           'from the setpoint planned for its stamp')
            return None
        return self._check_goal(now, measured)

    def _check_goal(self, now: int, measured: MeasuredState) -> Violation | None:
        lim = self.limits
        if lim.goal_tolerance <= 0 or lim.goal_time <= 0:
            self.goal_reached = True
            self._move = None
            return None
        error = np.abs(measured.q - self._goal)
        if error.max() <= lim.goal_tolerance and np.abs(measured.qd).max() <= \
                lim.stopped_velocity_tolerance:
            self.goal_reached = True
            self._move = None
            return None
        if now <= self._end + round(lim.goal_time * NS_PER_S):
            return None
        axis = int(np.argmax(error))
        if error[axis] <= lim.goal_tolerance:   # there, but still moving
            speed = np.abs(measured.qd)
            axis = int(np.argmax(speed))
            return self._violation('goal_tolerance', axis, float(speed[axis]),
                                   lim.stopped_velocity_tolerance, measured,
                                   f'still moving {lim.goal_time:g} s after the planned end '
                                   '(stopped_velocity_tolerance [m/s])')
        return self._violation('goal_tolerance', axis, float(error[axis]), lim.goal_tolerance,
                               measured, f'from the goal {lim.goal_time:g} s after the '
                               'planned end')

    def _violation(self, check: str, axis: int, value: float, limit: float,
                   measured: MeasuredState, where: str) -> Violation:
        unit = 'm/s' if 'velocity' in where else 'm'
        text = (f'{check}: axis {AXES[axis]} is {value * 1e3:.4g} m{unit} {where}, beyond '
                f'{limit * 1e3:g} m{unit}, at q={q_text(measured.q)}')
        return Violation(check, axis, value, limit, measured.stamp, text)


__all__ = ['MeasuredState', 'SupervisionLimits', 'Supervisor', 'Violation']
