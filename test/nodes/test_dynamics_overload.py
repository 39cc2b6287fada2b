"""The dynamics node behind its input (issue 12): a backlog is served newest first, stale
setpoints are counted and get no force, and messages the queue lost are counted."""

import numpy as np

from dynamics_harness import PARAMS, setpoint
from node_helpers import spin_until
from isoglide_ros.planning.acceleration_estimator import differentiate
from isoglide_ros.model.dynamics import drive_forces
from isoglide_ros.nodes.convert import stamp_ns
from isoglide_ros.model.paper import P1, P2
from isoglide_ros.planning.trajectory import plan_quintic

EPOCH = 1_700_000_000 * 10**9   # ns
PERIOD = 2_000_000              # ns: 500 Hz


def burst(h, count, spin=True):
    """Publish `count` setpoints of a 1 s quintic without letting the node run, then spin;
    return (stamps [ns], q, qd) of the burst."""
    move = plan_quintic(np.array(P1), np.zeros(3), np.zeros(3), np.array(P2), 1.0)
    t = np.arange(count) * PERIOD
    q, qd, _ = move.at(0.2 + t / 1e9)
    stamps = EPOCH + t
    for i in range(count):
        h.setpoints.publish(setpoint(int(stamps[i]), q[i], qd[i]))
    if spin:
        spin_until(h.executor, lambda: False, timeout=1.0)
    return stamps, q, qd


def values(h):
    return {v.key: v.value for v in h.status().values}


def test_a_backlog_is_served_newest_first_and_its_stale_part_counted(start):
    """100 setpoints spanning 198 ms arrive at once (the node was stalled). Those more than
    stale_after = 50 ms older than the newest get no force and are counted stale; the newest
    get exactly the forces of the uninterrupted stream (the stale velocities still entered
    the q'' history)."""
    h = start(qos=200, node_qos={'depth': 200})
    stamps, q, qd = burst(h, 100)
    fresh = stamps >= stamps[-1] - 50_000_000
    assert 20 < fresh.sum() < 30
    out = {stamp_ns(m.header.stamp): m.effort for m in h.out}
    assert sorted(out) == list(stamps[fresh])
    qdd, _ = differentiate(stamps, qd)
    expected = drive_forces(PARAMS, q, qd, qdd)[fresh]
    np.testing.assert_allclose([out[s] for s in stamps[fresh]], expected, rtol=0, atol=1e-9)
    v = values(h)
    assert v['stale (no force, the node behind)'] == str((~fresh).sum())
    assert v['queue drops'] == '0'


def test_without_stale_after_every_setpoint_of_the_backlog_gets_its_force(start):
    h = start(qos=200, node_qos={'depth': 200}, stale_after=0.0)
    stamps, _, _ = burst(h, 100)
    assert len(h.out) == 100
    assert values(h)['stale (no force, the node behind)'] == '0'


def test_messages_lost_in_a_full_queue_are_counted(start):
    """A QoS depth of 10: two setpoints taken in one wake-up (the second, taken from the queue,
    carries the publisher's sequence number: the baseline), then a burst of 60 while the
    node does not run. The reader's history keeps the newest 10, and the gap in the
    sequence numbers is counted as queue drops: exactly the 50 lost."""
    h = start(qos=100, node_qos={'depth': 10})
    burst(h, 2, spin=False)
    spin_until(h.executor, lambda: len(h.out) == 2, timeout=2.0)
    stamps, _, _ = burst(h, 60)
    got = sorted(stamp_ns(m.header.stamp) for m in h.out[2:])
    assert got == list(stamps[-len(got):]) and len(got) <= 10
    v = values(h)
    assert int(v['queue drops']) == 62 - int(v['received']) == 50
