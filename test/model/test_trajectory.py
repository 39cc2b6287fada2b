"""isoglide_ros.planning.trajectory: quintic and Ruckig moves, and the workspace check of a path.

The references are independent of the library: the paper's profile formula (reference.py),
finite differences of the sampled trajectory, the limits themselves, and the reference
geometry's arm status (reach and |sin phi2|) for the workspace.
"""

import math

import numpy as np
import pytest

import reference as ref_model
from isoglide_ros.errors import OutOfReachError, SingularityError, StateError, WorkspaceError
from isoglide_ros.model.params import RobotParams
from isoglide_ros.planning.trajectory import (
    DEFAULT_SPACING, TrajectoryError, check_path, path_spacing, plan_quintic, plan_ruckig)

P1, P2 = ref_model.P1, ref_model.P2
ZERO = np.zeros(3)
VMAX = np.array([0.3, 0.2, 0.25])    # m/s
AMAX = np.array([1.0, 0.8, 0.6])     # m/s^2
JMAX = np.array([5.0, 4.0, 6.0])     # m/s^3
TOL = 1e-9                            # the tolerance on a limit


def sampled(trajectory, dt=1e-4):
    """Times (N,) and (q, qd, qdd) (N, 3) every dt [s], both ends included."""
    t = np.linspace(0.0, trajectory.duration, int(math.ceil(trajectory.duration / dt)) + 1)
    return t, trajectory.at(t)


def in_workspace(params, q):
    """Per state (N,): every arm reaches and |sin phi2| >= margin, by the reference."""
    reach, sin2 = ref_model.arm_status(ref_model.from_params(params), np.atleast_2d(q))
    with np.errstate(invalid='ignore'):
        return np.all(reach > 0, axis=1) & np.all(np.abs(sin2) >= params.singularity_margin,
                                                  axis=1)


def random_start(rng, scale=1.0):
    """A start state (q, qd, qdd) within scale * (VMAX, AMAX, JMAX): a Ruckig move stopped
    at a random time, as when a new goal comes in mid-move."""
    move = plan_ruckig(P1 + rng.uniform(-0.1, 0.1, 3), ZERO, ZERO,
                       P2 + rng.uniform(-0.1, 0.1, 3), scale * VMAX, scale * AMAX,
                       scale * JMAX)
    return move.at(rng.uniform(0.0, move.duration))


# ---------------------------------------------------------------------------- quintic

def test_quintic_from_rest_is_the_paper_profile():
    t = np.linspace(0.0, ref_model.T_MOVE, 2001)
    move = plan_quintic(P1, ZERO, ZERO, P2, duration=ref_model.T_MOVE)
    expected = ref_model.test_move(t)
    for got, want in zip(move.at(t), expected):
        np.testing.assert_allclose(got, want, rtol=0, atol=1e-14)
    assert move.duration == ref_model.T_MOVE


@pytest.mark.parametrize('seed', range(5))
def test_quintic_boundary_conditions_exact(seed):
    rng = np.random.default_rng(seed)
    q0, qd0, qdd0 = rng.uniform(0.5, 1.0, 3), rng.uniform(-0.2, 0.2, 3), rng.uniform(-1, 1, 3)
    goal, duration = rng.uniform(0.5, 1.0, 3), rng.uniform(0.5, 5.0)
    move = plan_quintic(q0, qd0, qdd0, goal, duration=duration)
    for got, want in zip(move.at(0.0), (q0, qd0, qdd0)):
        assert np.array_equal(got, want)
    for got, want in zip(move.at(duration), (goal, ZERO, ZERO)):
        assert np.array_equal(got, want)
    # the polynomial itself meets them (not only the ends' special case): 1 ns inside
    for t, want in ((1e-9, (q0, qd0, qdd0)), (duration - 1e-9, (goal, ZERO, ZERO))):
        for got, w in zip(move.at(t), want):
            np.testing.assert_allclose(got, w, rtol=0, atol=1e-7)
    # and qd, qdd are the derivatives of q (central differences)
    t, (q, qd, qdd) = sampled(move, dt=1e-4)
    h = t[1] - t[0]
    np.testing.assert_allclose((q[2:] - q[:-2]) / (2 * h), qd[1:-1], rtol=0, atol=1e-6)
    np.testing.assert_allclose((qd[2:] - qd[:-2]) / (2 * h), qdd[1:-1], rtol=0, atol=1e-5)
    # held at rest after the end
    for got, want in zip(move.at(duration + 3.0), (goal, ZERO, ZERO)):
        assert np.array_equal(got, want)


def test_quintic_shortest_from_rest_meets_a_limit():
    move = plan_quintic(P1, ZERO, ZERO, P2, max_velocity=VMAX, max_acceleration=AMAX)
    _, (_, qd, qdd) = sampled(move)
    assert np.all(np.abs(qd) <= VMAX + TOL) and np.all(np.abs(qdd) <= AMAX + TOL)
    # the paper's peaks 15/8 dq / T and 10/sqrt(3) dq / T^2: one of them is the limit
    dq = np.abs(P2 - P1)
    tight = np.concatenate([15 / 8 * dq / move.duration / VMAX,
                            10 / math.sqrt(3) * dq / move.duration ** 2 / AMAX])
    assert tight.max() == pytest.approx(1.0, abs=1e-12)
    with pytest.raises(TrajectoryError, match='limit of axis'):
        plan_quintic(P1, ZERO, ZERO, P2, duration=0.999 * move.duration,
                     max_velocity=VMAX, max_acceleration=AMAX)


@pytest.mark.parametrize('seed', range(6))
def test_quintic_shortest_from_a_moving_start(seed):
    """From a state with room to the limits (a quintic's own shape cannot always bend away
    from a limit it starts on: test_quintic_refusals)."""
    rng = np.random.default_rng(100 + seed)
    q0, qd0, qdd0 = random_start(rng, scale=0.5)
    goal = P2 + rng.uniform(-0.2, 0.2, 3)
    move = plan_quintic(q0, qd0, qdd0, goal, max_velocity=VMAX, max_acceleration=AMAX)
    _, (_, qd, qdd) = sampled(move, dt=1e-4)
    assert np.all(np.abs(qd) <= VMAX + TOL) and np.all(np.abs(qdd) <= AMAX + TOL)
    # shortest: a little shorter breaks a limit
    with pytest.raises(TrajectoryError, match='limit of axis'):
        plan_quintic(q0, qd0, qdd0, goal, duration=move.duration * (1 - 1e-6),
                     max_velocity=VMAX, max_acceleration=AMAX)


@pytest.mark.parametrize('seed', range(4))
def test_quintic_peaks_are_the_sampled_maxima(seed):
    rng = np.random.default_rng(300 + seed)
    move = plan_quintic(rng.uniform(0.5, 1, 3), rng.uniform(-0.3, 0.3, 3),
                        rng.uniform(-2, 2, 3), rng.uniform(0.5, 1, 3),
                        duration=rng.uniform(0.2, 3.0))
    _, (_, qd, qdd) = sampled(move, dt=move.duration / 20000)
    for peak, values in ((move.peak_velocity, qd), (move.peak_acceleration, qdd)):
        top = np.abs(values).max(0)
        assert np.all(peak >= top - 1e-15) and np.all(peak <= top * (1 + 1e-6))


def test_quintic_refusals():
    with pytest.raises(TrajectoryError, match='velocity limit of axis a'):
        plan_quintic(P1, ZERO, ZERO, P2, duration=0.5, max_velocity=VMAX,
                     max_acceleration=100.0)
    with pytest.raises(TrajectoryError, match='start velocity .* beyond the limits'):
        plan_quintic(P1, [0.5, 0, 0], ZERO, P2, max_velocity=VMAX, max_acceleration=AMAX)
    with pytest.raises(TrajectoryError, match='no quintic duration .* keeps within'):
        plan_quintic(P1, [0.1, 0.09, -0.1], [-0.6, -0.8, 0.6], P2, max_velocity=VMAX,
                     max_acceleration=AMAX)        # on the acceleration limit of axis b
    with pytest.raises(TrajectoryError, match='max_velocity: every axis limit'):
        plan_quintic(P1, ZERO, ZERO, P2, max_velocity=[0.1, 0.0, 0.1], max_acceleration=AMAX)
    with pytest.raises(TrajectoryError, match='needs max_velocity'):
        plan_quintic(P1, ZERO, ZERO, P2)
    with pytest.raises(TrajectoryError, match='duration must be finite'):
        plan_quintic(P1, ZERO, ZERO, P2, duration=-1.0)
    with pytest.raises(StateError, match='goal'):
        plan_quintic(P1, ZERO, ZERO, [0.9, math.nan, 0.7], duration=1.0)


def test_quintic_to_the_start_takes_no_time():
    move = plan_quintic(P1, ZERO, ZERO, P1, max_velocity=VMAX, max_acceleration=AMAX)
    assert move.duration == 0.0
    q, qd, qdd = move.at([0.0, 1.0])
    assert np.array_equal(q, [P1, P1]) and not qd.any() and not qdd.any()


# ---------------------------------------------------------------------------- ruckig

def assert_within_limits(move, vmax, amax, jmax, dt=1e-4):
    _, (_, qd, qdd) = sampled(move, dt)
    assert np.all(np.abs(qd) <= vmax + TOL), np.abs(qd).max(0)
    assert np.all(np.abs(qdd) <= amax + TOL), np.abs(qdd).max(0)
    jerk = np.diff(qdd, axis=0) / dt   # qdd is piecewise linear: a mean of the jerks
    assert np.all(np.abs(jerk) <= jmax + TOL), np.abs(jerk).max(0)


def test_ruckig_from_rest_limits_straight_line_and_ends():
    move = plan_ruckig(P1, ZERO, ZERO, P2, VMAX, AMAX, JMAX)
    assert_within_limits(move, VMAX, AMAX, JMAX)
    t, (q, qd, qdd) = sampled(move)
    # a straight line in joint space: q - P1 is a multiple of P2 - P1 all along
    delta = P2 - P1
    along = (q - P1) @ delta / (delta @ delta)
    np.testing.assert_allclose(q, P1 + along[:, None] * delta, rtol=0, atol=1e-12)
    assert np.all(np.diff(along) >= -1e-15)
    # every axis moves until the end, where all arrive together at rest
    before = move.at(move.duration * (1 - 1e-3))[1]
    assert np.all(np.abs(before) > 0)
    for got, want in zip(move.at(move.duration), (P2, ZERO, ZERO)):
        assert np.array_equal(got, want)
    np.testing.assert_allclose(q[-2], P2, rtol=0, atol=1e-9)
    for got, want in zip(move.at(0.0), (P1, ZERO, ZERO)):
        np.testing.assert_allclose(got, want, rtol=0, atol=1e-15)
    # time-optimal: the binding axis reaches one of its limits
    peaks = np.concatenate([np.abs(qd).max(0) / VMAX, np.abs(qdd).max(0) / AMAX])
    assert peaks.max() == pytest.approx(1.0, abs=1e-6)


@pytest.mark.parametrize('seed', range(6))
def test_ruckig_from_a_moving_start(seed):
    rng = np.random.default_rng(200 + seed)
    start = random_start(rng)
    goal = P1 + rng.uniform(-0.15, 0.15, 3)
    move = plan_ruckig(*start, goal, VMAX, AMAX, JMAX)
    assert_within_limits(move, VMAX, AMAX, JMAX)
    for got, want in zip(move.at(0.0), start):
        np.testing.assert_allclose(got, want, rtol=0, atol=1e-12)
    for got, want in zip(move.at(move.duration), (goal, ZERO, ZERO)):
        assert np.array_equal(got, want)
    # synchronized: no axis has arrived before the others (each still off its goal)
    q = move.at(move.duration * 0.9)[0]
    moving = np.abs(goal - start[0]) > 1e-3
    assert np.all(np.abs(q - goal)[moving] > 0)
    # speed_bound bounds the speed that check_path relies on
    _, (_, qd, _) = sampled(move, 1e-3)
    assert np.linalg.norm(qd, axis=1).max() <= move.speed_bound + TOL


def test_ruckig_replan_mid_move_is_continuous():
    first = plan_ruckig(P1, ZERO, ZERO, P2, VMAX, AMAX, JMAX)
    t_switch = 0.4 * first.duration
    state = first.at(t_switch)
    second = plan_ruckig(*state, P1 + [0.1, -0.1, 0.05], VMAX, AMAX, JMAX)
    for got, want in zip(second.at(0.0), state):
        np.testing.assert_allclose(got, want, rtol=0, atol=1e-12)
    # the stream across the switch, sampled every dt: steps bounded by the limits
    dt = 1e-4
    t = np.arange(0.0, t_switch + second.duration, dt)
    before = t < t_switch
    q, qd, qdd = (np.where(before[:, None], a, b) for a, b in
                  zip(first.at(t), second.at(t - t_switch)))
    assert np.all(np.abs(np.diff(q, axis=0)) <= VMAX * dt + TOL)
    assert np.all(np.abs(np.diff(qd, axis=0)) <= AMAX * dt + TOL)
    assert np.all(np.abs(np.diff(qdd, axis=0)) <= JMAX * dt + TOL)
    assert_within_limits(second, VMAX, AMAX, JMAX)


def test_ruckig_failures_are_trajectory_errors():
    with pytest.raises(TrajectoryError, match='max_jerk: every axis limit'):
        plan_ruckig(P1, ZERO, ZERO, P2, VMAX, AMAX, [1.0, -1.0, 1.0])
    with pytest.raises(TrajectoryError, match='ruckig refused the move'):  # RuckigError
        plan_ruckig(P1, ZERO, ZERO, P2, 1e-300, AMAX, JMAX)
    with pytest.raises(TrajectoryError, match="longer than Ruckig's 7000 s"):  # ValueError
        plan_ruckig(P1, ZERO, ZERO, P2, 1e-5, AMAX, JMAX)
    with pytest.raises(StateError, match='start_qd'):
        plan_ruckig(P1, [0.0, math.inf, 0.0], ZERO, P2, VMAX, AMAX, JMAX)
    with pytest.raises(StateError, match='goal: expected shape'):
        plan_ruckig(P1, ZERO, ZERO, [0.9, 0.9], VMAX, AMAX, JMAX)
    assert issubclass(TrajectoryError, ValueError)


def test_ruckig_holds_the_goal_and_clips_negative_times():
    move = plan_ruckig(P1, ZERO, ZERO, P2, VMAX, AMAX, JMAX)
    q, qd, qdd = move.at([-1.0, move.duration + 10.0])
    np.testing.assert_allclose(q[0], P1, atol=1e-15)
    assert np.array_equal(q[1], P2) and not qd[1].any() and not qdd[1].any()
    assert move.at(1.0)[0].shape == (3,) and move.at(np.zeros((4, 2)))[0].shape == (4, 2, 3)


@pytest.mark.parametrize('plan', ['quintic', 'ruckig'])
def test_one_time_and_many_times_evaluate_alike(plan):
    start = (P1, np.array([0.01, 0.02, -0.03]), np.array([0.1, -0.2, 0.3]))
    move = (plan_quintic(*start, P2, duration=3.0) if plan == 'quintic'
            else plan_ruckig(*start, P2, 1.0, 1.0, 1.0))
    t = np.concatenate([[-1.0, 0.0], np.linspace(0.0, move.duration, 501),
                        [move.duration + 1.0]])
    for many, one in zip(move.at(t), zip(*(move.at(float(ti)) for ti in t))):
        assert np.array_equal(many, np.array(one))


# ---------------------------------------------------------------------------- workspace

def test_path_spacing_is_below_the_margin_band():
    params = RobotParams()
    # stretched arm: rho from l2 + l3 = 1.26 m down to where |sin phi2| = margin
    l2 = l3 = 0.63
    band = l2 + l3 - math.sqrt(l2 ** 2 + l3 ** 2 + 2 * l2 * l3 * math.sqrt(1 - 0.1 ** 2))
    assert path_spacing(params) == pytest.approx(band / 2)
    assert path_spacing(params) <= DEFAULT_SPACING


@pytest.mark.parametrize('plan', ['quintic', 'ruckig'])
def test_check_path_accepts_the_paper_move_at_fine_spacing(plan):
    params = RobotParams()
    move = (plan_quintic(P1, ZERO, ZERO, P2, duration=10.0) if plan == 'quintic'
            else plan_ruckig(P1, ZERO, ZERO, P2, VMAX, AMAX, JMAX))
    times = check_path(params, move)
    assert times[0] == 0.0 and times[-1] == move.duration
    steps = np.linalg.norm(np.diff(move.at(times)[0], axis=0), axis=1)
    assert steps.max() <= path_spacing(params)
    assert in_workspace(params, move.at(times)[0]).all()


@pytest.mark.parametrize('goal, error, arm', [
    ((1.6, 0.8, 0.9), SingularityError, 'arm b'),          # E_a too far: arm b stretched
    ((0.7, 0.8, 1.7), SingularityError, 'arm a'),
])
def test_check_path_refuses_at_the_first_failing_point(goal, error, arm):
    params = RobotParams()
    move = plan_ruckig(P1, ZERO, ZERO, goal, VMAX, AMAX, JMAX)
    with pytest.raises(error, match=rf'path at t=\S+ s of \S+ s: {arm}: .* at q=') as info:
        check_path(params, move)
    t_fail = info.value.time
    np.testing.assert_allclose(info.value.q, move.at(t_fail)[0], rtol=0, atol=1e-15)
    assert not in_workspace(params, info.value.q)[0]
    # every sample before it is in the workspace, by the reference geometry
    spacing = path_spacing(params)
    t = np.linspace(0.0, move.duration, int(math.ceil(
        move.duration * move.speed_bound / spacing)) + 1)
    assert in_workspace(params, move.at(t[t < t_fail])[0]).all()


def test_check_path_catches_a_dip_out_and_back_in():
    """A straight line passing 0.5 mm inside the folded band of arm a (rho_a near 0 at
    q_b = q_c = 0.2 m), both ends well inside the workspace."""
    params = RobotParams()
    l2 = l3 = 0.63
    edge = math.sqrt(l2 ** 2 + l3 ** 2 - 2 * l2 * l3 * math.sqrt(1 - 0.1 ** 2))  # rho_a
    miss = edge - 5e-4                        # closest approach of the line to the axis
    side = np.array([0.0, 1.0, -1.0]) / math.sqrt(2)
    along = np.array([0.0, 1.0, 1.0]) / math.sqrt(2)
    centre = np.array([0.7, 0.2, 0.2]) + miss * side
    start, goal = centre + 0.2 * along, centre - 0.2 * along
    assert in_workspace(params, np.array([start, goal])).all()
    move = plan_quintic(start, ZERO, ZERO, goal, duration=2.0)
    dip = ~in_workspace(params, move.at(np.linspace(0, 2.0, 200001))[0])
    assert 0 < dip.mean() < 0.1      # it does dip out, briefly
    with pytest.raises(SingularityError, match='arm a: .*folded'):
        check_path(params, move)


def test_check_path_out_of_reach_start():
    params = RobotParams()
    move = plan_quintic([0.7, 0.8, 2.5], ZERO, ZERO, P2, duration=1.0)
    with pytest.raises(OutOfReachError, match=r'path at t=0.0000 s .*out of reach') as info:
        check_path(params, move)
    assert info.value.time == 0.0 and isinstance(info.value, WorkspaceError)
