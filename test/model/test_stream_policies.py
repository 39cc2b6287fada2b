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
