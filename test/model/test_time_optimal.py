"""isoglide_ros.planning.time_optimal: the time-optimal timing of the straight path within
the drive limits.

The references are independent of the planner: the model's forces at the sampled states
(every limit at every sample, 1 kHz to 200 kHz), TOPP-RA (toppra, test/model/
toppra_reference.py) for the duration, the closed-form bang-bang timing of a robot whose
arms weigh nothing (a double integrator with gravity), the time scaling argument (a faster
uniform scaling of a time-optimal move breaks a limit) and the reference geometry for the
workspace.
"""

import dataclasses
import math

import numpy as np
import pytest

import reference as ref_model
from isoglide_ros.errors import (
    OutOfReachError, SingularityError, StateError, TrajectoryError, WorkspaceError)
from isoglide_ros.planning.feedforward import check_move, model_forces
from isoglide_ros.model.params import ArmParams, LinkParams, RobotParams, with_arms
from isoglide_ros.planning.time_optimal import plan_time_optimal
from isoglide_ros.planning.trajectory import check_path
from toppra_reference import ToppraMove

P1, P2 = ref_model.P1, ref_model.P2
ZERO = np.zeros(3)
TOL = 1e-9                                  # what feedforward.check_move allows over a limit
Z_START, Z_GOAL = np.array([0.8, 0.9, 1.0]), np.array([0.8, 0.9, 0.55])
DIAGONAL = np.array([0.6, 0.7, 0.6]), np.array([1.0, 1.1, 1.0])


def robot(force_limit=300.0, velocity_limit=2.0, params=None, **friction):
    """`params` (default robot) with these drive ratings and friction on every arm."""
    return with_arms(params or RobotParams(), drive={'force_limit': force_limit,
                                                     'velocity_limit': velocity_limit},
                     friction=friction)


def light_robot(force_limit, velocity_limit=2.0, **friction):
    """Arms of 1e-4 kg and no inertia: F = m4 (q_ddot - g) to 1e-4, a double integrator."""
    link = LinkParams(mass=1e-4, inertia=0.0)
    params = RobotParams(**{name: ArmParams(slider_mass=1e-4, link2=link, link3=link,
                                            elbow=elbow)
                            for name, elbow in (('arm_a', -1), ('arm_b', 1), ('arm_c', 1))})
    return robot(force_limit, velocity_limit, params, **friction)


def samples(move, rate):
    """Times (N,) at `rate` [Hz], ends included, and (q, qd, qdd) (N, 3) there."""
    t = np.linspace(0.0, move.duration, int(math.ceil(move.duration * rate)) + 1)
    return t, move.at(t)


def worst(params, move, rate, max_velocity=None, max_acceleration=None):
    """The largest ratio to its limit over samples at `rate`: force (full model), velocity
    (drive and kinematic), acceleration (kinematic, if given)."""
    _, (q, qd, qdd) = samples(move, rate)
    forces = model_forces(params, 'full', q, qd, qdd)
    ratios = [np.abs(forces) / np.array(params.force_limits),
              np.abs(qd) / np.array(params.velocity_limits)]
    if max_velocity is not None:
        ratios.append(np.abs(qd) / max_velocity)
    if max_acceleration is not None:
        ratios.append(np.abs(qdd) / max_acceleration)
    return max(float(np.max(r)) for r in ratios)


CASES = {
    'paper move 300 N': (robot(300.0), P1, P2),
    'along Z 450 N': (robot(450.0), Z_START, Z_GOAL),
    'diagonal 600 N': (robot(600.0), *DIAGONAL),
    'P2 -> P1 friction': (robot(300.0, coulomb=20.0, viscous=30.0), P2, P1),
    'along Z viscous': (robot(400.0, viscous=80.0), Z_GOAL, Z_START),
}


@pytest.mark.parametrize('case', CASES)
def test_every_limit_at_every_sample(case):
    """Force (the full model at the sampled state, friction included) and velocity within
    the drive limits at 1 kHz, 10 kHz and 200 kHz (between the 10 kHz samples), and the
    node's acceptance check passes."""
    params, start, goal = CASES[case]
    move = plan_time_optimal(params, start, ZERO, ZERO, goal)
    for rate in (1e3, 1e4, 2e5):
        assert worst(params, move, rate) <= 1 + TOL, rate
    check_move(params, move)
    # and it is a time-optimal move: some limit is met (to 2 %) almost all the time (the
    # slack: u is constant on a segment while the forces vary, and with viscous friction
    # its help is counted by a chord, a few percent short)
    t, (q, qd, qdd) = samples(move, 1e4)
    forces = model_forces(params, 'full', q, qd, qdd)
    at_limit = ((np.abs(forces) >= 0.98 * np.array(params.force_limits)).any(axis=1)
                | (np.abs(qd) >= 0.98 * np.array(params.velocity_limits)).any(axis=1))
    assert at_limit.mean() > 0.95


def test_random_robots_keep_every_limit(rng, make_robot, make_states, to_params):
    """Random robots (masses, lengths, offsets, elbows, gravity in any direction), random
    drives, friction and short moves, from rest or moving: every plan keeps every limit at
    20 kHz, starts at the given state and ends exactly at the goal, at rest."""
    from isoglide_ros.model.dynamics import gravity_forces
    planned = 0
    for _ in range(12):
        ref = make_robot(rng)
        base = to_params(ref)
        start = make_states(rng, ref, 1, clearance=0.1)[0]
        goal = start + rng.uniform(-0.15, 0.15, 3)
        try:
            hold = np.abs(gravity_forces(base, np.vstack([start, goal]))).max()
        except WorkspaceError:
            continue
        params = robot(float(hold * rng.uniform(1.2, 4.0) + 20), float(rng.uniform(0.3, 3)),
                       base, coulomb=float(rng.choice([0, rng.uniform(0, 20)])),
                       viscous=float(rng.choice([0, rng.uniform(0, 50)])))
        qd0 = ZERO if rng.random() < 0.5 else rng.uniform(-0.3, 0.3, 3)
        move = plan_time_optimal(params, start, qd0, ZERO, goal)
        assert worst(params, move, 2e4) <= 1 + TOL
        q, qd, _ = move.at(0.0)
        assert np.array_equal(q, start) and np.array_equal(qd, qd0)
        q, qd, _ = move.at(move.duration)
        assert np.array_equal(q, goal) and not qd.any()
        planned += 1
    assert planned >= 8


def test_a_pass_that_lands_on_the_goal_keeps_its_friction_lines(monkeypatch):
    """The forward pass ends at x = 0 up to rounding; here (a 1.07 m move found by a
    random search, friction on 600 N drives) it came out at -1e-21, read as leaving the
    range of the fitted friction lines: the pass fell back to three tables and then to the
    one without friction's help, a move 0.24 % slower (17 of 200 random moves fell back).
    From rest the fitted lines hold on the whole line."""
    import isoglide_ros.planning.line_timing as line_timing
    modes = []
    prepare = line_timing.Line.prepare

    def recording(line, braking=False, fallback=False, slow_only=False):
        modes.append((fallback, slow_only))
        return prepare(line, braking, fallback, slow_only)

    monkeypatch.setattr(line_timing.Line, 'prepare', recording)
    start = np.array([float.fromhex(v) for v in (
        '0x1.25c9d28f26338p+0', '0x1.c1f326ceaf4aap-1', '0x1.b94ae0432f71fp-2')])
    goal = np.array([float.fromhex(v) for v in (
        '0x1.7788afa4937e8p-1', '0x1.7651519b6721bp-2', '0x1.444a853f70633p+0')])
    params = robot(600.0, coulomb=20.0, viscous=30.0)
    move = plan_time_optimal(params, start, ZERO, ZERO, goal)
    assert modes == [(False, False), (False, False)]       # the coarse and the fine pass
    assert worst(params, move, 2e4) <= 1 + TOL


def test_kinematic_limits_are_kept_too():
    params = robot(600.0)
    vmax, amax = np.array([0.5, 0.4, 0.6]), np.array([4.0, 3.0, 5.0])
    move = plan_time_optimal(params, P1, ZERO, ZERO, P2, max_velocity=vmax,
                             max_acceleration=amax)
    assert worst(params, move, 2e4, vmax, amax) <= 1 + TOL
    _, (_, qd, qdd) = samples(move, 2e4)
    assert np.max(np.abs(qd) / vmax) > 0.999 and np.max(np.abs(qdd) / amax) > 0.999


COULOMB_CASES = {   # TOPP-RA's constraint takes Coulomb friction (coulomb sign(s_dot delta))
    'paper move 300 N, Coulomb 25 N': (robot(300.0, coulomb=25.0), P1, P2),
    'along Z 450 N, Coulomb 40 N': (robot(450.0, coulomb=40.0), Z_START, Z_GOAL),
}


@pytest.mark.parametrize('case', ['paper move 300 N', 'along Z 450 N', 'diagonal 600 N',
                                  *COULOMB_CASES])
def test_not_slower_than_toppra(case):
    """Within 1 % of TOPP-RA's duration (its discretized solution, 400 grid segments),
    without friction and with Coulomb friction."""
    params, start, goal = {**CASES, **COULOMB_CASES}[case]
    ours = plan_time_optimal(params, start, ZERO, ZERO, goal).duration
    theirs = ToppraMove(params, start, goal, segments=400).duration
    assert ours <= 1.01 * theirs
    assert ours >= 0.99 * theirs        # and not suspiciously faster


def bang_bang_duration(params, delta, coulomb=0.0):
    """Closed-form time-optimal duration of q0 + s delta for F = m4 (delta s_ddot - g) +
    coulomb sign(delta) (moving), |F| <= limit, |delta s_dot| <= velocity limit: constant
    maximal acceleration, cruise at the speed limit if it is reached, constant maximal
    deceleration."""
    m4, g = params.platform.mass, np.array(params.gravity)
    limit, vmax = np.array(params.force_limits), np.array(params.velocity_limits)
    moving = delta != 0
    d, sign = delta[moving], np.sign(delta[moving])
    friction = coulomb * sign
    # m4 d u - m4 g + friction in [-limit, limit]
    bounds = np.stack([(-limit[moving] + m4 * g[moving] - friction) / (m4 * d),
                       (limit[moving] + m4 * g[moving] - friction) / (m4 * d)])
    up, down = np.min(np.max(bounds, 0)), -np.max(np.min(bounds, 0))
    top = np.min(vmax[moving] / np.abs(d))
    peak = math.sqrt(2 * up * down / (up + down))
    if peak <= top:
        return peak / up + peak / down
    return top / up + top / down + (1 - top ** 2 / (2 * up) - top ** 2 / (2 * down)) / top


@pytest.mark.parametrize('limit, velocity, goal', [
    (300.0, 2.0, P2), (300.0, 0.5, P2), (120.0, 2.0, Z_GOAL), (200.0, 2.0, (0.8, 0.9, 1.2))])
def test_closed_form_bang_bang_of_a_double_integrator(limit, velocity, goal):
    """With weightless arms the forces are m4 (q_ddot - g): the time-optimal move is a
    trapezoid (or triangle) in path speed, its duration in closed form."""
    params = light_robot(limit, velocity)
    start = P1 if np.shape(goal) == (3,) and goal is P2 else Z_START
    delta = np.asarray(goal) - start
    move = plan_time_optimal(params, start, ZERO, ZERO, goal)
    assert move.duration == pytest.approx(bang_bang_duration(params, delta), rel=2e-4)
    assert worst(params, move, 1e4) <= 1 + TOL


def test_closed_form_bang_bang_with_coulomb_friction():
    """Coulomb friction (band 1 mm/s) hinders the acceleration and helps the braking; the
    planner counts on it except within a few bands of rest."""
    params = light_robot(120.0, coulomb=15.0)
    move = plan_time_optimal(params, Z_START, ZERO, ZERO, Z_GOAL)
    expected = bang_bang_duration(params, Z_GOAL - Z_START, coulomb=15.0)
    assert move.duration == pytest.approx(expected, rel=1e-3)
    assert worst(params, move, 2e4) <= 1 + TOL
    assert bang_bang_duration(params, Z_GOAL - Z_START) != pytest.approx(expected, rel=1e-2)


@pytest.mark.parametrize('case', ['along Z 450 N', 'P2 -> P1 friction'])
def test_any_faster_time_scaling_breaks_a_limit(case):
    """q(k t) for k > 1 has k times the velocity and k^2 times the acceleration: were there
    slack, a uniformly faster move would keep the limits. 0.2 % faster breaks them."""
    params, start, goal = CASES[case]
    move = plan_time_optimal(params, start, ZERO, ZERO, goal)
    k = 1.002
    t, (q, qd, qdd) = samples(move, 1e4)
    forces = model_forces(params, 'full', q, k * qd, k * k * qdd)
    over = max(np.max(np.abs(forces) / np.array(params.force_limits)),
               np.max(np.abs(k * qd) / np.array(params.velocity_limits)))
    assert over > 1 + 1e-4


def test_boundary_conditions_and_exact_ends():
    params = robot(300.0)
    move = plan_time_optimal(params, P1, ZERO, ZERO, P2)
    q, qd, qdd = move.at(0.0)
    assert np.array_equal(q, P1) and not qd.any()
    q, qd, qdd = move.at(move.duration)
    assert np.array_equal(q, P2) and not qd.any() and not qdd.any()
    for t in (-1.0, move.duration + 1.0):      # clipped: the start before, the goal after
        q, qd, _ = move.at(t)
        assert np.array_equal(q, P1 if t < 0 else P2) and not qd.any()
    q, qd, _ = move.at(np.array([-1.0, 0.0, move.duration, 5.0]))
    assert np.array_equal(q, [P1, P1, P2, P2]) and not qd.any()
    # the last samples before the end approach the goal at rest
    q, qd, _ = move.at(move.duration - 1e-6)
    assert np.abs(q - P2).max() < 1e-9 and np.abs(qd).max() < 1e-2
    assert np.array_equal(move.goal, P2) and np.array_equal(move.start[0], P1)


def test_one_time_and_many_times_evaluate_alike():
    params = robot(450.0, coulomb=10.0)
    move = plan_time_optimal(params, P1, ZERO, ZERO, P2)
    t = np.random.default_rng(3).uniform(-0.1, move.duration + 0.1, 300)
    batch = move.at(t)
    for i, ti in enumerate(t.tolist()):
        for got, want in zip(move.at(ti), batch):
            np.testing.assert_allclose(got, want[i], rtol=0, atol=1e-15)
    assert move.at(np.array([[0.1, 0.2]]))[0].shape == (1, 2, 3)


def test_position_and_velocity_are_continuous():
    """Between samples 5 us apart q moves by at most |qd|max h + |qdd|max h^2 / 2 and qd by
    |qdd|max h: no jump anywhere (q_ddot may step)."""
    params = robot(300.0, coulomb=20.0, viscous=30.0)
    move = plan_time_optimal(params, P1, ZERO, ZERO, P2)
    t, (q, qd, qdd) = samples(move, 2e5)
    h = np.diff(t)[:, None]
    vmax, amax = np.abs(qd).max(axis=0), np.abs(qdd).max(axis=0)
    assert np.all(np.abs(np.diff(q, axis=0)) <= vmax * h + amax * h * h / 2 + 1e-15)
    assert np.all(np.abs(np.diff(qd, axis=0)) <= amax * h * (1 + 1e-9) + 1e-15)
    assert move.speed_bound >= np.linalg.norm(qd, axis=1).max()


def test_straight_line_in_joint_space():
    params = robot(450.0)
    move = plan_time_optimal(params, DIAGONAL[0], ZERO, ZERO, DIAGONAL[1])
    _, (q, qd, qdd) = samples(move, 1e4)
    direction = (DIAGONAL[1] - DIAGONAL[0]) / np.linalg.norm(DIAGONAL[1] - DIAGONAL[0])
    off = (q - DIAGONAL[0]) - np.outer((q - DIAGONAL[0]) @ direction, direction)
    assert np.abs(off).max() < 1e-12
    assert np.all(qd @ direction >= -1e-12)     # never backwards


# ------------------------------------------------------------------------------- replan

def mid_move(params, t, start=P1, goal=P2):
    move = plan_time_optimal(params, start, ZERO, ZERO, goal)
    return move, move.at(t)


def assert_continuous_at_the_start(move, q0, qd0):
    """at(0) is the given state exactly, and just after it (0+: 1 ps, 1 ns) q and qd leave
    it as the planned acceleration makes them: no jump at the replan."""
    q, qd, _ = move.at(0.0)
    assert np.array_equal(q, q0) and np.array_equal(qd, qd0)
    for h in (1e-12, 1e-9):
        q, qd, qdd = move.at(h)
        assert np.abs(qdd).max() > 0.1                  # it brakes or accelerates there
        np.testing.assert_allclose(qd, qd0 + qdd * h, rtol=0, atol=1e-14)
        np.testing.assert_allclose(q, q0 + qd0 * h + qdd * h * h / 2, rtol=0, atol=1e-14)


@pytest.mark.parametrize('friction', [{}, {'coulomb': 20.0, 'viscous': 30.0}])
@pytest.mark.parametrize('when', [0.05, 0.2, 0.45])
def test_new_goal_mid_move_brakes_then_goes(friction, when):
    """A goal off the line: brake along the current velocity to rest, then straight to the
    goal. q and qd continuous at the switch, every limit kept, the new goal reached."""
    params = robot(300.0, **friction)
    old, state = mid_move(params, when)
    goal = np.array([0.8, 0.9, 0.75])
    new = plan_time_optimal(params, *state, goal)
    assert_continuous_at_the_start(new, *state[:2])
    assert worst(params, new, 2e4) <= 1 + TOL
    check_move(params, new)
    assert np.array_equal(new.at(new.duration)[0], goal)
    assert 0 < new.braking < new.duration
    # the braking runs along the old line, at its end the robot is at rest
    t, (qb, qdb, _) = samples(new, 1e4)
    braking = t < new.braking
    direction = state[1] / np.linalg.norm(state[1])
    assert np.all(qdb[braking] @ direction >= -1e-12)
    off = qdb[braking] - np.outer(qdb[braking] @ direction, direction)
    assert np.abs(off).max() < 1e-9
    assert np.abs(new.at(new.braking)[1]).max() < 1e-9
    # braking takes no longer than the old move's own deceleration from a faster state
    assert new.braking <= old.duration + 1e-9


def test_same_goal_mid_move_carries_on():
    """The goal again during the acceleration: the move goes on along its line, no
    braking, the same arrival."""
    params = robot(300.0)
    old, state = mid_move(params, 0.05)
    new = plan_time_optimal(params, *state, P2)
    assert new.braking == 0.0
    assert_continuous_at_the_start(new, *state[:2])
    assert 0.05 + new.duration == pytest.approx(old.duration, rel=1e-4)
    t, (q, qd, _) = samples(new, 1e3)
    np.testing.assert_allclose(q, old.at(t + 0.05)[0], rtol=0, atol=1e-5)
    assert worst(params, new, 1e4) <= 1 + TOL


def test_moving_start_in_any_direction():
    """A start velocity along no line to anything: braked along its own direction."""
    params = robot(450.0)
    qd0 = np.array([0.5, -0.3, 0.2])
    new = plan_time_optimal(params, P1, qd0, ZERO, P2)
    assert new.braking > 0
    assert_continuous_at_the_start(new, P1, qd0)
    assert worst(params, new, 2e4) <= 1 + TOL
    check_move(params, new)
    assert np.array_equal(new.at(new.duration)[0], P2)


@pytest.mark.parametrize('speed', [1e-200, 1e-13])
def test_start_slower_than_a_trillionth_of_the_limit_is_at_rest(speed):
    """|q_dot| = 1e-200 m/s squared underflows: it read as a braking along qd0 / 0 (NaN)
    and was refused with 'qdd[0]: must be finite'. Within 1e-12 of the velocity limit
    (2e-12 m/s) the start is at rest: the move from rest, at(0) still the given state."""
    params = robot(300.0)
    qd0 = speed * np.array([1.0, -1.0, 0.3])
    with np.errstate(all='raise'):
        move = plan_time_optimal(params, P1, qd0, ZERO, P2)
    rest = plan_time_optimal(params, P1, ZERO, ZERO, P2)
    assert move.braking == 0.0 and move.duration == rest.duration
    q, qd, _ = move.at(0.0)
    assert np.array_equal(q, P1) and np.array_equal(qd, qd0)
    assert np.array_equal(move.at(0.1)[1], rest.at(0.1)[1])
    assert worst(params, move, 1e4) <= 1 + TOL


def test_slow_start_above_that_brakes_first():
    """1e-9 m/s is a motion: braked along it to rest (in 4e-11 s), then the move."""
    params = robot(300.0)
    qd0 = np.array([0.0, 0.0, 1e-9])
    move = plan_time_optimal(params, P1, qd0, ZERO, P2)
    assert 0 < move.braking < 1e-9
    assert np.array_equal(move.at(0.0)[1], qd0)
    assert worst(params, move, 2e4) <= 1 + TOL
    check_move(params, move)


def test_moving_start_beyond_the_velocity_limit_is_refused():
    params = robot(300.0, velocity_limit=0.5)
    with pytest.raises(TrajectoryError, match='start velocity of axis b 0.6 m/s is beyond'):
        plan_time_optimal(params, P1, [0.1, 0.6, 0.0], ZERO, P2)


def test_braking_out_of_the_workspace_is_refused():
    """Near the edge of the workspace (singularity margin 0.5: arm a's limit is 4.6 cm above
    the start), moving up: from 1.3 m/s the braking stops inside, from 1.5 m/s it would
    leave; refused with the first failing point (a node would keep its current move)."""
    params = dataclasses.replace(robot(400.0), singularity_margin=0.5)
    edge = np.array([0.8, 0.9, 1.15])
    move = plan_time_optimal(params, edge, [0.0, 0.0, 1.3], ZERO, P2)
    check_move(params, move)
    assert 1.18 < move.at(move.braking)[0][2] < 1.196
    with pytest.raises(SingularityError, match=r'braking line .* at s=\S+: arm a: too close'
                                               r'.* stretched') as info:
        plan_time_optimal(params, edge, [0.0, 0.0, 1.5], ZERO, P2)
    reach, sin2 = ref_model.arm_status(ref_model.from_params(params), info.value.q[None])
    assert np.all(reach > 0) and np.abs(sin2).min() < 0.5
    # close to a stretched arm (margin 0.1) the dynamics outgrow the drives first
    with pytest.raises(TrajectoryError, match=r'the drives cannot brake along the start '
                                              r'velocity at s=\S+ of the braking line, '
                                              r'q=\[0.8, 0.9, 1.2[345]'):
        plan_time_optimal(robot(400.0), [0.8, 0.9, 1.2], [0.0, 0.0, 1.9], ZERO, P2)


# ----------------------------------------------------------------------------- refusals

def test_goal_the_drives_cannot_hold_is_refused():
    params = robot(200.0)                    # gravity alone needs ~250 N on axis c
    with pytest.raises(TrajectoryError, match=r'start q=.*holding it needs 248.57.* N on '
                                              r'axis c, beyond the drive\'s force_limit 200'):
        plan_time_optimal(params, P1, ZERO, ZERO, P2)


def test_path_the_drives_cannot_hold_is_refused():
    """The start is held within 252 N, the first pose on the way that needs more is named
    (gravity alone: F_Ac rises towards P2). Upwards from P2 (255.15 N to hold) within 258 N,
    moving on needs 5 N more against Coulomb friction (friction and gravity both against
    the drive): refused at the first node off the start."""
    with pytest.raises(TrajectoryError, match=r'the straight path at s=0.8\d+, q=.*: holding '
                                              r'still needs 252.0\d* N on axis c, beyond the '
                                              r'drive\'s force_limit 252 N'):
        plan_time_optimal(robot(252.0), P1, ZERO, ZERO, P2)
    with pytest.raises(TrajectoryError, match=r'the straight path at s=2.49\d+e-06, .*: '
                                              r'moving on needs 260.15\d* N \(255.15\d* N to hold '
                                              r'still, 5 N of Coulomb friction against the '
                                              r'drive\) on axis c, beyond the drive\'s '
                                              r'force_limit 258 N'):
        plan_time_optimal(robot(258.0, coulomb=5.0), P2, ZERO, ZERO, P1)


@pytest.mark.parametrize('limit, coulomb', [(262.0, 8.0), (300.0, 60.0)])
def test_coulomb_friction_helps_holding_on_the_way_down(limit, coulomb):
    """P1 -> P2 lowers axis c: its Coulomb friction acts with the drive against gravity, so
    a drive that holds every pose of the path (255.3 N at most) also moves it, with
    Coulomb forces up to beyond its margin (60 N against 45 N). Both were refused as if
    friction worked against the drive. Planned within every limit, and time-optimal."""
    params = robot(limit, coulomb=coulomb)
    move = plan_time_optimal(params, P1, ZERO, ZERO, P2)
    for rate in (1e3, 1e4, 2e5):
        assert worst(params, move, rate) <= 1 + TOL, rate
    check_move(params, move)
    k = 1.002
    t, (q, qd, qdd) = samples(move, 1e4)
    forces = model_forces(params, 'full', q, k * qd, k * k * qdd)
    assert np.max(np.abs(forces) / np.array(params.force_limits)) > 1 + 1e-4


def test_goal_out_of_reach_is_refused_at_its_first_point():
    params = robot(600.0)
    with pytest.raises(SingularityError, match=r'straight path .* at s=\S+: arm a: too '
                                               r'close to a singularity') as info:
        plan_time_optimal(params, P1, ZERO, ZERO, [0.7, 0.8, 1.4])
    assert isinstance(info.value, WorkspaceError) and info.value.q.shape == (3,)
    with pytest.raises(OutOfReachError, match=r'arm b: out of reach'):
        plan_time_optimal(params, [1.45, 0.8, 0.9], ZERO, ZERO, P2)
    assert isinstance(info.value, WorkspaceError) and info.value.q.shape == (3,)


@pytest.mark.parametrize('kwargs, error, match', [
    ({'goal': [np.nan, 0.8, 0.9]}, StateError, 'goal'),
    ({'goal': [0.7, 0.8]}, StateError, 'goal: expected shape'),
    ({'max_velocity': -1.0}, TrajectoryError, 'max_velocity'),
    ({'max_acceleration': [1.0, 0.0, 1.0]}, TrajectoryError, 'max_acceleration'),
])
def test_bad_input_is_refused(kwargs, error, match):
    arguments = {'goal': P2, **kwargs}
    with pytest.raises(error, match=match):
        plan_time_optimal(robot(), P1, ZERO, ZERO, **arguments)


def test_goal_at_the_start_takes_no_time():
    move = plan_time_optimal(robot(), P1, ZERO, ZERO, P1)
    assert move.duration == 0.0
    q, qd, qdd = move.at(0.0)
    assert np.array_equal(q, P1) and not qd.any() and not qdd.any()
    assert np.array_equal(check_path(robot(), move), [0.0, 0.0])


def short_move_duration(params, start, delta):
    """Closed-form time-optimal rest-to-rest duration of start + s delta for a move so short
    that the dynamics do not change along it: F = M(start) delta u + G(start) (the reference
    model's mass matrix and gravity; the velocity terms are of order |delta|^2 / T^2, the
    velocity limit far off), |F| <= limit: the most u up, then the most u down."""
    robot_ref = ref_model.from_params(params)
    a = ref_model.mass_matrix(robot_ref, start) @ delta
    c = ref_model.inverse_dynamics(robot_ref, start, ZERO, ZERO)
    limit = np.array(params.force_limits)
    bounds = np.sort(np.stack([(-limit - c) / a, (limit - c) / a]), axis=0)
    up, down = np.min(bounds[1]), -np.max(bounds[0])
    peak = math.sqrt(2 * up * down / (up + down))        # s_dot at the switch
    return peak / up + peak / down


@pytest.mark.parametrize('length', [1e-6, 1e-9, 1e-11])
@pytest.mark.parametrize('direction', [(1.0, 0.0, 0.0), (0.0, 0.0, -1.0), (1.0, 1.0, -1.0)])
def test_tiny_moves_keep_the_limits(length, direction):
    """A goal 1 um to 10 pm away: the forces within the limits (and their rounding margin)
    at 4000 samples of the move, the duration of the closed-form bang-bang of the start's
    dynamics (it shrinks as sqrt(length)), the ends exact. Before a and b were taken along
    the unit direction they cancelled against gravity: 1.3e-6 over the limit at 10 pm."""
    params = robot(300.0)
    delta = length * np.array(direction) / np.linalg.norm(direction)
    goal = P1 + delta
    with np.errstate(all='raise'):
        move = plan_time_optimal(params, P1, ZERO, ZERO, goal)
    _, (q, qd, qdd) = samples(move, 4000 / move.duration)
    forces = model_forces(params, 'full', q, qd, qdd)
    assert np.max(np.abs(forces) / np.array(params.force_limits)) <= 1 - 0.5e-7
    assert move.duration == pytest.approx(short_move_duration(params, P1, goal - P1),
                                          rel=1e-4)
    check_move(params, move)
    q, qd, _ = move.at(0.0)
    assert np.array_equal(q, P1) and not qd.any()
    q, qd, _ = move.at(move.duration)
    assert np.array_equal(q, goal) and not qd.any()


def test_goal_within_a_picometre_is_reached_in_no_time():
    """Below 1e-12 m (one ulp of q is 1.1e-16 m) the goal counts as the start: no move of
    1e-8 s and 1e21 m/s^2 (what the cancellation gave one ulp away)."""
    for offset in ([1e-13, 0.0, 0.0], [0.0, 0.0, -2.2e-16], [5e-13, 5e-13, -5e-13]):
        goal = P1 + np.array(offset)
        move = plan_time_optimal(robot(), P1, ZERO, ZERO, goal)
        assert move.duration == 0.0
        q, qd, qdd = move.at(np.array([0.0, 1e-3]))
        assert np.array_equal(q, [goal, goal]) and not qd.any() and not qdd.any()
        check_move(robot(), move)
