"""The MJCF in MuJoCo, an engine that shares no code with the closed-form model (the
analogue of the paper's ADAMS validation): its loops close at the states the kinematics
gives, its inverse dynamics of the closed chain is the closed form's, and the feedforward
plus a PD tracks the paper's move and a time-optimal move as the model says it should."""

import numpy as np
import pytest

from isoglide_ros.description import body_poses
from isoglide_ros.model.dynamics import drive_forces, inverse_dynamics
from isoglide_ros.model.paper import DURATION, P1, P2
from isoglide_ros.model.params import RobotParams, with_arms
from isoglide_ros.planning.time_optimal import plan_time_optimal
from isoglide_ros.planning.trajectory import plan_quintic

mujoco = pytest.importorskip('mujoco')
from mujoco_harness import Sim, track  # noqa: E402  (needs mujoco)

REST = (0.0, 0.0, 0.0)


def feedforward(params):
    """The drive forces of the model (friction included: none here) at the planned states."""
    return lambda t, q, qd, qdd: drive_forces(params, q, qd, qdd)


def tracking(params, move):
    """(largest error of the PD alone over that of feedforward + PD, the errors (N, 3) of
    each [m], the Sim of the feedforward run) along `move`."""
    _, with_ff, sim = track(params, move, feedforward(params))
    _, pd_only, _ = track(params, move, None)
    return np.abs(pd_only).max() / np.abs(with_ff).max(), with_ff, pd_only, sim


def mujoco_cases(cases):
    """The robots MuJoCo can take: each moving body needs a mass and moments > 0, and a
    random robot may have a link inertia of 0 (a point mass on a rod)."""
    return [(ref, params, q) for ref, params, q in cases
            if all(link.inertia > 0 for arm in params.arms for link in (arm.link2, arm.link3))]


def test_mjcf_loads_and_its_loops_close_at_the_kinematics_states(cases):
    """With every joint from full_joint_states, MuJoCo's connect sites coincide within 1e-9 m
    and its bodies sit at the kernel's body poses (description.poses)."""
    for _, params, q in mujoco_cases(cases):
        sim = Sim(params)
        assert sim.model.neq == 4 and sim.model.nu == 3
        for state in q:
            sim.set_state(state)
            assert sim.constraint_gaps().max() < 1e-9
            kernel = body_poses(params, state)
            for name in ('slider_a', 'link2_b', 'link3_c', 'platform'):
                body = sim.model.body(name).id
                np.testing.assert_allclose(sim.data.xpos[body], kernel[name][:3, 3],
                                           rtol=0, atol=1e-9)
                np.testing.assert_allclose(sim.data.xmat[body].reshape(3, 3),
                                           kernel[name][:3, :3], rtol=0, atol=1e-9)


def test_the_bodies_have_the_files_masses():
    params = RobotParams()
    sim = Sim(params)
    mass = {sim.model.body(i).name: sim.model.body_mass[i] for i in range(sim.model.nbody)}
    link = params.arm_a.link2.mass
    assert mass['platform'] == params.platform.mass and mass['link3_b'] == link
    assert mass['end_a'] == 0.0   # a frame: its geoms are drawn, not weighed
    total = sum(mass.values())
    assert total == pytest.approx(params.platform.mass + sum(
        a.slider_mass + a.link2.mass + a.link3.mass for a in params.arms), rel=1e-14)


def test_mujocos_inverse_dynamics_is_the_closed_form(cases, rng):
    """On random states of random robots: the passive accelerations of the kinematics keep
    MuJoCo's loop constraints (J qacc + dJ/dt qvel = 0, dJ/dt qvel by a central difference
    along qvel), and G^T tau (MuJoCo's RNE projected on the allowed motions) is
    inverse_dynamics. Reported: the largest difference against the force scale."""
    worst = 0.0
    for _, params, q in mujoco_cases(cases):
        sim = Sim(params)
        for state in q:
            qd = rng.uniform(-0.5, 0.5, 3)      # m/s
            qdd = rng.uniform(-3.0, 3.0, 3)     # m/s^2
            mine = sim.constrained_forces(state, qd, qdd)
            closed = inverse_dynamics(params, state, qd, qdd)
            scale = 1.0 + np.abs(closed).max()
            worst = max(worst, np.abs(mine - closed).max() / scale)
            # the accelerations the kinematics gives are the ones the loops allow
            h = 1e-6    # s: central difference, error ~ h^2 |d3 qpos/dt3| ~ 1e-12
            jac = sim.constraint_jacobian()
            qvel, qacc = sim.data.qvel.copy(), sim.data.qacc.copy()
            qpos = sim.data.qpos.copy()
            rates = []
            for sign in (1.0, -1.0):
                mujoco.mj_integratePos(sim.model, sim.data.qpos, qvel, sign * h)
                mujoco.mj_kinematics(sim.model, sim.data)
                mujoco.mj_comPos(sim.model, sim.data)
                rates.append(sim.constraint_jacobian() @ qvel)
                sim.data.qpos[:] = qpos
            jdot_qvel = (rates[0] - rates[1]) / (2 * h)
            assert np.abs(jac @ qacc + jdot_qvel).max() < 1e-6
    print(f'\nMuJoCo inverse dynamics against the closed form: largest |difference| / '
          f'(1 N + |F|) = {worst:.2e}')
    assert worst < 1e-9


def test_feedforward_tracks_the_papers_move_1000_times_better_than_the_pd_alone():
    """The paper's move (P1 -> P2 in 10 s, quintic) in MuJoCo, PD gains 2000 N/m, 200 N s/m
    (the simulator node's): the PD alone sags under gravity (about 250 N / 2000 N/m on
    axis c); with the model's feedforward the largest error must be 1000 times smaller."""
    params = RobotParams()
    move = plan_quintic(P1, REST, REST, P2, DURATION)
    ratio, with_ff, pd_only, sim = tracking(params, move)
    print(f'\npaper move in MuJoCo: largest error PD alone {np.abs(pd_only).max(0)} m, '
          f'feedforward + PD {np.abs(with_ff).max(0)} m: {ratio:.3g} times smaller; '
          f'loop gaps at the end {sim.constraint_gaps().max():.1e} m')
    assert ratio >= 1000.0
    assert sim.constraint_gaps().max() < 1e-5    # m: the soft closure under ~250 N


def test_feedforward_tracks_a_time_optimal_move_at_the_drives_ratings():
    """The paper's path as fast as 300 N drives allow (the demo's act 2, 0.57 s): along the
    move MuJoCo's inverse dynamics equals the model's forces and stays within the rating,
    and feedforward + PD (clamped at the rating by the actuators, so the PD has no force
    left where the move uses it all) tracks at least 100 times better than the PD alone."""
    params = with_arms(RobotParams(), drive={'force_limit': 300.0})
    move = plan_time_optimal(params, P1, REST, REST, P2)
    sim = Sim(params)
    times = np.linspace(0.0, move.duration, 41)
    for q, qd, qdd in zip(*move.at(times)):
        closed = drive_forces(params, q, qd, qdd)
        mine = sim.constrained_forces(q, qd, qdd)
        np.testing.assert_allclose(mine, closed, rtol=1e-9, atol=1e-9)
        assert np.abs(mine).max() <= 300.0 * (1 + 1e-9)
    ratio, with_ff, pd_only, _ = tracking(params, move)
    print(f'\ntime-optimal move ({move.duration:.3f} s) in MuJoCo: largest error PD alone '
          f'{np.abs(pd_only).max(0)} m, feedforward + PD {np.abs(with_ff).max(0)} m: '
          f'{ratio:.3g} times smaller')
    assert ratio >= 100.0
