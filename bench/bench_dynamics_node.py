"""End-to-end latency setpoint -> feedforward of the dynamics node, beside a bare relay.

In one run, a sender publishes JointState setpoints of the paper move (out and back,
stamped with their planned times on a grid of 1 / rate, as the trajectory node stamps its
stream; built before each phase) to two subjects running side by side as processes: a bare
relay (subscribe, republish the same message, no computation: the floor of rclpy's
transport) and the dynamics node. A receiver process, standing for the drive, notes the
arrival time of each answer. Phases alternate (relay 1 kHz, dynamics 1 kHz, relay 2 kHz,
dynamics 2 kHz, for several rounds) so that both subjects see the same machine load.
Latency = arrival - send time: p50, p99, max; lost = sent - received. A sender more than a
period late skips the setpoints it missed (as the trajectory node does): 'sched.' counts
the setpoints planned, 'sent' those sent.

QoS on every endpoint: reliable, keep last `--depth` (100; the node's own default is 1000),
volatile.
The dynamics node's forces are checked against inverse_dynamics at the exact states of the
stream before any figure is printed, and its own counts (from /diagnostics) say whether a
loss happened before it or after it.

CPU: each subject's process CPU time (isoglide_ros.tools.process_graph, from /proc) over its
own phases (warm-up and settling included), per message sent to it, and as a % of one core
over those phases; the ratio is to the relay's CPU per message at the same rate. The
processes run on isoglide_ros.tools.process_graph (the nodes from the source tree).

    PYTHONPATH=. .venv/bin/python bench/bench_dynamics_node.py [--seconds 1] [--rounds 6]
        [--depth 100] [--json out.json]

Target: the dynamics node adds at most 30 % to the relay's median latency and loses
nothing at 2 kHz. The exit status is 0 when both hold.
"""

import argparse
import gc
import json
import math
import os
import signal
import sys
import tempfile
import time

import numpy as np

from baseline_nodes import qos as _qos  # bench/ is the script's folder
from cpu_table import CpuCount, print_cpu_table
from isoglide_ros.constants import NS_PER_S, S_PER_NS
from isoglide_ros.tools.executables import Executables
from isoglide_ros.tools.process_graph import NodeGraph, use_local_domain

BASELINES = os.path.join(os.path.dirname(os.path.abspath(__file__)), 'baseline_nodes.py')
CONFIG = str(Executables.source().params_file)
NAMES = ['q_a', 'q_b', 'q_c']
RATES = (1000, 2000)       # Hz
SUBJECTS = ('relay', 'dynamics_node')
NAMESPACES = {'relay': '/bench_relay', 'dynamics_node': '/bench_dynamics'}
WARMUP = 0.3               # s at the start of each phase, not measured
SETTLE = 0.3               # s after each phase, for stragglers


# --- the receiver (run as a process of this file) -----------------------------------


def receive_main(path, depth):
    """Record (subject, stamp, arrival, effort) of every answer until SIGINT, then save.

    The receiver stands for the drive: it waits on its subscriptions with a bare wait set
    and takes messages directly, without rclpy's executor (~150 us of Python per message
    here), so that its own cost stays out of the latency it measures.
    """
    import rclpy
    from rclpy.impl.implementation_singleton import rclpy_implementation as _rclpy
    from rclpy.node import Node
    from sensor_msgs.msg import JointState
    rclpy.init(args=[])
    stop = []
    signal.signal(signal.SIGINT, lambda *_: stop.append(True))
    node = Node('bench_receiver')
    topics = [NAMESPACES[s] + '/joint_feedforward' for s in SUBJECTS]
    subs = [node.create_subscription(JointState, t, lambda _: None, _qos(depth))
            for t in topics]
    rows = []   # (subject index, stamp, arrival, F_a, F_b, F_c)
    clock = time.time_ns
    wait_set = _rclpy.WaitSet(len(subs), 0, 0, 0, 0, 0, node.context.handle)
    ready = False
    gc.freeze()    # no collector pause over the imports' objects while it records
    try:
        while not stop:
            if not ready and all(node.count_publishers(t) for t in topics):
                print('ready', flush=True)
                ready = True
            wait_set.clear_entities()
            for sub in subs:
                wait_set.add_subscription(sub.handle)
            wait_set.wait(50_000_000)  # ns
            for k, sub in enumerate(subs):
                while True:
                    taken = sub.handle.take_message(JointState, False)
                    if taken is None:
                        break
                    arrival = clock()
                    msg = taken[0]
                    effort = tuple(msg.effort) if len(msg.effort) == 3 else (math.nan,) * 3
                    rows.append((k, msg.header.stamp.sec * NS_PER_S
                                 + msg.header.stamp.nanosec, arrival) + effort)
    finally:
        data = np.array(rows, dtype=object).reshape(-1, 6)
        np.savez(path, subject=data[:, 0].astype(np.int64), stamps=data[:, 1].astype(np.int64),
                 arrivals=data[:, 2].astype(np.int64), efforts=data[:, 3:].astype(float))
        node.destroy_node()
        rclpy.try_shutdown()


# --- the sender and the driver ------------------------------------------------------


def paper_state(t):
    """(q, qd) of the paper's quintic at time t [s], out and back (period 20 s), as Python
    floats (cheap enough to call per message)."""
    from isoglide_ros.model.paper import DURATION, P1, P2
    t = t % (2 * DURATION)
    forward = t < DURATION
    s = (t if forward else t - DURATION) / DURATION
    a, b = (P1, P2) if forward else (P2, P1)
    shape = 10 * s**3 - 15 * s**4 + 6 * s**5
    rate = (30 * s**2 - 60 * s**3 + 30 * s**4) / DURATION
    return ([a[k] + (b[k] - a[k]) * shape for k in range(3)],
            [(b[k] - a[k]) * rate for k in range(3)])


def paper_states(t):
    """(q, qd, qdd) of the same move at times t [s], arrays (N, 3)."""
    from isoglide_ros.model.paper import DURATION, P1, P2
    t = np.asarray(t) % (2 * DURATION)
    forward = (t < DURATION)[:, None]
    s = np.where(forward[:, 0], t, t - DURATION)[:, None] / DURATION
    a = np.where(forward, P1, P2)
    d = np.where(forward, np.subtract(P2, P1), np.subtract(P1, P2))
    return (a + d * (10 * s**3 - 15 * s**4 + 6 * s**5),
            d * (30 * s**2 - 60 * s**3 + 30 * s**4) / DURATION,
            d * (60 * s - 180 * s**2 + 120 * s**3) / DURATION**2)


def prepare(joint_state, rate, seconds, start_ns):
    """The messages of one phase, built before it starts: stamped with their planned times
    t0 + k / rate from now on (as the trajectory node stamps its stream)."""
    t0 = time.time_ns() + 500_000_000   # 0.5 s ahead: time to build them
    period = NS_PER_S / rate
    stamps = [t0 + round(k * period) for k in range(int(rate * seconds))]
    msgs = []
    for stamp in stamps:
        q, qd = paper_state((stamp - start_ns) * S_PER_NS)
        msgs.append(joint_state(NAMES, stamp, q, qd))
    return np.array(stamps, dtype=np.int64), msgs


def send(pub, joint_state, rate, seconds, start_ns, on_start=None):
    """Publish a phase (WARMUP, then `seconds`) at its planned times; return the stamps
    sent after the warm-up, their send times [ns] and how many were sent in all.
    `on_start()` is called just before the first setpoint (its messages built, the wait
    for its time over).

    Like the trajectory node, a sender that wakes up more than a period late skips the
    setpoints it missed instead of publishing them in a burst (a stalled sender would
    otherwise flood every queue and count its own stall as the subject's loss).
    """
    stamps, msgs = prepare(joint_state, rate, WARMUP + seconds, start_ns)
    measured = stamps[0] + round(WARMUP * NS_PER_S)
    period = NS_PER_S / rate
    sent, times = [], []
    clock = time.time_ns
    gc.collect()
    first = int(stamps[0]) - clock()
    if first > 0:
        time.sleep(first * S_PER_NS)
    if on_start is not None:
        on_start()
    gc.disable()   # no collector pause inside the phase (it lasts seconds)
    try:
        for stamp, msg in zip(stamps.tolist(), msgs):
            now = clock()
            if now > stamp + period:
                continue                       # more than a period late: skip it
            if stamp > now:
                time.sleep((stamp - now) * S_PER_NS)
            times.append(clock())
            pub.publish(msg)
            sent.append(stamp)
    finally:
        gc.enable()
    sent, times = np.array(sent, dtype=np.int64), np.array(times, dtype=np.int64)
    return sent[sent >= measured], times[sent >= measured], len(sent)


def check_forces(stamps, efforts, start_ns):
    """The dynamics node's forces equal inverse_dynamics at the exact (q, qd, qdd) of the
    stream within 1e-3 N, wherever the received stream is regular (the two spacings before
    a sample <= 1 ms: then the node differentiated over the same samples; away from the
    start rule's samples and from long, uneven spacings); returns the largest error [N]."""
    from isoglide_ros.model.dynamics import inverse_dynamics
    from isoglide_ros.model.params import RobotParams
    params = RobotParams.from_yaml(CONFIG)
    assert len(stamps) > 100 and np.isfinite(efforts).all(), 'no forces received'
    spacing = np.diff(stamps, prepend=stamps[0] - NS_PER_S)
    regular = (spacing <= 1_000_000) & (np.roll(spacing, 1) <= 1_000_000)
    regular[:2] = False
    pick = np.flatnonzero(regular)[::7]
    assert len(pick) > 100, 'too few regular samples to check the forces'
    exact = inverse_dynamics(params, *paper_states((stamps[pick] - start_ns) * S_PER_NS))
    error = float(np.abs(efforts[pick] - exact).max())
    assert error < 1e-3, f'dynamics_node forces off by {error} N'
    return error


def summarize(phases, data, seconds):
    """Latency and losses per subject and rate, over all rounds."""
    figures = {}
    for k, subject in enumerate(SUBJECTS):
        mine = data['subject'] == k
        arrival = dict(zip(data['stamps'][mine].tolist(), data['arrivals'][mine].tolist()))
        for rate in RATES:
            latencies, lost, bursts, sent_total = [], 0, [], 0
            for name, r, (sent, times, _) in phases:
                if name != subject or r != rate:
                    continue
                sent_total += len(sent)
                missing = np.array([s not in arrival for s in sent.tolist()])
                lost += int(missing.sum())
                latencies += [arrival[s] - t for s, t in zip(sent.tolist(), times.tolist())
                              if s in arrival]
                edges = np.diff(np.concatenate([[0], missing.astype(int), [0]]))
                bursts += (np.flatnonzero(edges == -1) - np.flatnonzero(edges == 1)).tolist()
            lat = np.array(latencies) * 1e-3
            p50, p99, top = np.percentile(lat, (50, 99, 100)) if len(lat) else (math.nan,) * 3
            scheduled = sum(int(rate * seconds) for name, r, _ in phases
                            if name == subject and r == rate)
            figures.setdefault(subject, {})[rate] = {
                'scheduled': scheduled, 'sent': sent_total, 'lost': lost,
                'loss_bursts': len(bursts),
                'longest_burst': max(bursts, default=0),
                'p50_us': float(p50), 'p99_us': float(p99), 'max_us': float(top)}
    return figures


def run_phases(args, graph, pubs, joint_state):
    """The alternating phases; returns (phases, start_ns, {(subject, rate): CpuCount}),
    the CPU of each subject from its phase's first setpoint to the end of its settling."""
    start_ns = time.time_ns()
    phases = []
    cpu = {(s, r): CpuCount() for s in SUBJECTS for r in RATES}
    for _ in range(args.rounds):
        for rate in RATES:
            for subject in SUBJECTS:
                began = []

                def on_start(subject=subject):
                    began[:] = [graph[subject].cpu_seconds(), time.monotonic()]

                phase = send(pubs[subject], joint_state, rate, args.seconds, start_ns,
                             on_start)
                phases.append((subject, rate, phase))
                time.sleep(SETTLE)
                cpu[subject, rate].add(graph[subject].cpu_seconds() - began[0], phase[2],
                                       time.monotonic() - began[1])
    return phases, start_ns, cpu


def main(argv=None):
    parser = argparse.ArgumentParser(description=__doc__.split('\n\n')[0])
    parser.add_argument('--seconds', type=float, default=1.0,
                        help='measured time per subject, rate and round [s]')
    parser.add_argument('--rounds', type=int, default=6,
                        help='alternations of the subjects (more: fairer under load)')
    parser.add_argument('--depth', type=int, default=100,
                        help="QoS depth everywhere, the node's too (its default: 1000)")
    parser.add_argument('--json', help='also write the figures to this file')
    parser.add_argument('--receive', metavar='PATH', help=argparse.SUPPRESS)
    args = parser.parse_args(argv)
    if args.receive:
        return receive_main(args.receive, args.depth)

    use_local_domain()
    import rclpy
    from rclpy.node import Node
    from diagnostic_msgs.msg import DiagnosticArray
    from rclpy.executors import SingleThreadedExecutor
    from sensor_msgs.msg import JointState
    from isoglide_ros.nodes.convert import joint_state

    rclpy.init(args=[])
    node = Node('bench_sender')
    pubs = {s: node.create_publisher(JointState, NAMESPACES[s] + '/joint_setpoints',
                                     _qos(args.depth)) for s in SUBJECTS}
    counts = {}   # the dynamics node's own counts, from its diagnostics

    def on_diagnostics(msg):
        for status in msg.status:
            if status.hardware_id == NAMESPACES['dynamics_node'] + '/dynamics_node':
                counts.update({v.key: v.value for v in status.values})

    node.create_subscription(DiagnosticArray, '/diagnostics', on_diagnostics, 10)
    relay_ns = NAMESPACES['relay']
    with tempfile.TemporaryDirectory() as tmp, NodeGraph(Executables.source()) as graph:
        path = os.path.join(tmp, 'received.npz')
        graph.start_command('relay', [
            sys.executable, BASELINES, 'relay', '--input', f'{relay_ns}/joint_setpoints',
            '--output', f'{relay_ns}/joint_feedforward', '--depth', str(args.depth),
            '--namespace', relay_ns])
        ns = NAMESPACES['dynamics_node']
        graph.start('dynamics_node', namespace=ns, overrides={
            f'qos_overrides.{ns}/joint_setpoints.subscription.depth': args.depth,
            f'qos_overrides.{ns}/joint_feedforward.publisher.depth': args.depth})
        graph.start_command('receiver', [sys.executable, __file__, '--receive', path,
                                         '--depth', str(args.depth)])
        try:
            graph.wait(lambda: all(p.get_subscription_count() for p in pubs.values()), 30,
                       'waiting for the subjects to subscribe')
            graph.wait_for_output('receiver', 'ready')
            time.sleep(1.0)  # let every pair of endpoints match
            phases, start_ns, cpu = run_phases(args, graph, pubs, joint_state)
            executor = SingleThreadedExecutor()
            executor.add_node(node)
            deadline = time.monotonic() + 1.5   # the queued statuses, then a fresh one
            while time.monotonic() < deadline:
                executor.spin_once(timeout_sec=0.05)
        finally:
            graph.stop(['receiver'])   # it saves what it received on SIGINT
            graph.stop()
            node.destroy_node()
            rclpy.try_shutdown()
        data = dict(np.load(path))
    mine = data['subject'] == SUBJECTS.index('dynamics_node')
    error = check_forces(data['stamps'][mine], data['efforts'][mine], start_ns)
    figures = summarize(phases, data, args.seconds)

    print(f'QoS reliable, keep last {args.depth}; {args.rounds} rounds of {args.seconds:g} s '
          f'per subject and rate; forces checked (max error {error:.1e} N)')
    print(f'{"subject":<14}{"rate":>6}{"sched.":>7}{"sent":>7}{"lost":>6}{"bursts":>7}'
          f'{"longest":>8}{"p50 us":>9}{"p99 us":>9}{"max us":>9}')
    for name, per_rate in figures.items():
        for rate, r in per_rate.items():
            print(f'{name:<14}{rate:>6}{r["scheduled"]:>7}{r["sent"]:>7}{r["lost"]:>6}'
                  f'{r["loss_bursts"]:>7}'
                  f'{r["longest_burst"]:>8}{r["p50_us"]:>9.0f}{r["p99_us"]:>9.0f}'
                  f'{r["max_us"]:>9.0f}')
    sent = sum(n for name, _, (_, _, n) in phases if name == 'dynamics_node')
    print(f'dynamics_node itself: received {counts.get("received", "?")}, published '
          f'{counts.get("published", "?")}, dropped {counts.get("dropped", "?")} '
          f'of {sent} sent to it (warm-ups included)')
    ok = True
    for rate in RATES:
        relay = figures['relay'][rate]['p50_us']
        dyn = figures['dynamics_node'][rate]['p50_us']
        added = (dyn - relay) / relay
        ok &= added <= 0.30
        print(f'{rate} Hz: dynamics_node median {dyn:.0f} us vs relay {relay:.0f} us: '
              f'{added:+.0%} (target <= +30 %)')
    lost = figures['dynamics_node'][2000]['lost']
    ok &= lost == 0
    print(f'2000 Hz: dynamics_node lost {lost} of {figures["dynamics_node"][2000]["sent"]} '
          f'(target 0)')
    print()
    print_cpu_table([(f'{s} {r} Hz', cpu[s, r], cpu['relay', r])
                     for r in RATES for s in SUBJECTS],
                    'CPU per setpoint sent, over each subject\'s own phases '
                    '(x baseline: vs the relay at the same rate)')
    if args.json:
        with open(args.json, 'w', encoding='utf-8') as stream:
            json.dump({'depth': args.depth, 'rounds': args.rounds, 'seconds': args.seconds,
                       'force_error_N': error, 'figures': figures,
                       'cpu': {f'{s} {r}': c.figures() for (s, r), c in cpu.items()}},
                      stream, indent=2)
    return 0 if ok else 1


if __name__ == '__main__':
    sys.exit(main())
