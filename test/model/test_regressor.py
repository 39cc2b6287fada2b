"""The regressor against the model and the independent reference; its base parameters."""

import dataclasses

import numpy as np
import pytest

import reference as ref_model
from robots import params_of, random_robot, reachable_states
from isoglide_ros.model.dynamics import drive_forces
from isoglide_ros.identification.excitation import FourierExcitation
from isoglide_ros.model.params import FrictionParams, RobotParams
from isoglide_ros.identification.regressor import (
    FIRST_FRICTION, PARAMETER_NAMES, barycentric, base_parameters, lagrange_columns,
    regressor)


def with_friction(params, rng):
    """params with random friction on every axis (coulomb, viscous, band)."""
    arms = [dataclasses.replace(arm, friction=FrictionParams(
        coulomb=float(rng.uniform(0, 20)), viscous=float(rng.uniform(0, 30)),
        velocity_band=float(rng.uniform(1e-3, 0.1)))) for arm in params.arms]
    return dataclasses.replace(params, arm_a=arms[0], arm_b=arms[1], arm_c=arms[2])


def test_regressor_times_parameters_is_drive_forces(robot_cases, rng):
    for case in robot_cases:
        params = with_friction(case.params, rng)
        Y = regressor(params, case.q, case.qd, case.qdd)
        forces = drive_forces(params, case.q, case.qd, case.qdd)
        assert Y.shape == (len(case.q), 3, len(PARAMETER_NAMES))
        scale = np.abs(forces).max()
        np.testing.assert_allclose(Y @ barycentric(params), forces, rtol=0, atol=1e-12 * scale)
    # a single state gives the batch's row
    np.testing.assert_array_equal(regressor(params, case.q[0], case.qd[0], case.qdd[0]), Y[0])


def random_inertias(rng, ref):
    """The robot `ref` with random masses, centres of mass and inertias (same geometry)."""
    arms = [dataclasses.replace(
        a, m1=rng.uniform(0.05, 5), m2=rng.uniform(0.1, 10), c2=rng.uniform(0, a.l2),
        i2=rng.uniform(0, 0.6), m3=rng.uniform(0.1, 10), c3=rng.uniform(0, a.l3),
        i3=rng.uniform(0, 0.6)) for a in ref.arms]
    return dataclasses.replace(ref, m4=rng.uniform(0.1, 20), arms=tuple(arms))


def test_regressor_against_the_reference_model(rng):
    """For fixed geometries, many robots (random masses, centres of mass, inertias): the
    reference's forces (body placements, virtual power) are Y pi. The robots' pi span the
    22 inertial directions, so every inertial column of Y is pinned."""
    for _ in range(3):
        geometry = random_robot(rng)
        q = reachable_states(rng, geometry, 8)
        qd, qdd = rng.uniform(-1, 1, q.shape), rng.uniform(-5, 5, q.shape)
        Y = regressor(params_of(geometry), q, qd, qdd)
        pis = []
        for _ in range(30):
            robot = random_inertias(rng, geometry)
            params = params_of(robot)
            pi = barycentric(params)
            pis.append(pi[:FIRST_FRICTION])
            expected = ref_model.inverse_dynamics(robot, q, qd, qdd)
            np.testing.assert_allclose(Y @ pi, expected, rtol=0,
                                       atol=1e-10 * np.abs(expected).max())
        assert np.linalg.matrix_rank(np.array(pis)) == FIRST_FRICTION


def test_momentum_is_the_reference_mass_matrix_times_qd(robot_cases):
    for case in robot_cases[:10]:
        momentum, _ = lagrange_columns(case.params, case.q, case.qd)
        expected = np.einsum('nij,nj->ni', ref_model.mass_matrix(case.ref, case.q), case.qd)
        np.testing.assert_allclose(momentum @ barycentric(case.params), expected, rtol=0,
                                   atol=1e-10 * np.abs(expected).max())


def test_lagrange_form_along_a_smooth_move(rng):
    """d/dt (P pi) + R pi = drive_forces, P's derivative taken numerically along a Fourier
    move (a fourth-order difference at 1 ms: error far below 1e-8 N)."""
    params = with_friction(RobotParams(), rng)
    k = np.arange(1, 4)
    alpha = rng.normal(0, 0.01, (3, 3))
    alpha[:, 0] -= alpha @ k / 1.0            # sum k alpha_k = 0
    beta = rng.normal(0, 0.01, (3, 3))
    beta[:, 0] -= beta @ k ** 2               # sum k^2 beta_k = 0
    move = FourierExcitation((0.7, 0.8, 0.9), alpha, beta, period=4.0, periods=1)
    h = 1e-3
    t = np.arange(0.0, 4.0, h)
    q, qd, qdd = move.at(t)
    momentum, rest = lagrange_columns(params, q, qd)
    pi = barycentric(params)
    p = momentum @ pi
    dp = (p[:-4] - 8 * p[1:-3] + 8 * p[3:-1] - p[4:]) / (12 * h)
    forces = drive_forces(params, q, qd, qdd)[2:-2]
    np.testing.assert_allclose(dp + (rest @ pi)[2:-2], forces, rtol=0, atol=1e-8)


def test_base_parameters_of_the_default_robot(rng):
    """Gravity along -Z: the plane of arm c is horizontal, so its link-2 moment never acts;
    17 base parameters; forces depend on pi only through theta = B pi."""
    params = RobotParams()
    q = reachable_states(rng, ref_model.default_robot(), 300)
    qd, qdd = rng.uniform(-1, 1, q.shape), rng.uniform(-5, 5, q.shape)
    Y = regressor(params, q, qd, qdd)
    base = base_parameters(Y)
    assert base.rank == 17
    assert [PARAMETER_NAMES[k] for k in base.unidentified] == ['arm_c.link2.first_moment']
    assert base.names[0].startswith('platform.mass + arm_a.slider_mass + arm_a.link2.mass + '
                                    'arm_a.link3.mass')
    np.testing.assert_array_equal(base.B[np.arange(base.rank), base.independent], 1.0)
    for name in ('coulomb', 'viscous'):
        assert sum(n.endswith(name) for n in base.names) == 3
    Yb = Y[..., list(base.independent)]
    for _ in range(5):
        pi = rng.uniform(0.1, 5, len(PARAMETER_NAMES))
        np.testing.assert_allclose(Yb @ (base.B @ pi), Y @ pi, rtol=1e-10, atol=1e-9)


def test_base_parameters_under_any_gravity(robot_cases):
    """With gravity in no arm's normal, every link moment acts: 18 base parameters."""
    for case in robot_cases[1:6]:
        base = base_parameters(regressor(case.params, case.q, case.qd, case.qdd))
        assert base.rank == 18 and base.unidentified == ()


def test_regressor_refuses_a_singular_state():
    from isoglide_ros.errors import SingularityError, StateError
    with pytest.raises(SingularityError, match='arm'):
        regressor(RobotParams(), [1.46, 0.2, 0.2], [0, 0, 0], [0, 0, 0])
    with pytest.raises(StateError):
        regressor(RobotParams(), [np.nan, 0.8, 0.9], [0, 0, 0], [0, 0, 0])
