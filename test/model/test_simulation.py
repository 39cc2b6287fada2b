"""The simulator's integrator: energy conservation, tracking of the paper's move with and
without feedforward, saturation, and refusal of bad states (numpy and pytest only)."""

import dataclasses

import numpy as np
import pytest

from isoglide_ros.model.dynamics import (
    drive_forces, forward_dynamics, friction_forces, inverse_dynamics, mass_matrix)
from isoglide_ros.errors import OutOfReachError, ParameterError, WorkspaceError
from isoglide_ros.model.paper import DURATION, P1, P2, paper_move
from isoglide_ros.model.params import RobotParams, with_arms
from isoglide_ros.sim.simulator import Command, Drive, Simulator, accelerations

RATE = 2000.0   # Hz, the simulator's default
NO_GRAVITY = dataclasses.replace(RobotParams(), gravity=(0.0, 0.0, 0.0))
MIDDLE = tuple((np.add(P1, P2) / 2).tolist())   # m


def with_drives(params, force_limit):
    return with_arms(params, drive=[{'force_limit': f} for f in force_limit])


def kinetic_energy(params, q, qd):
    """1/2 qd^T M(q) qd [J]."""
    qd = np.asarray(qd)
    return 0.5 * qd @ mass_matrix(params, np.asarray(q)) @ qd


def test_accelerations_equal_forward_dynamics(robot_cases, rng):
    worst = 0.0
    for c in robot_cases:
        forces = rng.uniform(-300.0, 300.0, c.q.shape)
        expected = forward_dynamics(c.params, c.q, c.qd, forces)
        for i in range(len(c.q)):
            qdd = accelerations(c.params, c.q[i], c.qd[i], forces[i])
            worst = max(worst, np.max(np.abs(qdd - expected[i])) / np.max(np.abs(expected[i])))
    assert worst < 1e-10


def test_kinetic_energy_is_conserved_without_gravity_and_force(rng):
    qd0 = tuple(rng.uniform(-0.01, 0.01, 3).tolist())   # m/s: stays well inside the workspace
    sim = Simulator(NO_GRAVITY, Drive(kp=(0, 0, 0), kd=(0, 0, 0)), MIDDLE, qd0, rate=RATE)
    command = Command.hold(MIDDLE)                       # no effort, no gains: no force
    energy0 = kinetic_energy(NO_GRAVITY, sim.q, sim.qd)
    drift = 0.0
    for i in range(int(10.0 * RATE)):                    # 10 s
        sim.step(command)
        assert sim.force == (0.0, 0.0, 0.0)
        if i % 200 == 199:
            energy = kinetic_energy(NO_GRAVITY, sim.q, sim.qd)
            drift = max(drift, abs(energy - energy0) / energy0)
    assert sim.t == pytest.approx(10.0)
    assert np.linalg.norm(np.subtract(sim.q, MIDDLE)) > 0.02   # it did move (m)
    assert not np.allclose(sim.qd, qd0, rtol=0.05)            # and the velocities change
    assert drift < 1e-9, f'relative kinetic energy drift {drift:.2e}'


def paper_commands(params, rate, feedforward, model=inverse_dynamics):
    """The exact command of the paper's move at every RK4 stage time: a function t -> Command.

    The stage times of step k are k dt, (k + 1/2) dt and (k + 1) dt: a grid of dt/2.
    """
    half = 0.5 / rate
    t = np.arange(int(round(DURATION / half)) + 1) * half
    q, qd, qdd = paper_move(t)
    effort = model(params, q, qd, qdd) if feedforward else np.zeros_like(q)
    commands = [Command(*row) for row in zip(map(tuple, q.tolist()), map(tuple, qd.tolist()),
                                              map(tuple, effort.tolist()))]
    return lambda time: commands[int(round(time / half))]


def track_paper_move(feedforward, params=RobotParams(), model=inverse_dynamics):
    """Largest |q - q_planned| [m] per axis over the paper's move at 2 kHz, Kp 2000, Kd 200,
    with the feedforward `model(params, q, qd, qdd)`."""
    drive = Drive(kp=(2000.0,) * 3, kd=(200.0,) * 3, feedforward=feedforward)
    command = paper_commands(params, RATE, True, model)   # the PD ignores the effort
    sim = Simulator(params, drive, P1, rate=RATE)
    steps = int(round(DURATION * RATE))
    q = np.empty((steps, 3))
    for k in range(steps):
        sim.step(command)
        q[k] = sim.q
    planned, _, _ = paper_move((np.arange(steps) + 1) / RATE)
    return np.max(np.abs(q - planned), axis=0)


def test_exact_feedforward_tracks_the_paper_move():
    error = track_paper_move(feedforward=True)
    assert error.max() < 1e-6, f'tracking error {error} m'


FRICTION = [{'coulomb': 10.0, 'viscous': 50.0, 'velocity_band': 1e-3},
            {'coulomb': 5.0, 'viscous': 20.0, 'velocity_band': 2e-3},
            {'coulomb': 15.0, 'viscous': 80.0, 'velocity_band': 1e-3}]


def test_friction_acts_against_the_drive_and_drive_forces_pay_for_it():
    """With friction, the feedforward of drive_forces tracks the paper's move exactly;
    inverse_dynamics (rigid body only) leaves the friction to the PD: about (coulomb +
    viscous |qd|) / Kp of error at top speed."""
    params = with_arms(RobotParams(), friction=FRICTION)
    exact = track_paper_move(True, params, drive_forces)
    assert exact.max() < 1e-6, f'tracking error {exact} m'
    rigid = track_paper_move(True, params, inverse_dynamics)
    top = 1.875 * 0.25 / DURATION                       # m/s, every axis
    expected = [(f['coulomb'] + f['viscous'] * top) / 2000.0 for f in FRICTION]
    np.testing.assert_allclose(rigid, expected, rtol=0.15)


def test_friction_dissipates_the_energy_it_should():
    """No gravity, no drive force: the kinetic energy falls by the work of friction,
    the integral of friction_forces . qd over time (trapezoid on a fine grid)."""
    params = with_arms(NO_GRAVITY, friction=FRICTION)
    sim = Simulator(params, Drive(kp=(0, 0, 0), kd=(0, 0, 0)), MIDDLE, (0.02, -0.015, 0.01),
                    rate=20000.0)
    command = Command.hold(MIDDLE)
    energy0 = kinetic_energy(params, sim.q, sim.qd)
    power = [float(friction_forces(params, np.array(sim.qd)) @ np.array(sim.qd))]
    for _ in range(2000):                                 # 0.1 s
        sim.step(command)
        power.append(float(friction_forces(params, np.array(sim.qd)) @ np.array(sim.qd)))
    work = np.trapezoid(power, dx=sim.dt)
    lost = energy0 - kinetic_energy(params, sim.q, sim.qd)
    assert work > 0.5 * energy0                            # friction did most of the braking
    assert lost == pytest.approx(work, rel=1e-4)


def test_pd_alone_is_off_by_millimetres_to_centimetres():
    error = track_paper_move(feedforward=False)
    # gravity and inertia, F/Kp: about 9 mm (a), 13 mm (b), 15 cm (c, which carries 250 N)
    assert np.all(error > 1e-3), f'tracking error {error} m'
    assert np.all(error < 0.2), f'tracking error {error} m'
    assert error[2] > error[1] > error[0]


def test_held_command_lags_by_half_a_step():
    """The zero-order hold (the node's behaviour between messages) lags the exact command
    by dt/2: an error of about v dt / 2, far below the PD's but above 1e-6 m."""
    params = RobotParams()
    sim = Simulator(params, Drive(), P1, rate=RATE)
    exact = paper_commands(params, RATE, feedforward=True)
    steps = int(RATE * DURATION / 2)             # to the middle of the move, top speed
    q = np.empty((steps, 3))
    for k in range(steps):
        sim.step(exact(sim.t))                   # one command per step, held
        q[k] = sim.q
    planned, _, _ = paper_move((np.arange(steps) + 1) / RATE)
    error = np.max(np.abs(q - planned))
    speed = 1.875 * 0.25 / DURATION              # m/s, peak of the quintic
    assert error == pytest.approx(speed / RATE / 2, rel=0.05)


def test_force_limit_saturates_as_configured():
    limit = (20.0, 30.0, 40.0)                   # N
    drive = Drive(kp=(5000.0,) * 3, kd=(0.0,) * 3)
    robot = with_drives(NO_GRAVITY, force_limit=limit)
    sim = Simulator(robot, drive, MIDDLE, rate=RATE)
    goal = np.add(MIDDLE, (0.05, -0.05, 0.05))   # m: Kp * 0.05 = 250 N wanted
    command = Command.hold(goal)
    for _ in range(20):
        before = np.array(sim.qd)
        sim.step(command)
        np.testing.assert_array_equal(sim.force, (20.0, -30.0, 40.0))
    # the motion is the direct dynamics under the limited force
    qdd = forward_dynamics(robot, np.array(sim.q), np.array(sim.qd),
                           np.array(limit) * (1, -1, 1))
    np.testing.assert_allclose((np.array(sim.qd) - before) * RATE, qdd, rtol=1e-2)
    # unsaturated once close: the PD's own value
    near = Command.hold(np.add(sim.q, (0.001, 0.0, 0.0)))
    assert sim.applied_force(near)[0] == pytest.approx(5.0)


def test_feedforward_off_ignores_the_effort():
    command = Command(P1, (0.0, 0.0, 0.0), (5.0, 6.0, 7.0))
    on = Simulator(NO_GRAVITY, Drive(feedforward=True), P1).applied_force(command)
    off = Simulator(NO_GRAVITY, Drive(feedforward=False), P1).applied_force(command)
    assert on == (5.0, 6.0, 7.0)
    assert off == (0.0, 0.0, 0.0)


def test_refuses_to_step_into_a_bad_state():
    """Without a force the robot falls; the step that would leave the workspace (or enter the
    singularity margin) raises, and the state stays the last good one."""
    sim = Simulator(RobotParams(), Drive(kp=(0, 0, 0), kd=(0, 0, 0)), P1, rate=RATE)
    command = Command.hold(P1)
    with pytest.raises(WorkspaceError, match='arm'):
        for _ in range(int(5 * RATE)):
            last = sim.t, sim.q, sim.qd
            sim.step(command)
    assert (sim.t, sim.q, sim.qd) == last
    assert sim.t < 5.0
    accelerations(sim.params, sim.q, sim.qd, (0.0, 0.0, 0.0))   # still a good state


def test_refuses_a_bad_start():
    with pytest.raises(OutOfReachError, match='arm'):
        Simulator(RobotParams(), Drive(), (3.0, 3.0, 3.0))


@pytest.mark.parametrize('field, value, match', [
    ('kp', (1.0, -1.0, 1.0), 'kp: must be >= 0'),
    ('kd', (1.0, 1.0), 'kd: expected 3 finite numbers'),
    ('feedforward', 1, 'feedforward: expected a bool'),
])
def test_drive_is_validated(field, value, match):
    with pytest.raises(ParameterError, match=match):
        Drive(**{field: value})


def test_rate_is_validated():
    with pytest.raises(ParameterError, match='rate'):
        Simulator(RobotParams(), Drive(), P1, rate=0.0)


def test_sensor_noise():
    from isoglide_ros.sim.simulator import SensorNoise
    rng = np.random.default_rng(3)
    q = rng.uniform(0.5, 1.0, (20000, 3))
    qd = rng.normal(size=q.shape)
    force = rng.normal(size=q.shape)
    exact = SensorNoise().measure(rng, q, qd, force)
    for a, b in zip(exact, (q, qd, force)):
        np.testing.assert_array_equal(a, b)
    noise = SensorNoise(effort=1.5, velocity=0.002, position_resolution=1e-4)
    mq, mqd, mforce = noise.measure(rng, q, qd, force)
    assert np.abs(mq - q).max() <= 0.5e-4 + 1e-12
    np.testing.assert_allclose(np.round(mq / 1e-4), mq / 1e-4, atol=1e-6)
    np.testing.assert_allclose((mforce - force).std(0), 1.5, rtol=0.03)
    np.testing.assert_allclose((mqd - qd).std(0), 0.002, rtol=0.03)
    with pytest.raises(ParameterError, match='effort'):
        SensorNoise(effort=-1.0)
