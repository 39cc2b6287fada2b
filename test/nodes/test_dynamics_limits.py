"""The dynamics node and the drives' ratings (issue 8): stamp glitches, implausible input,
clipped efforts, retuning refused while the last setpoint would get no force."""

import numpy as np
import pytest
from diagnostic_msgs.msg import DiagnosticStatus
from rclpy.parameter import Parameter

from dynamics_harness import PARAMS, full_setpoint, setpoint
from node_helpers import spin_until
from isoglide_ros.planning.acceleration_estimator import differentiate
from isoglide_ros.model.dynamics import drive_forces, gravity_forces, inverse_dynamics
from isoglide_ros.model.paper import P1, P2
from isoglide_ros.planning.trajectory import plan_quintic

EPOCH = 1_700_000_000 * 10**9   # ns
PERIOD = 2_000_000              # ns: 500 Hz
ZERO = [0.0, 0.0, 0.0]


def quick_move(duration=1.0):
    """P1 -> P2 in `duration` s (quintic): real accelerations, about 2.4 m/s^2 at most."""
    return plan_quintic(np.array(P1), np.zeros(3), np.zeros(3), np.array(P2), duration)


def values(status):
    return {v.key: v.value for v in status.values}


def levels(h):
    """(level, message) of every diagnostics status the harness has heard."""
    return [(s.level, s.message) for s in h.diagnostics]


def assert_within_limits(efforts, limits):
    efforts = np.asarray(efforts)
    assert np.all(np.abs(efforts) <= np.asarray(limits)), np.abs(efforts).max(axis=0)


def test_a_stamp_glitch_gets_no_force_and_leaves_the_stream_exact(start):
    """Every 10th setpoint of a 500 Hz stream is followed 1 us later by one with another
    velocity (two publishers on one topic). Before issue 8 such a pair made the node
    reconstruct |qdd| ~ 5e4 m/s^2 and publish tens of kN. Now the glitch is dropped, and
    every good setpoint gets exactly the force it gets in the same stream without glitches,
    within the documented bound of the model at the true state."""
    move = quick_move()
    t = np.arange(150) * PERIOD
    q, qd, qdd = move.at(t / 1e9 + 0.2)
    clean_qdd, _ = differentiate(EPOCH + t, qd)
    clean = drive_forces(PARAMS, q, qd, clean_qdd)
    for spacing, reason in ((1e-4, 'dropped stamp_too_close'),      # first line: spacing
                            (0.0, 'refused acceleration_implausible')):  # second: its force
        h = start(min_stamp_spacing=spacing)
        got, glitches = [], 0
        for i in range(len(t)):
            got.append(h.send(h.setpoints, setpoint(EPOCH + int(t[i]), q[i], qd[i])).effort)
            if i % 10 == 5:
                bad = qd[i] + np.array([0.05, -0.05, 0.05])
                h.send(h.setpoints, setpoint(EPOCH + int(t[i]) + 1000, q[i], bad),
                       expect=False)
                glitches += 1
        np.testing.assert_allclose(got, clean, rtol=0, atol=1e-9)
        assert_within_limits([m.effort for m in h.out], PARAMS.force_limits)
        exact = drive_forces(PARAMS, q[2:], qd[2:], qdd[2:])
        # the README's bound of the reconstruction: |M| max|q''''| h^2 / 3 = 38 kg x
        # 90 m/s^4 x (2 ms)^2 / 3 = 4.6 mN for this quintic
        assert np.abs(np.array(got[2:]) - exact).max() < 4.6e-3
        assert values(h.status())[reason] == str(glitches)


def test_fuzz_of_glitches_never_publishes_beyond_the_limits(start):
    """A good stream with random glitches mixed in: near-duplicate stamps, velocity jumps at
    a normal spacing (plausible accelerations whose force the drive cannot give), speeds
    beyond the drive's rating, restamped setpoints. No effort beyond force_limit is ever
    published; once the glitches stop, the good setpoints get exact forces again."""
    rng = np.random.default_rng(8)
    limits = (600.0, 600.0, 300.0)    # axis c: 50 N above what holding it needs
    h = start(**{'arm_c.drive.force_limit': limits[2], 'arm_a.drive.velocity_limit': 1.0})
    move = quick_move()
    stamp = EPOCH
    for i in range(250):
        s = (i % 100) / 100.0
        qg, qdg, _ = move.at(s)
        kind = rng.integers(6) if i < 200 else 0
        if kind == 1:      # two publishers: a close stamp, another velocity
            stamp += int(rng.integers(1, 90_000))
            qdg = qdg + rng.normal(0, 0.05, 3)
        elif kind == 2:    # a velocity jump at a normal spacing
            stamp += PERIOD
            qdg = qdg + rng.normal(0, 0.3, 3)
        elif kind == 3:    # a speed beyond the drive's rating (mm/s for m/s)
            stamp += PERIOD
            qdg = qdg * 1000.0 + 1.5
        elif kind == 4:    # a planner restamps: back in time
            stamp -= int(rng.integers(1, 5)) * PERIOD
        else:
            stamp += PERIOD
        h.setpoints.publish(setpoint(stamp, qg, qdg))
        spin_until(h.executor, lambda: False, timeout=0.002)
    spin_until(h.executor, lambda: False, timeout=0.5)
    assert len(h.out) > 50
    assert_within_limits([m.effort for m in h.out], limits)
    # clean again: from the third good setpoint on, the force of the true state
    stamp += 10 * PERIOD
    t = np.arange(20) * PERIOD
    q, qd, qdd = move.at(0.3 + t / 1e9)
    got = [h.send(h.setpoints, setpoint(stamp + int(t[i]), q[i], qd[i])).effort
           for i in range(20)]
    exact = np.clip(drive_forces(PARAMS, q, qd, qdd), -np.array(limits), limits)
    assert np.abs(np.array(got[2:]) - exact[2:]).max() < 4.6e-3   # as above


def test_an_effort_beyond_the_limit_is_clipped_and_flagged(start):
    h = start(**{'arm_c.drive.force_limit': 200.0})   # holding P1 needs 248.6 N on c
    out = h.send(h.setpoints, setpoint(EPOCH, P1, ZERO))
    held = gravity_forces(PARAMS, np.array(P1))
    assert out.effort[2] == 200.0
    np.testing.assert_allclose(out.effort[:2], held[:2], rtol=1e-12)
    v = values(h.status())
    assert any(level == DiagnosticStatus.WARN and 'clipped to the force limit' in message
               for level, message in levels(h)), levels(h)
    assert (v['force_saturated'], v['force_saturated axis c'], v['force_saturated axis a']) \
        == ('1', '1', '0')
    assert 'axis c at +200 N' in v['last error']
    assert v['force limits [N]'] == '[600.0, 600.0, 200.0]'


def test_a_velocity_beyond_the_rating_gets_no_force(start):
    h = start(**{'arm_b.drive.velocity_limit': 0.5})
    h.send(h.setpoints, setpoint(EPOCH, P1, [0.0, 0.6, 0.0]), expect=False)
    h.send(h.setpoints, setpoint(EPOCH + PERIOD, P1, [0.0, 0.4, 0.0]))
    v = values(h.status())
    assert any(level == DiagnosticStatus.ERROR for level, _ in levels(h)), levels(h)
    assert v['refused velocity_over_limit'] == '1'
    assert 'axis b: velocity 0.6 m/s' in v['last error']


def test_given_accelerations_no_drive_produces_are_refused(start):
    """500 m/s^2 up on c needs ~12 kN (beyond twice 600 N): refused; 15 m/s^2 needs
    ~590 N: published; 30 m/s^2 needs ~940 N: clipped to 600 N."""
    h = start(acceleration_source='trajectory')
    h.send(h.full, full_setpoint(EPOCH, P1, ZERO, [0.0, 0.0, 500.0]), expect=False)
    assert h.send(h.full, full_setpoint(EPOCH + PERIOD, P1, ZERO, [0.0, 0.0, 15.0])
                  ).effort[2] < 600.0
    assert h.send(h.full, full_setpoint(EPOCH + 2 * PERIOD, P1, ZERO, [0.0, 0.0, 30.0])
                  ).effort[2] == 600.0
    v = values(h.status())
    assert v['refused acceleration_implausible'] == '1'
    assert v['implausible beyond [N]'] == '[1200.0, 1200.0, 1200.0]'
    assert v['max_acceleration [m/s^2]'] == 'none'


def test_a_users_acceleration_cap_refuses_before_the_model(start):
    h = start(acceleration_source='trajectory', max_acceleration=10.0)
    h.send(h.full, full_setpoint(EPOCH, P1, ZERO, [0.0, 0.0, 15.0]), expect=False)
    assert 'beyond max_acceleration 10' in values(h.status())['last error']


@pytest.mark.parametrize('change, why', [
    ([Parameter('arm_a.rail_offset', value=[-1.5, -1.5])], 'out of reach'),
    ([Parameter('arm_b.drive.velocity_limit', value=0.05)], 'velocity_limit 0.05'),
])
def test_a_retune_under_which_the_last_setpoint_gets_no_force_is_refused(start, change, why):
    """The issue's case: rail_offset [-1.5, -1.5] on arm a while the stream is at P2 (moving
    at 0.1 m/s on b) would have left the drives without feedforward. Refused over the
    parameter service with the reason; the old model goes on."""
    h = start()
    before = h.send(h.setpoints, setpoint(EPOCH, P2, [0.0, 0.1, 0.0])).effort
    (result,) = h.set_parameters(change)
    assert not result.successful
    assert 'would get no force under the new robot' in result.reason and why in result.reason
    again = h.send(h.setpoints, setpoint(EPOCH + PERIOD, P2, [0.0, 0.1, 0.0])).effort
    np.testing.assert_allclose(again, before, rtol=0, atol=1e-9)
    (result,) = h.set_parameters([Parameter('platform.mass', value=6.0)])   # a good one
    assert result.successful, result.reason


def test_model_terms_full_includes_friction_rigid_body_does_not(start):
    friction = {'arm_a.friction.coulomb': 10.0, 'arm_a.friction.viscous': 50.0}
    q, qd, qdd = [0.8, 0.9, 0.8], [0.2, -0.1, 0.05], [0.5, 0.2, -1.0]
    forces = {}
    for terms in ('full', 'rigid_body'):
        h = start(acceleration_source='trajectory', model_terms=terms, **friction)
        forces[terms] = np.array(h.send(h.full, full_setpoint(EPOCH, q, qd, qdd)).effort)
    rigid = inverse_dynamics(PARAMS, np.array(q), np.array(qd), np.array(qdd))
    np.testing.assert_allclose(forces['rigid_body'], rigid, rtol=1e-12)
    np.testing.assert_allclose(forces['full'] - rigid, [10.0 + 50.0 * 0.2, 0.0, 0.0],
                               atol=1e-9)
