"""The policies of a setpoint stream, without ROS: the grid of planned times, which stamps
reach the model, what a stream follows."""

import numpy as np
import pytest

from isoglide_ros.errors import StampError
from isoglide_ros.model.paper import P1, P2
from isoglide_ros.planning.motion import Motion
from isoglide_ros.planning.setpoint_clock import JUMP_BACK, SetpointClock
from isoglide_ros.planning.stamp_filter import TIME_LIMIT_NS, StampFilter
from isoglide_ros.planning.trajectory import plan_quintic
from isoglide_ros.reasons import Reason

T0 = 1_700_000_000_000_000_000   # ns, a clock of today
MS = 1_000_000


# --- SetpointClock ----------------------------------------------------------------------

def test_the_grid_does_not_drift_with_a_jittery_timer():
    """500 Hz woken with up to 0.9 ms of jitter: the stamps are t0 + k * 2 ms exactly,
    never repeated, at most one period ahead of the clock (a timer that fires early stamps
    the next grid point)."""
    clock = SetpointClock(500.0)
    rng = np.random.default_rng(1)
    stamps = []
    for k in range(1000):
        now = T0 + k * 2 * MS + int(rng.uniform(0, 0.9) * MS)
        tick = clock.tick(now)
        assert tick is not None and tick.skipped == 0 and tick.shift == 0
        assert now - 2 * MS < tick.t < now + 2 * MS
        stamps.append(tick.t)
    assert np.array_equal(np.diff(stamps), np.full(999, 2 * MS))


def test_a_late_wake_up_skips_the_points_it_missed_and_never_sends_late():
    clock = SetpointClock(1000.0)
    clock.tick(T0)
    tick = clock.tick(T0 + 3 * MS + MS // 2)          # 3.5 periods later
    assert (tick.t, tick.skipped) == (T0 + 3 * MS, 2)


def test_no_setpoint_before_the_clock_starts_or_twice_in_a_period():
    clock = SetpointClock(100.0)
    assert clock.tick(0) is None                      # simulated time not received yet
    first = clock.tick(T0 + 5 * MS)
    assert first.t == T0 + 5 * MS
    assert clock.tick(T0 + 5 * MS + 1) is not None    # the next grid point: T0 + 15 ms
    assert clock.last == T0 + 15 * MS
    assert clock.tick(T0 + 10 * MS) is None           # the clock stepped back a little


def test_a_clock_that_goes_back_re_anchors_the_grid():
    clock = SetpointClock(500.0)
    clock.tick(T0)
    clock.tick(T0 + 2 * MS)
    now = T0 - 5 * JUMP_BACK                          # a simulation restarted
    tick = clock.tick(now)
    assert tick.t == now and tick.shift == now - (T0 + 2 * MS) - 2 * MS
    assert clock.tick(now + 2 * MS).t == now + 2 * MS


def test_a_new_rate_continues_from_the_last_setpoint():
    clock = SetpointClock(100.0)
    clock.tick(T0)
    clock.set_rate(1000.0)
    assert clock.tick(T0 + MS).t == T0 + MS


# --- StampFilter ------------------------------------------------------------------------

def test_stamps_in_order_pass_and_the_others_are_named():
    stamps = StampFilter(min_spacing=100_000, stale_after=50 * MS)
    stamps.admit(T0)
    stamps.admit(T0 + MS)
    for planned, reason in ((T0 + MS, Reason.STAMP_REPEATED),
                            (T0 + MS + 99_999, Reason.STAMP_TOO_CLOSE)):
        with pytest.raises(StampError) as error:
            stamps.admit(planned)
        assert error.value.reason == reason
    assert stamps.last == T0 + MS                     # a refused stamp changes nothing
    with pytest.raises(StampError, match='older than the last') as error:
        stamps.admit(T0)
    assert error.value.reason == Reason.STAMP_BACKWARDS
    stamps.admit(T0 - 10 * MS)                        # the stream restarted: any time goes
    assert stamps.last == T0 - 10 * MS


@pytest.mark.parametrize('stamp, offset', [(1, -1), (-5, 0), (TIME_LIMIT_NS, 0),
                                           (TIME_LIMIT_NS - 10, 10)])
def test_a_planned_time_outside_builtin_interfaces_time_is_refused(stamp, offset):
    with pytest.raises(StampError, match=r'not in \(0, 2\^31 s\)') as error:
        StampFilter.planned(stamp, offset)
    assert error.value.reason == Reason.STAMP_OUT_OF_RANGE


def test_the_stale_part_of_a_backlog():
    stamps = StampFilter(min_spacing=0, stale_after=50 * MS)
    backlog = [T0 + k * 2 * MS for k in range(100)]   # 198 ms of setpoints at once
    cutoff = stamps.stale_before(backlog)
    assert cutoff == backlog[-1] - 50 * MS
    assert sum(t >= cutoff for t in backlog) == 26    # the newest 50 ms: 25 periods + 1
    assert stamps.stale_before(backlog[:1]) is None   # no backlog
    assert stamps.stale_before([None] + backlog[:2]) == backlog[1] - 50 * MS  # "now" moves none
    assert StampFilter(0, 0).stale_before(backlog) is None                     # 0: never


# --- Motion -----------------------------------------------------------------------------

def test_a_motion_holds_follows_and_arrives():
    motion = Motion(P1)
    q, qd, qdd = motion.state_at(T0)
    assert np.array_equal(q, P1) and not qd.any() and not qdd.any()
    move = plan_quintic(np.array(P1), np.zeros(3), np.zeros(3), np.array(P2), duration=2.0)
    motion.follow(move, T0)
    assert motion.end == T0 + 2_000_000_000
    np.testing.assert_allclose(motion.state_at(T0 + 10**9)[0], np.add(P1, P2) / 2, atol=1e-15)
    assert motion.arrive_by(T0 + 1_999_999_999) is None
    assert motion.arrive_by(T0 + 2_000_000_001) == T0 + 2_000_000_000
    assert motion.move is None and np.array_equal(motion.hold, P2)
    what, rest = motion.rest(T0)
    assert 'held position' in what and rest.duration == 0.0


# --- stops, supervision, the stream ---------------------------------------------------------

import reference as ref_model  # noqa: E402
from isoglide_ros.model.params import RobotParams  # noqa: E402
from isoglide_ros.planning.supervisor import (  # noqa: E402
    MeasuredState, SupervisionLimits, Supervisor)
from isoglide_ros.planning.stream import Stream  # noqa: E402
from isoglide_ros.planning.time_optimal import plan_stop, plan_time_optimal  # noqa: E402
from isoglide_ros.settings import TrajectoryNodeSettings  # noqa: E402

PARAMS = RobotParams()
S = 1_000_000_000


def test_a_stop_brakes_within_the_drive_ratings_from_where_the_move_is():
    """From the middle of a fast time-optimal move: q and qd continuous at the start, at
    rest at the end, every force (the independent reference's inverse dynamics) within the
    drives' force_limit at a fine sampling."""
    move = plan_time_optimal(PARAMS, P1, np.zeros(3), np.zeros(3), P2, [2.0] * 3, [50.0] * 3)
    state = move.at(0.4 * move.duration)
    stop = plan_stop(PARAMS, *state)
    q0, qd0, _ = stop.at(0.0)
    np.testing.assert_array_equal(q0, state[0])
    np.testing.assert_array_equal(qd0, state[1])
    t = np.linspace(0.0, stop.duration, 2001)
    q, qd, qdd = stop.at(t)
    assert not qd[-1].any() and np.array_equal(q[-1], stop.goal)
    forces = ref_model.inverse_dynamics(ref_model.from_params(PARAMS), q, qd, qdd)
    assert (np.abs(forces) <= np.array(PARAMS.force_limits) * (1 + 1e-9)).all()
    # time-optimal: some drive at its rating during the braking (the stop is not timid)
    assert np.abs(forces).max() > 0.99 * min(PARAMS.force_limits)
    assert plan_stop(PARAMS, P1, np.zeros(3), np.zeros(3)).duration == 0.0   # at rest


LIMITS = SupervisionLimits(path_tolerance=0.02, goal_tolerance=0.005, goal_time=1.0,
                           state_timeout=0.2, stopped_velocity_tolerance=0.01)


def supervised():
    move = plan_quintic(np.array(P1), np.zeros(3), np.zeros(3), np.array(P2), duration=2.0)
    motion = Motion(P1)
    motion.follow(move, T0)
    supervisor = Supervisor(LIMITS)
    supervisor.watch(move, T0, T0 + 2 * S)
    return move, motion, supervisor


def test_the_following_error_is_taken_at_the_measured_states_stamp():
    """A state 15 ms old, exactly where the move was then, is within the tolerance though
    the move is 2 mm further on now; 25 mm off the planned point of its stamp is not."""
    move, motion, supervisor = supervised()
    now, stamp = T0 + S, T0 + S - 15 * MS
    planned = move.at((stamp - T0) / S)[0]
    exact = MeasuredState(stamp, now, planned, np.zeros(3))
    assert supervisor.check(now, exact, motion.planned_at) is None
    off = MeasuredState(stamp, now, planned + np.array([0.0, 0.0, 0.025]), np.zeros(3))
    violation = supervisor.check(now, off, motion.planned_at)
    assert violation.check == 'path_tolerance' and violation.axis == 2
    assert violation.value == pytest.approx(0.025, abs=1e-12) and 'axis c' in violation.text


def test_an_old_state_while_moving_times_out():
    move, motion, supervisor = supervised()
    old = MeasuredState(T0, T0, np.array(P1), np.zeros(3))
    assert supervisor.check(T0 + 150 * MS, old, motion.planned_at) is None
    violation = supervisor.check(T0 + 250 * MS, old, motion.planned_at)
    assert violation.check == 'state_timeout' and violation.axis is None
    assert violation.value == pytest.approx(0.25)


def test_the_goal_must_be_reached_at_rest_within_goal_time():
    move, motion, supervisor = supervised()
    end = T0 + 2 * S
    near = MeasuredState(end + 10 * MS, end + 10 * MS, np.add(P2, 0.004), np.zeros(3))
    assert supervisor.check(end + 10 * MS, near, motion.planned_at) is None
    assert supervisor.goal_reached and not supervisor.active
    _, _, supervisor = supervised()
    far = MeasuredState(end + 900 * MS, end + 900 * MS, np.add(P2, 0.006), np.zeros(3))
    assert supervisor.check(end + 900 * MS, far, motion.planned_at) is None   # settling
    late = far._replace(stamp=end + 1100 * MS, received=end + 1100 * MS)
    violation = supervisor.check(end + 1100 * MS, late, motion.planned_at)
    assert violation.check == 'goal_tolerance'
    moving = late._replace(q=np.array(P2), qd=np.array([0.0, 0.02, 0.0]))
    assert 'still moving' in supervisor.check(end + 1100 * MS, moving, motion.planned_at).text


def stream(start=None, **settings):
    reports, logs = [], []
    s = TrajectoryNodeSettings(**settings)
    return Stream(PARAMS, s, start, lambda **f: reports.append(f),
                  lambda level, text: logs.append((level, text))), reports, logs


def test_a_stream_waits_for_a_fresh_state_and_starts_there():
    st, reports, _ = stream()
    assert st.tick(T0) is None and reports[-1]['state'] == 'waiting_for_state'
    q = np.array([0.78, 0.86, 0.83])
    st.measure(MeasuredState(T0, T0, q, np.zeros(3)))
    assert st.tick(T0 + 300 * MS) is None          # 0.3 s old: not fresh (state_timeout)
    st.measure(MeasuredState(T0 + 300 * MS, T0 + 300 * MS, q, np.zeros(3)))
    first = st.tick(T0 + 301 * MS)
    assert np.array_equal(first.q, q) and not first.qd.any()
    assert reports[-1]['state'] == 'holding'


def test_a_violation_aborts_and_brakes_then_holds():
    st, reports, logs = stream(start=P1, max_velocity=[1.0] * 3, max_acceleration=[5.0] * 3)
    t = T0
    st.tick(t)
    st.goal('joint_goal', np.array(P2))
    while st.state != 'moving':
        t += 2 * MS
        st.tick(t)
    for _ in range(50):                            # the robot follows, 20 ms late
        t += 2 * MS
        q = st.motion.state_at(t - 20 * MS)[0]
        st.measure(MeasuredState(t - 20 * MS, t, q, np.zeros(3)))
        st.tick(t)
    assert st.state == 'moving'
    stuck = st.measured.q
    while st.state == 'moving':                    # then it stops following (a collision)
        t += 2 * MS
        st.measure(MeasuredState(t, t, stuck, np.zeros(3)))
        setpoint = st.tick(t)
    assert st.state == 'aborted' and 'path_tolerance' in reports[-1]['reason']
    assert any(level == 'error' for level, _ in logs)
    while st.moving:                               # the stop is streamed, then a hold
        t += 2 * MS
        setpoint = st.tick(t)
    assert not setpoint.qd.any() and st.state == 'aborted'
    assert np.array_equal(st.tick(t + 10 * MS).q, setpoint.q)
