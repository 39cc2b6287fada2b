"""One entry to plan a move: ``plan(generator, params, start, goal, limits)``.

The generator is the trajectory node's choice (quintic, ruckig or time_optimal); the limits
object holds the kinematic limits and the quintic's duration, as Ruckig's InputParameter
holds its own. Every move is checked as a whole before it is returned
(feedforward.check_move: the workspace along the path, the drives' force and velocity
ratings), so what comes back may be streamed.
"""

from dataclasses import dataclass
from typing import Any

import numpy as np
from numpy.typing import ArrayLike

from isoglide_ros.constants import AXES, q_text
from isoglide_ros.errors import IsoglideError, WorkspaceError
from isoglide_ros.model.params import RobotParams
from isoglide_ros.model.types import FloatArray, State
from isoglide_ros.planning.feedforward import check_move
from isoglide_ros.planning.jtc import JointTrajectorySpline, check_trajectory
from isoglide_ros.planning.move import Move
from isoglide_ros.planning.takeover import Tolerances, TrajectoryArrays, take_over
from isoglide_ros.planning.time_optimal import plan_time_optimal
from isoglide_ros.planning.trajectory import first_workspace_failure, plan_quintic, plan_ruckig

GENERATORS = ('quintic', 'ruckig', 'time_optimal')


@dataclass(frozen=True)
class Limits:
    """Kinematic limits per axis a, b, c, and the quintic's duration.

    Attributes:
        max_velocity: [m/s], (3,); bounds every generator.
        max_acceleration: [m/s^2], (3,); bounds every generator.
        max_jerk: [m/s^3], (3,); ruckig only.
        duration: quintic move duration [s]; 0: the shortest within the limits.
    """

    max_velocity: FloatArray
    max_acceleration: FloatArray
    max_jerk: FloatArray
    duration: float = 0.0

    @classmethod
    def of(cls, settings: Any) -> 'Limits':
        """The limits of a node's settings (fields of the same names)."""
        return cls(np.array(settings.max_velocity), np.array(settings.max_acceleration),
                   np.array(settings.max_jerk), float(settings.duration))


def plan(generator: str, params: RobotParams, start: State, goal: ArrayLike,
         limits: Limits) -> Move:
    """A checked move from `start` (q, qd, qdd) to rest at `goal` q [m].

    Returns:
        The move (``at(t)``, ``duration``, ``goal``), within `limits`, the workspace and
        the drives' ratings along its whole path.

    Raises:
        IsoglideError: no such move; a goal out of reach or in the singularity margin is
            named as such (a WorkspaceError), not by the limit its plan broke first.
    """
    goal = np.asarray(goal, dtype=float)
    move: Move
    try:
        if generator == 'ruckig':
            move = plan_ruckig(*start, goal, limits.max_velocity, limits.max_acceleration,
                               limits.max_jerk)
        elif generator == 'time_optimal':     # from a moving start: brake, then go
            move = plan_time_optimal(params, *start, goal, limits.max_velocity,
                                     limits.max_acceleration)
        elif generator == 'quintic':
            move = plan_quintic(*start, goal, duration=limits.duration or None,
                                max_velocity=limits.max_velocity,
                                max_acceleration=limits.max_acceleration)
        else:
            raise IsoglideError(f'generator: expected one of {", ".join(GENERATORS)}, got '
                                f'{generator!r}')
        check_move(params, move)
    except IsoglideError as error:
        if isinstance(error, WorkspaceError):
            raise
        failing = first_workspace_failure(params, np.array([goal]))
        if failing is not None:
            raise type(failing[1])(f'the goal is outside the workspace: {failing[2]}') \
                from None
        raise
    return move


def plan_trajectory(params: RobotParams, arrays: TrajectoryArrays, stamp: int, start: int,
                    state: State, tolerances: Tolerances) -> tuple[JointTrajectorySpline, int]:
    """JTC's spline through a planner's trajectory taking over at `start` [ns] from `state`
    (takeover.take_over), checked along its whole path (jtc.check_trajectory names the
    failing point).

    Returns:
        (the spline, its planned start [ns]).
    """
    move, move_start = take_over(arrays, stamp, start, state, tolerances)
    check_trajectory(params, move)
    return move, move_start


def resends_goal(generator: str, move: Any, goal: ArrayLike) -> bool:
    """Whether `goal` is the goal of the running time-optimal move: sent again, it changes
    nothing (a replan from a moving start would brake and come back)."""
    return (generator == 'time_optimal' and move is not None
            and getattr(move, 'braking', None) is not None
            and np.array_equal(move.goal, goal))


def refusal_fields(error: Exception | None) -> dict:
    """Where a refused move first fails, as text fields (empty where the error does not
    say): failing_time [s], failing_q [m], failing_axis (a, b, c) and failing_value (the
    force [N] or velocity [m/s] it needs)."""
    failing = getattr(error, 'time', None)
    axis = getattr(error, 'axis', None)
    unit = {'force': 'N', 'velocity': 'm/s'}.get(getattr(error, 'kind', None) or '', '')
    return {'failing_time': '' if failing is None else f'{failing:.9g}',
            'failing_q': '' if failing is None else q_text(getattr(error, 'q', ())),
            'failing_axis': '' if axis is None else AXES[axis],
            'failing_value': '' if axis is None else
            f'{getattr(error, "value", float("nan")):.6g} {unit}'}


__all__ = ['GENERATORS', 'Limits', 'plan', 'plan_trajectory', 'refusal_fields',
           'resends_goal']
