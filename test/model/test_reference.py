"""The library against an independent reference model (test/model/reference.py).

The reference knows only where the bodies are (inverse geometry) and differentiates that
exactly with Taylor series; see its docstring.  Every comparison is a function returning
the worst relative error, so that the same function is also run against a deliberately
wrong reference (`test_checks_are_sensitive`): a check that cannot fail fails that test.
"""

from __future__ import annotations

import dataclasses

import numpy as np
import pytest

import reference as R

from isoglide_ros.model import dynamics, kinematics
from isoglide_ros.errors import OutOfReachError, SingularityError, WorkspaceError

TOL = 1e-8          # relative agreement required of every check
ARMS = R.ARM_NAMES


# ----------------------------------------------------------------------------------------
# Error measures: each returns the worst relative error over the batch
# ----------------------------------------------------------------------------------------
def _rel(diff, scale):
    return float(np.max(np.abs(diff) / scale))


def _force_scale(F):
    """Per state: max(|F|_inf, 1 N), shape (n, 1)."""
    return np.maximum(np.max(np.abs(F), axis=-1, keepdims=True), 1.0)


def err_inverse_dynamics(ref, p, q, qd, qdd):
    F_ref = R.inverse_dynamics(ref, q, qd, qdd)
    F = dynamics.inverse_dynamics(p, q, qd, qdd)
    assert F.shape == F_ref.shape
    return _rel(F - F_ref, _force_scale(F_ref))


def err_power_balance(ref, p, q, qd, qdd):
    """F . qd (library) against d/dt (T + V) (reference), scale max(|F||qd|, 1 W)."""
    F = dynamics.inverse_dynamics(p, q, qd, qdd)
    power = np.sum(F * qd, axis=-1)
    rate = R.energy_rate(ref, q, qd, qdd)
    scale = np.maximum(np.linalg.norm(F, axis=-1) * np.linalg.norm(qd, axis=-1), 1.0)
    return _rel(power - rate, scale)


def err_kinetic_energy(ref, p, q, qd, qdd=None):
    """1/2 qd^T M qd (library) against the bodies' kinetic energy (reference)."""
    M = dynamics.mass_matrix(p, q)
    T = 0.5 * np.einsum('ni,nij,nj->n', qd, M, qd)
    T_ref, _ = R.energies(ref, q, qd)
    return _rel(T - T_ref, np.maximum(np.abs(T_ref), 1e-3))


def err_mass_matrix(ref, p, q, qd=None, qdd=None):
    """M (library) against sum_b m J^T J + I Jt Jt^T (reference), elementwise, and symmetry."""
    M = dynamics.mass_matrix(p, q)
    M_ref = R.mass_matrix(ref, q)
    assert M.shape == M_ref.shape
    scale = np.max(np.abs(M_ref), axis=(-2, -1), keepdims=True)
    return max(_rel(M - M_ref, scale), _rel(M - np.swapaxes(M, -1, -2), scale))


def err_bias_forces(ref, p, q, qd, qdd=None):
    h_ref = R.inverse_dynamics(ref, q, qd, np.zeros_like(q))
    h = dynamics.bias_forces(p, q, qd)
    return _rel(h - h_ref, _force_scale(h_ref))


def err_forward_dynamics(ref, p, q, qd, qdd):
    """qdd back from forward_dynamics(F_ref(q, qd, qdd)), scale max(|qdd|, 1 m/s^2)."""
    F_ref = R.inverse_dynamics(ref, q, qd, qdd)
    qdd_back = dynamics.forward_dynamics(p, q, qd, F_ref)
    return _rel(qdd_back - qdd, np.maximum(np.max(np.abs(qdd), -1, keepdims=True), 1.0))


def err_passive_angles(ref, p, q, qd=None, qdd=None):
    ang = kinematics.passive_angles(p, q)
    ang_ref = R.passive_angles(ref, q)
    assert ang.shape == ang_ref.shape == q.shape[:-1] + (3, 2)
    return float(np.max(np.abs(R.wrap(ang - ang_ref))))


def err_passive_closure(ref, p, q, qd=None, qdd=None):
    """The library's angles close every chain: D - B = l2 d(phi1) + l3 d(phi1 + phi2),
    sign(sin phi2) = elbow.  Relative to the reach l2 + l3; sign slips give O(1)."""
    ang = kinematics.passive_angles(p, q)
    worst = 0.0
    E = q - np.asarray(ref.l4)
    for j, arm in enumerate(ref.arms):
        _, iu, iw = R.AXES[j]
        ru = E[:, iu] + arm.joint[0] - arm.rail[0]
        rw = E[:, iw] + arm.joint[1] - arm.rail[1]
        p1, p2 = ang[:, j, 0], ang[:, j, 1]
        cu = arm.l2 * np.cos(p1) + arm.l3 * np.cos(p1 + p2)
        cw = arm.l2 * np.sin(p1) + arm.l3 * np.sin(p1 + p2)
        worst = max(worst, float(np.max(np.hypot(cu - ru, cw - rw))) / (arm.l2 + arm.l3))
        if np.any(np.sign(np.sin(p2)) != arm.elbow):
            worst = max(worst, 1.0)
    return worst


def err_passive_rates(ref, p, q, qd, qdd=None):
    r = kinematics.passive_rates(p, q, qd)
    r_ref = R.passive_rates(ref, q, qd)
    assert r.shape == r_ref.shape
    return _rel(r - r_ref, np.maximum(np.max(np.abs(r_ref), axis=(-2, -1), keepdims=True), 1.0))


def err_passive_accelerations(ref, p, q, qd, qdd):
    a = kinematics.passive_accelerations(p, q, qd, qdd)
    a_ref = R.passive_accelerations(ref, q, qd, qdd)
    assert a.shape == a_ref.shape
    return _rel(a - a_ref, np.maximum(np.max(np.abs(a_ref), axis=(-2, -1), keepdims=True), 1.0))


def err_passive_jacobians(ref, p, q, qd=None, qdd=None):
    J = kinematics.passive_jacobians(p, q)
    J_ref = R.passive_jacobians(ref, q)
    assert J.shape == J_ref.shape == q.shape[:-1] + (3, 3, 3)
    scale = np.maximum(np.max(np.abs(J_ref), axis=(-3, -2, -1), keepdims=True), 1.0)
    return _rel(J - J_ref, scale)


CHECKS = {
    'inverse_dynamics': err_inverse_dynamics,
    'power_balance': err_power_balance,
    'kinetic_energy': err_kinetic_energy,
    'mass_matrix': err_mass_matrix,
    'bias_forces': err_bias_forces,
    'forward_dynamics': err_forward_dynamics,
    'passive_angles': err_passive_angles,
    'passive_closure': err_passive_closure,
    'passive_rates': err_passive_rates,
    'passive_accelerations': err_passive_accelerations,
    'passive_jacobians': err_passive_jacobians,
}


def _worst(check, cases):
    worst, where = 0.0, None
    for k, c in enumerate(cases):
        e = check(c.ref, c.params, c.q, c.qd, c.qdd)
        if e > worst:
            worst, where = e, k
    return worst, where


# ----------------------------------------------------------------------------------------
# The reference itself
# ----------------------------------------------------------------------------------------
def test_jet_arithmetic_is_exact():
    """Taylor coefficients of known functions, to degree 4."""
    t0 = np.array([0.3, -1.2, 2.5])
    x = R.Jet(np.stack([t0, np.ones(3), 0 * t0, 0 * t0, 0 * t0]))    # x(t) = t0 + t
    fact = np.array([1, 1, 2, 6, 24.0])[:, None]
    s, c = R.sincos(x)
    # d^k sin = sin(t0 + k pi/2)
    np.testing.assert_allclose(s.c, np.sin(t0 + np.arange(5)[:, None] * np.pi / 2) / fact,
                               atol=1e-15)
    np.testing.assert_allclose(c.c, np.cos(t0 + np.arange(5)[:, None] * np.pi / 2) / fact,
                               atol=1e-15)
    r = 0.7 + 0.2 * x * x                                    # radius varies too
    np.testing.assert_allclose(R.atan2(r * s, r * c).c, x.c, atol=1e-14)
    np.testing.assert_allclose(R.wrap(R.atan2(r * s, r * c).c[0] - t0), 0, atol=1e-14)
    y = R.Jet(np.stack([0.2 + 0 * t0, np.ones(3), 0 * t0, 0 * t0, 0 * t0]))   # 0.2 + t
    np.testing.assert_allclose(R.acos(R.sincos(y)[1]).c, y.c, atol=1e-13)
    np.testing.assert_allclose(R.sqrt(x * x).c, np.abs(x.c[0]) * 0 + x.c * np.sign(t0),
                               atol=1e-14)
    inv = 1.0 / (1.0 - (x - t0))                           # 1/(1 - t) = sum t^k
    np.testing.assert_allclose(inv.c, np.ones((5, 3)), atol=1e-14)
    np.testing.assert_allclose((x / x).c, [[1] * 3] + [[0] * 3] * 4, atol=1e-14)


def test_reference_derivatives_match_finite_differences(rng, make_robot, make_states):
    """Jet-derived J, v, a of every body against central differences (h^2 accurate)."""
    ref = make_robot(rng)
    q = make_states(rng, ref, 5)
    qd = rng.uniform(-1, 1, q.shape)
    qdd = rng.uniform(-3, 3, q.shape)

    def positions(qq):
        return np.stack([np.stack([x.c[0] for x in b.pos], -1)
                         for b in R.bodies(ref, R.path(qq, degree=0))])
    h = 1e-5
    motion = R.body_motion(ref, q, qd, qdd)
    p_plus = positions(q + qd * h + 0.5 * qdd * h * h)
    p_minus = positions(q - qd * h + 0.5 * qdd * h * h)
    p0 = positions(q)
    v_fd = (p_plus - p_minus) / (2 * h)
    a_fd = (p_plus - 2 * p0 + p_minus) / h ** 2
    for ib, (b, p, v, a, *_) in enumerate(motion):
        np.testing.assert_allclose(p, p0[ib], atol=1e-14)
        np.testing.assert_allclose(v, v_fd[ib], atol=1e-7, err_msg=b.name)
        np.testing.assert_allclose(a, a_fd[ib], atol=2e-3, err_msg=b.name)
    for ib, (b, J, Jt) in enumerate(R.body_jacobians(ref, q)):
        for k in range(3):
            dq = np.zeros(3)
            dq[k] = h
            col = (positions(q + dq)[ib] - positions(q - dq)[ib]) / (2 * h)
            np.testing.assert_allclose(J[:, :, k], col, atol=1e-7, err_msg=b.name)


def test_reference_geometry_matches_model_md_formulas(rng, make_robot, make_states):
    """The circle-intersection geometry agrees with MODEL.md's acos/atan2 formulas and
    CoM formulas, and the virtual-power forces satisfy the energy balance and
    F = M qdd + h, internally, for random robots."""
    for _ in range(5):
        ref = make_robot(rng)
        q = make_states(rng, ref, 20)
        ang = R.passive_angles(ref, q)
        E = q - np.asarray(ref.l4)
        for j, arm in enumerate(ref.arms):
            _, iu, iw = R.AXES[j]
            ru = E[:, iu] + arm.joint[0] - arm.rail[0]
            rw = E[:, iw] + arm.joint[1] - arm.rail[1]
            c2 = (ru ** 2 + rw ** 2 - arm.l2 ** 2 - arm.l3 ** 2) / (2 * arm.l2 * arm.l3)
            phi2 = arm.elbow * np.arccos(c2)
            phi1 = np.arctan2(rw, ru) - np.arctan2(arm.l3 * np.sin(phi2),
                                                   arm.l2 + arm.l3 * np.cos(phi2))
            np.testing.assert_allclose(R.wrap(ang[:, j, 0] - phi1), 0, atol=1e-12)
            np.testing.assert_allclose(R.wrap(ang[:, j, 1] - phi2), 0, atol=1e-12)
        bl = R.bodies(ref, R.path(q, degree=0))
        for j, arm in enumerate(ref.arms):
            ie, iu, iw = R.AXES[j]
            p1, p2 = ang[:, j, 0], ang[:, j, 1]
            g2 = np.array([x.c[0] for x in bl[3 * j + 1].pos]).T
            g3 = np.array([x.c[0] for x in bl[3 * j + 2].pos]).T
            np.testing.assert_allclose(g2[:, iu], arm.rail[0] + arm.c2 * np.cos(p1), atol=1e-12)
            np.testing.assert_allclose(g2[:, iw], arm.rail[1] + arm.c2 * np.sin(p1), atol=1e-12)
            np.testing.assert_allclose(
                g3[:, iu], arm.rail[0] + arm.l2 * np.cos(p1) + arm.c3 * np.cos(p1 + p2),
                atol=1e-12)
            np.testing.assert_allclose(
                g3[:, iw], arm.rail[1] + arm.l2 * np.sin(p1) + arm.c3 * np.sin(p1 + p2),
                atol=1e-12)
            np.testing.assert_allclose(g2[:, ie], q[:, j])
        qd = rng.uniform(-1, 1, q.shape)
        qdd = rng.uniform(-5, 5, q.shape)
        F = R.inverse_dynamics(ref, q, qd, qdd)
        np.testing.assert_allclose(np.sum(F * qd, -1), R.energy_rate(ref, q, qd, qdd),
                                   rtol=1e-11, atol=1e-11 * np.abs(F).max())
        M = R.mass_matrix(ref, q)
        h = R.inverse_dynamics(ref, q, qd, 0 * qd)
        np.testing.assert_allclose(F, np.einsum('nij,nj->ni', M, qdd) + h,
                                   atol=1e-11 * np.abs(F).max())


# ----------------------------------------------------------------------------------------
# The library against the reference, random robots and states
# ----------------------------------------------------------------------------------------
@pytest.mark.parametrize('name', sorted(CHECKS))
def test_library_matches_reference(name, robot_cases):
    worst, where = _worst(CHECKS[name], robot_cases)
    c = robot_cases[where] if where is not None else None
    assert worst < TOL, f'{name}: relative error {worst:.3g} for robot {c.ref}'


def test_geometry_is_a_pure_translation(robot_cases):
    for c in robot_cases:
        E = kinematics.direct_geometry(c.params, c.q)
        np.testing.assert_allclose(E, c.q - np.asarray(c.ref.l4), rtol=0, atol=1e-14)
        np.testing.assert_allclose(kinematics.inverse_geometry(c.params, E), c.q,
                                   rtol=0, atol=1e-14)


def test_single_state_shapes(robot_cases):
    c = robot_cases[3]
    q, qd, qdd = c.q[0], c.qd[0], c.qdd[0]
    F = dynamics.inverse_dynamics(c.params, q, qd, qdd)
    assert F.shape == (3,)
    np.testing.assert_allclose(F, R.inverse_dynamics(c.ref, q, qd, qdd),
                               atol=TOL * max(np.abs(F).max(), 1))
    assert dynamics.mass_matrix(c.params, q).shape == (3, 3)
    assert dynamics.bias_forces(c.params, q, qd).shape == (3,)
    assert dynamics.forward_dynamics(c.params, q, qd, F).shape == (3,)
    assert kinematics.passive_angles(c.params, q).shape == (3, 2)
    assert kinematics.passive_rates(c.params, q, qd).shape == (3, 2)
    assert kinematics.passive_accelerations(c.params, q, qd, qdd).shape == (3, 2)
    assert kinematics.passive_jacobians(c.params, q).shape == (3, 3, 3)


def test_gravity_only_and_inertia_only_parts(robot_cases, to_params):
    """Split F: gravity load at rest, and the inertial part in zero gravity, separately."""
    for c in robot_cases[:10]:
        zero = np.zeros_like(c.q)
        assert err_inverse_dynamics(c.ref, c.params, c.q, zero, zero) < TOL
        ref0 = dataclasses.replace(c.ref, gravity=(0.0, 0.0, 0.0))
        assert err_inverse_dynamics(ref0, to_params(ref0), c.q, c.qd, c.qdd) < TOL


def test_checks_are_sensitive(robot_cases):
    """Each check, run against a slightly wrong reference, must report an error >> TOL."""
    cases = robot_cases[:6]

    def arm_b(ref, **kw):
        arms = list(ref.arms)
        arms[1] = dataclasses.replace(arms[1], **kw)
        return dataclasses.replace(ref, arms=tuple(arms))

    mutations = {
        'm3_b*(1+1e-5)': lambda r: arm_b(r, m3=r.arms[1].m3 * (1 + 1e-5)),
        'i2_b+1e-4': lambda r: arm_b(r, i2=r.arms[1].i2 + 1e-4),
        'c3_b+1e-5': lambda r: arm_b(r, c3=r.arms[1].c3 + 1e-5),
        'm1_b*(1+1e-5)': lambda r: arm_b(r, m1=r.arms[1].m1 * (1 + 1e-5)),
        'm4*(1+1e-5)': lambda r: dataclasses.replace(r, m4=r.m4 * (1 + 1e-5)),
        'gravity tilted': lambda r: dataclasses.replace(
            r, gravity=tuple(np.asarray(r.gravity) + np.array([1e-5, -1e-5, 1e-5]))),
        'l3_b+1e-6': lambda r: arm_b(r, l3=r.arms[1].l3 + 1e-6),
        'joint_b+1e-6': lambda r: arm_b(r, joint=(r.arms[1].joint[0] + 1e-6,
                                                  r.arms[1].joint[1])),
    }
    # Which mutations each check must notice (kinematic checks see only geometry,
    # kinetic energy and the mass matrix do not see gravity, passive closure only the arm).
    geometric = ['l3_b+1e-6', 'joint_b+1e-6']
    inertial = ['m3_b*(1+1e-5)', 'i2_b+1e-4', 'c3_b+1e-5', 'm1_b*(1+1e-5)', 'm4*(1+1e-5)']
    expect = {
        'inverse_dynamics': inertial + ['gravity tilted'] + geometric,
        'power_balance': inertial + ['gravity tilted'] + geometric,
        'bias_forces': inertial + ['gravity tilted'] + geometric,
        'forward_dynamics': inertial + ['gravity tilted'] + geometric,
        'kinetic_energy': inertial + geometric,
        'mass_matrix': inertial + geometric,
        'passive_angles': geometric,
        'passive_closure': geometric,
        'passive_rates': geometric,
        'passive_accelerations': geometric,
        'passive_jacobians': geometric,
    }
    dull = []
    for name, muts in expect.items():
        for m in muts:
            worst = 0.0
            for c in cases:
                worst = max(worst, CHECKS[name](mutations[m](c.ref), c.params,
                                                c.q, c.qd, c.qdd))
            if not worst > 30 * TOL:
                dull.append(f'{name} misses {m} ({worst:.2g})')
    assert not dull, dull


# ----------------------------------------------------------------------------------------
# Workspace limits, decided by the reference geometry
# ----------------------------------------------------------------------------------------
def _states_with_one_bad_arm(rng, ref, j, bad):
    """States where arm j is `bad` ('singular': reachable, |sin phi2| < margin/2; 'out':
    out of reach by a clear margin) and the other arms are fine by 0.05."""
    reach = max(a.l2 + a.l3 for a in ref.arms) + 0.7
    for _ in range(200):
        E = rng.uniform(-reach, reach, (20000, 3))
        q = E + np.asarray(ref.l4)
        r, s = R.arm_status(ref, q)
        with np.errstate(invalid='ignore'):
            others = np.ones(len(q), bool)
            for k in range(3):
                if k != j:
                    others &= (r[:, k] > 0) & (np.abs(s[:, k]) > ref.margin + 0.05)
            if bad == 'singular':
                mine = (r[:, j] > 0) & (np.abs(s[:, j]) < 0.5 * ref.margin)
            else:
                mine = r[:, j] < -0.05
        ok = others & mine
        if ok.sum() >= 3:
            return q[ok][:3]
    raise AssertionError('no such state found')


@pytest.mark.parametrize('bad,error', [('singular', SingularityError),
                                       ('out', OutOfReachError)])
@pytest.mark.parametrize('j', range(3))
def test_workspace_errors_name_the_arm(rng, bad, error, j, make_states, to_params):
    ref = dataclasses.replace(R.default_robot(), margin=0.2)
    p = to_params(ref)
    for q in _states_with_one_bad_arm(rng, ref, j, bad):
        for call in (lambda: kinematics.passive_angles(p, q),
                     lambda: dynamics.inverse_dynamics(p, q, 0 * q, 0 * q),
                     lambda: dynamics.mass_matrix(p, q)):
            with pytest.raises(error, match=f'arm {ARMS[j]}') as info:
                call()
            assert isinstance(info.value, WorkspaceError)
            assert isinstance(info.value, ValueError)
    # one bad state in a batch of good ones is refused too, naming the arm
    good = make_states(rng, ref, 4, clearance=0.1)
    Q = np.vstack([good[:2], q[None], good[2:]])
    with pytest.raises(error, match=f'arm {ARMS[j]}'):
        dynamics.inverse_dynamics(p, Q, 0 * Q, 0 * Q)
    with pytest.raises(error, match=f'arm {ARMS[j]}'):
        kinematics.passive_jacobians(p, Q)


def test_states_well_inside_are_accepted(rng, make_robot, make_states, to_params):
    """Close to the margin but on the good side by 0.01: the library must accept."""
    ref = make_robot(rng)
    p = to_params(ref)
    q = make_states(rng, ref, 4000, clearance=0.0)
    _, s = R.arm_status(ref, q)
    near = np.min(np.abs(s), axis=1) < ref.margin + 0.03
    q = q[near & (np.min(np.abs(s), axis=1) > ref.margin + 0.01)][:50]
    assert len(q) > 5
    F = dynamics.inverse_dynamics(p, q, 0 * q, 0 * q)
    np.testing.assert_allclose(F, R.inverse_dynamics(ref, q, 0 * q, 0 * q),
                               atol=TOL * np.abs(F).max())


# ----------------------------------------------------------------------------------------
# The default robot and the paper's test move
# ----------------------------------------------------------------------------------------
def test_default_params_are_the_model_md_robot():
    from isoglide_ros.model.params import RobotParams
    assert R.from_params(RobotParams()) == R.default_robot()


def test_default_robot_at_p1_and_p2():
    from isoglide_ros.model.params import RobotParams
    p = RobotParams()
    ref = R.default_robot()
    rng = np.random.default_rng(7)
    for P in (R.P1, R.P2):
        _, s = R.arm_status(ref, P)
        assert np.all(np.abs(s) > 0.3)
        np.testing.assert_array_equal(np.sign(s), [-1, 1, 1])
        zero = np.zeros(3)
        F_ref = R.inverse_dynamics(ref, P, zero, zero)
        F = dynamics.inverse_dynamics(p, P, zero, zero)
        np.testing.assert_allclose(F, F_ref, rtol=0, atol=TOL * np.abs(F_ref).max())
        # the gravity load: heavier than the moving mass along Z, as the paper says
        assert 240 < F_ref[2] < 260
        for _ in range(5):
            qd, qdd = rng.uniform(-1, 1, 3), rng.uniform(-5, 5, 3)
            F_ref = R.inverse_dynamics(ref, P, qd, qdd)
            F = dynamics.inverse_dynamics(p, P, qd, qdd)
            np.testing.assert_allclose(F, F_ref, rtol=0, atol=TOL * np.abs(F_ref).max())


def test_paper_test_move_levels():
    """Fig. 5-7: F_Aa peaks near 12 N, |F_Ab| near 22 N, F_Ac from about 249 to 255 N;
    the inertial part stays below 1 N.  Both the reference and the library."""
    from isoglide_ros.model.params import RobotParams
    p = RobotParams()
    ref = R.default_robot()
    t = np.linspace(0.0, R.T_MOVE, 401)
    q, qd, qdd = R.test_move(t)
    F_ref = R.inverse_dynamics(ref, q, qd, qdd)
    F = dynamics.inverse_dynamics(p, q, qd, qdd)
    np.testing.assert_allclose(F, F_ref, rtol=0, atol=TOL * np.abs(F_ref).max())
    for FF in (F_ref, F):
        assert abs(FF[:, 0].max() - 12.0) < 0.05 * 12.0
        assert abs(np.abs(FF[:, 1]).max() - 22.0) < 0.05 * 22.0
        assert abs(FF[:, 2].min() - 249.0) < 0.02 * 249.0
        assert abs(FF[:, 2].max() - 255.0) < 0.02 * 255.0
        static = R.inverse_dynamics(ref, q, 0 * qd, 0 * qdd)
        assert np.abs(FF - static).max() < 1.0
        # rest to rest: pure gravity load at both ends
        np.testing.assert_allclose(FF[[0, -1]], static[[0, -1]], atol=1e-9)


def test_paper_test_move_other_elbow_branches(to_params):
    """MODEL.md: other elbow branches give F_Ac near 306 N or 360 N; library = reference."""
    import itertools
    t = np.linspace(0.0, R.T_MOVE, 101)
    q, qd, qdd = R.test_move(t)
    levels = set()
    for elbows in itertools.product((-1, 1), repeat=3):
        base = R.default_robot()
        ref = dataclasses.replace(base, arms=tuple(
            dataclasses.replace(a, elbow=e) for a, e in zip(base.arms, elbows)))
        p = to_params(ref)
        F_ref = R.inverse_dynamics(ref, q, qd, qdd)
        F = dynamics.inverse_dynamics(p, q, qd, qdd)
        np.testing.assert_allclose(F, F_ref, rtol=0, atol=TOL * np.abs(F_ref).max())
        near = [lv for lv in (252.0, 306.0, 360.0) if abs(F_ref[:, 2].mean() - lv) < 0.03 * lv]
        assert len(near) == 1, (elbows, F_ref[:, 2].mean())
        levels.add(near[0])
        if elbows[:2] == (-1, 1):   # arm c's branch does not matter on this move
            assert near[0] == 252.0
    assert levels == {252.0, 306.0, 360.0}
