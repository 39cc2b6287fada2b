"""How goals become moves, without ROS: plan(generator, params, start, goal, limits) and
JTC's take-over rules for a whole trajectory."""

import numpy as np
import pytest

from isoglide_ros.errors import (
    DriveLimitError, IsoglideError, OutOfReachError, TrajectoryError)
from isoglide_ros.model.dynamics import drive_forces
from isoglide_ros.model.paper import P1, P2
from isoglide_ros.model.params import RobotParams, with_arms
from isoglide_ros.planning.planner import Limits, plan, refusal_fields, resends_goal
from isoglide_ros.planning.takeover import Tolerances, TrajectoryArrays, take_over

PARAMS = RobotParams()
REST = (np.array(P1), np.zeros(3), np.zeros(3))
LIMITS = Limits([0.2] * 3, [0.5] * 3, [5.0] * 3, duration=0.0)
S = 1_000_000_000   # ns


@pytest.mark.parametrize('generator', ['quintic', 'ruckig', 'time_optimal'])
def test_every_generator_ends_at_rest_at_the_goal_within_its_limits(generator):
    move = plan(generator, PARAMS, REST, P2, LIMITS)
    t = np.linspace(0.0, move.duration, 2001)
    q, qd, qdd = move.at(t)
    np.testing.assert_allclose(q[-1], P2, atol=1e-9)
    np.testing.assert_allclose(qd[-1], 0.0, atol=1e-9)
    assert (np.abs(qd) <= 0.2 * (1 + 1e-9)).all() and (np.abs(qdd) <= 0.5 * (1 + 1e-6)).all()


def test_a_quintic_duration_is_kept_and_one_too_short_refused():
    assert plan('quintic', PARAMS, REST, P2, Limits([1.0] * 3, [1.0] * 3, [5.0] * 3,
                                                   10.0)).duration == 10.0
    with pytest.raises(TrajectoryError):
        plan('quintic', PARAMS, REST, P2, Limits([0.01] * 3, [0.5] * 3, [5.0] * 3, 1.0))


def test_a_goal_out_of_reach_is_named_so_not_by_the_limit_its_plan_broke_first():
    far = np.add(P1, (0.0, 0.0, 1.5))
    too_short = Limits([0.01] * 3, [0.5] * 3, [5.0] * 3, duration=1.0)   # broken first
    with pytest.raises(TrajectoryError, match='velocity'):
        plan('quintic', PARAMS, REST, P2, too_short)
    with pytest.raises(OutOfReachError, match='the goal is outside the workspace'):
        plan('quintic', PARAMS, REST, far, too_short)


def test_a_move_beyond_a_drive_rating_is_refused_where_it_fails_first():
    weak = with_arms(PARAMS, drive={'force_limit': 200.0})   # holding F_Ac is ~250 N
    with pytest.raises(DriveLimitError) as error:
        plan('quintic', weak, REST, P2, Limits([1.0] * 3, [1.0] * 3, [5.0] * 3, 10.0))
    fields = refusal_fields(error.value)
    assert fields['failing_axis'] == 'c' and fields['failing_value'].endswith(' N')
    q = np.array(eval(fields['failing_q']))
    need = drive_forces(weak, q, np.zeros(3), np.zeros(3))[2]
    assert abs(need) > 200.0                     # the model agrees it cannot be held


def test_an_unknown_generator_is_refused():
    with pytest.raises(IsoglideError, match='generator: expected one of'):
        plan('spline', PARAMS, REST, P2, LIMITS)


def test_the_running_time_optimal_goal_sent_again_changes_nothing():
    moving = plan('time_optimal', PARAMS, REST, P2, LIMITS)
    start = moving.at(moving.duration / 2)
    replanned = plan('time_optimal', PARAMS, start, P2, LIMITS)
    assert resends_goal('time_optimal', replanned, P2)
    assert not resends_goal('quintic', replanned, P2)
    assert not resends_goal('time_optimal', replanned, P1)


# --- JTC's take-over ----------------------------------------------------------------------

def arrays(times_s, positions, velocities=None):
    positions = np.array(positions, dtype=float)
    velocities = None if velocities is None else np.array(velocities, dtype=float)
    return TrajectoryArrays(np.round(np.array(times_s) * S).astype(np.int64),
                            'linear' if velocities is None else 'cubic', positions,
                            velocities, None, np.arange(3))


TOL = Tolerances(1e-4, 1e-3)
NOW = 100 * S


def test_a_stamp_of_zero_joins_the_current_state_to_the_first_point():
    goal = np.add(P1, 0.01)
    spline, start = take_over(arrays([1.0], [goal], [[0.0] * 3]), 0, NOW, REST, TOL)
    assert start == NOW
    np.testing.assert_allclose(spline.at(0.0)[0], P1, atol=1e-15)   # no jump
    np.testing.assert_allclose(spline.at(1.0)[0], goal, atol=1e-15)


def test_a_trajectory_starting_now_must_start_where_the_setpoint_is():
    off = np.add(P1, (2e-4, 0.0, 0.0))
    points = arrays([0.0, 1.0], [off, off], [[0.0] * 3] * 2)
    with pytest.raises(TrajectoryError, match='JTC would jump there'):
        take_over(points, NOW, NOW, REST, TOL)
    spline, start = take_over(points, NOW, NOW, REST, Tolerances(3e-4, 1e-3))
    assert start == NOW


def test_a_trajectory_that_ends_in_the_past_or_not_at_rest_is_refused():
    with pytest.raises(TrajectoryError, match='ends 98 s before'):
        take_over(arrays([0.0, 1.0], [P1, P1]), S, NOW, REST, TOL)
    with pytest.raises(TrajectoryError, match="last point's velocity"):
        take_over(arrays([1.0], [P2], [[0.1, 0.0, 0.0]]), 0, NOW, REST, TOL)
