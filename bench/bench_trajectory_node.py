"""The trajectory node's setpoint stream (rate, period jitter) and the cost of a replan.

Stream: for each rate (500 Hz, 1 kHz) the node runs as its own process on the shared
parameter file, with joint_states at 1 kHz coming in (bench/baseline_nodes.py `states`, as a
joint_state_broadcaster publishes them, following the setpoints: the node starts from them
and supervises its move; the timer baseline gets a feeder too, which reads its setpoints),
running the paper's quintic P1 -> P2 in 10 s as a start-up goal, then holding;
this process receives `joint_setpoints` with a bare wait-set loop (no executor) and notes
each arrival (CLOCK_REALTIME, ns, the clock of the node's stamps). After 0.5 s of warm-up,
over `--seconds` (10 s):

- achieved rate = (messages - 1) / arrival span; missing = grid periods without a setpoint
  (the node skips a period when its timer ran a whole period late, or one was lost);
- period = time between two arrivals: p50 / p99 / max, and its jitter |period - 1 / rate|;
- latency = arrival - stamp (planned time): timer lateness + evaluation + transport.

Before any figure is printed the setpoints are checked against the library's quintic at
their stamps (start time from the node's ~/status).

Replan: a goal during a Ruckig move, timed in one process without ROS transport: the
library's plan_ruckig from a mid-move state, check_path of the new path, and the node's
whole joint_goal callback (message -> arrays, plan, check, status) while it moves.

CPU: after each rate's stream, the same stream from a bare timer node (bench/baseline_nodes.py
`timer`: the same two messages a tick, refilled from a fixed state, the same `run`, timer and
subscriber; the floor of any node that streams these setpoints), then from the same timer
subscribing joint_states too (`timer --subscribe-states`: the floor of one that also reads
the measured state, as the trajectory node does). For each, the process CPU
time (isoglide_ros.tools.process_graph, from /proc) over the measured window, per tick
received (a tick is two messages), as a % of one core, and the trajectory node's ratio to
the timer's per tick.

    PYTHONPATH=. .venv/bin/python bench/bench_trajectory_node.py [--seconds 10] [--json f]
"""

import argparse
import json
import os
import sys
import time
import timeit

import numpy as np

from cpu_table import CpuCount, print_cpu_table  # bench/ is the script's folder
from isoglide_ros.constants import NS_PER_S
from isoglide_ros.tools.executables import Executables
from isoglide_ros.tools.process_graph import NodeGraph, use_local_domain

BASELINES = os.path.join(os.path.dirname(os.path.abspath(__file__)), 'baseline_nodes.py')
CONFIG = str(Executables.source().params_file)
SUBJECTS = ('trajectory_node', 'trajectory_node fused', 'timer', 'timer + joint_states')
RATES = (500, 1000)   # Hz
STATES_RATE = 1000.0  # Hz of the joint_states coming in
WARMUP = 0.5          # s, not measured
NAMESPACE = f'/bench_trajectory_{os.getpid()}'   # apart from other runs on the same domain
TIMER_NAMESPACE = NAMESPACE + '_timer'
READER_NAMESPACE = NAMESPACE + '_reader'   # the timer that subscribes joint_states too


def receive(node, seconds, namespace, process):
    """(stamps, arrivals, positions, start_time, cpu) of joint_setpoints under `namespace`
    for WARMUP + seconds from the first one; start_time [ns] of the move, from the node's
    status; cpu: a CpuCount of `process` over the `seconds` after the warm-up."""
    from diagnostic_msgs.msg import DiagnosticStatus
    from rclpy.impl.implementation_singleton import rclpy_implementation as _rclpy
    from rclpy.qos import DurabilityPolicy, QoSProfile
    from sensor_msgs.msg import JointState
    from trajectory_msgs.msg import JointTrajectory
    setpoints = node.create_subscription(JointState, f'{namespace}/joint_setpoints',
                                         lambda _: None, 100)
    # both setpoint topics and the feedforward have a reader, as in a pipeline with a
    # recorder: the node writes all it would write (it skips a topic nobody reads)
    others = [node.create_subscription(JointTrajectory, f'{namespace}/joint_setpoints_full',
                                       lambda _: None, 100),
              node.create_subscription(JointState, f'{namespace}/joint_feedforward',
                                       lambda _: None, 100)]
    status = node.create_subscription(
        DiagnosticStatus, f'{namespace}/trajectory_node/status', lambda _: None,
        QoSProfile(depth=10, durability=DurabilityPolicy.TRANSIENT_LOCAL))
    wait_set = _rclpy.WaitSet(4, 0, 0, 0, 0, 0, node.context.handle)
    stamps, arrivals, positions, start = [], [], [], None
    deadline = time.monotonic() + 60.0
    end = None
    measured = None   # (CPU s, monotonic s, setpoints so far) at the warm-up's end
    try:
        while time.monotonic() < (end or deadline):
            if measured is None and end is not None and time.monotonic() >= end - seconds:
                measured = (process.cpu_seconds(), time.monotonic(), len(stamps))
            wait_set.clear_entities()
            wait_set.add_subscription(setpoints.handle)
            wait_set.add_subscription(status.handle)
            for other in others:
                wait_set.add_subscription(other.handle)
            wait_set.wait(50_000_000)
            for other in others:
                while other.handle.take_message(other.msg_type, True) is not None:
                    pass
            while (taken := setpoints.handle.take_message(JointState, False)) is not None:
                arrivals.append(time.time_ns())
                stamp = taken[0].header.stamp
                stamps.append(stamp.sec * NS_PER_S + stamp.nanosec)
                positions.append(tuple(taken[0].position))
                if end is None:
                    end = time.monotonic() + WARMUP + seconds
            while (taken := status.handle.take_message(DiagnosticStatus, False)) is not None:
                values = {v.key: v.value for v in taken[0].values}
                if taken[0].message == 'moving':
                    start = int(values['start_time'])
        cpu = CpuCount()
        if measured is not None:
            cpu.add(process.cpu_seconds() - measured[0], len(stamps) - measured[2],
                    time.monotonic() - measured[1])
    finally:
        for subscription in [setpoints, status] + others:
            node.destroy_subscription(subscription)
    if end is None:
        raise RuntimeError('no setpoint received')
    return (np.array(stamps, dtype=np.int64), np.array(arrivals, dtype=np.int64),
            np.array(positions), start, cpu)


def check_stream(stamps, positions, start):
    """The setpoints are the paper's quintic (library) at their stamps."""
    from isoglide_ros.model.paper import DURATION, P1, P2
    from isoglide_ros.planning.trajectory import plan_quintic
    assert start is not None, 'no moving status received'
    move = plan_quintic(P1, (0, 0, 0), (0, 0, 0), P2, duration=DURATION)
    pick = np.arange(0, len(stamps), 97)
    expected = move.at((stamps[pick] - start) / NS_PER_S)[0]
    error = np.abs(positions[pick] - expected).max()
    assert error < 1e-12, f'setpoints off the library trajectory by {error} m'
    assert np.all(np.diff(stamps) > 0), 'stamps not strictly increasing'


def stream_figures(rate, seconds, node):
    """The trajectory node's stream at `rate`: its figures, and the CpuCount of the node
    and of the timer baseline (run after it, on the same terms)."""
    from isoglide_ros.model.paper import P2
    cpu = {}
    job = {'rate': float(rate), 'goals': list(P2)}
    with NodeGraph(Executables.source()) as graph:
        # the feeders follow joint_setpoints, so each subject (the timer too) publishes to
        # the same two readers: this process and its feeder
        for k, ns in enumerate((NAMESPACE, NAMESPACE + '_f', TIMER_NAMESPACE,
                                READER_NAMESPACE)):
            graph.start_command(f'states{k}', [sys.executable, BASELINES, 'states',
                                               '--namespace', ns, '--rate', str(STATES_RATE)])
        process = graph.start('trajectory_node', namespace=NAMESPACE, overrides=job)
        stamps, arrivals, positions, start, cpu['trajectory_node'] = receive(
            node, seconds, NAMESPACE, process)
        graph.stop(['trajectory_node'])
        fused = graph.start('fused', executable='trajectory_node', namespace=NAMESPACE + '_f',
                            overrides={**job, 'publish_feedforward': True})
        cpu['trajectory_node fused'] = receive(node, seconds, NAMESPACE + '_f', fused)[4]
        graph.stop(['fused'])
        timer = graph.start_command('timer', [sys.executable, BASELINES, 'timer',
                                              '--namespace', TIMER_NAMESPACE,
                                              '--rate', str(float(rate))])
        cpu['timer'] = receive(node, seconds, TIMER_NAMESPACE, timer)[4]
        graph.stop(['timer'])
        reader = graph.start_command('reader', [sys.executable, BASELINES, 'timer',
                                                '--namespace', READER_NAMESPACE,
                                                '--rate', str(float(rate)),
                                                '--subscribe-states'])
        cpu['timer + joint_states'] = receive(node, seconds, READER_NAMESPACE, reader)[4]
    check_stream(stamps, positions, start)
    keep = arrivals >= arrivals[0] + WARMUP * NS_PER_S
    stamps, arrivals = stamps[keep], arrivals[keep]
    period_ns = NS_PER_S / rate
    periods = np.diff(arrivals) / 1e3                       # us
    jitter = np.abs(periods - period_ns / 1e3)
    latency = (arrivals - stamps) / 1e3
    grid = round((stamps[-1] - stamps[0]) / period_ns) + 1
    pct = (50, 99, 100)
    return {
        'received': int(len(stamps)), 'missing': int(grid - len(stamps)),
        'achieved_rate': (len(arrivals) - 1) / ((arrivals[-1] - arrivals[0]) / NS_PER_S),
        'period_us': dict(zip(('p50', 'p99', 'max'), np.percentile(periods, pct).tolist())),
        'jitter_us': dict(zip(('p50', 'p99', 'max'), np.percentile(jitter, pct).tolist())),
        'latency_us': dict(zip(('p50', 'p99', 'max'), np.percentile(latency, pct).tolist())),
    }, cpu


def replan_figures(repeat=200):
    """Cost of one Ruckig replan mid-move [us]: library plan, check_path, node callback."""
    import rclpy
    from rclpy.logging import LoggingSeverity
    from rclpy.parameter import Parameter
    from sensor_msgs.msg import JointState
    from isoglide_ros.nodes.trajectory_node import TrajectoryNode
    from isoglide_ros.model.paper import P1, P2
    from isoglide_ros.model.params import RobotParams
    from isoglide_ros.planning.trajectory import check_path, plan_ruckig
    limits = ([0.2] * 3, [0.5] * 3, [5.0] * 3)   # the node's defaults
    params = RobotParams.from_yaml(CONFIG)
    rng = np.random.default_rng(1)
    move = plan_ruckig(P1, [0] * 3, [0] * 3, P2, *limits)
    goals = P1 + rng.uniform(0.0, 0.25, (repeat, 3)) * np.sign(np.subtract(P2, P1))
    states = [move.at(t) for t in rng.uniform(0.1, 0.9, repeat) * move.duration]
    plans = [plan_ruckig(*s, g, *limits) for s, g in zip(states, goals)]
    for plan, goal in zip(plans, goals):   # check before timing: a move to the goal
        assert np.array_equal(plan.at(plan.duration)[0], goal)
    figures = {}
    timings = {'plan_ruckig': [timeit.timeit(lambda s=s, g=g: plan_ruckig(*s, g, *limits),
                                             number=1) for s, g in zip(states, goals)],
               'check_path': [timeit.timeit(lambda p=p: check_path(params, p), number=1)
                              for p in plans]}
    context = rclpy.Context()
    rclpy.init(context=context)
    try:
        node = TrajectoryNode(context=context, namespace=NAMESPACE,
                              cli_args=['--ros-args', '--params-file', CONFIG],
                              parameter_overrides=[
                                  Parameter('generator', value='ruckig'),
                                  Parameter('goals', value=list(P2)),
                                  Parameter('start_from', value='initial_position'),
                                  Parameter('state_timeout', value=0.0)])
        node.get_logger().set_level(LoggingSeverity.WARN)
        node._tick()                                 # start the paper move
        names = list(params.joint_names)
        callback = []
        for goal in goals:
            time.sleep(0.002)
            node._tick()                             # the move goes on: replan mid-move
            msg = JointState(name=names, position=goal.tolist())
            start = time.perf_counter()
            node._on_goal('joint_goal', msg)
            callback.append(time.perf_counter() - start)
            assert node.status.get('state') == 'moving', node.status.fields
        timings['node joint_goal callback'] = callback
        node.destroy_node()
    finally:
        rclpy.try_shutdown(context=context)
    for name, values in timings.items():
        us = np.array(values) * 1e6
        figures[name] = dict(zip(('p50', 'p99', 'max'),
                                 np.percentile(us, (50, 99, 100)).tolist()))
    figures['check_path samples p50'] = float(np.median([
        len(check_path(params, p)) for p in plans]))
    return figures


def main(argv=None):
    parser = argparse.ArgumentParser(description=__doc__.split('\n\n')[0])
    parser.add_argument('--seconds', type=float, default=10.0, help='measured time per rate')
    parser.add_argument('--json', help='also write the figures to this file')
    args = parser.parse_args(argv)
    use_local_domain()
    import rclpy
    from rclpy.node import Node
    rclpy.init()
    node = Node('bench_trajectory_receiver')
    figures = {'stream': {}}
    cpu = {}
    try:
        for rate in RATES:
            figures['stream'][rate], cpu[rate] = stream_figures(rate, args.seconds, node)
    finally:
        node.destroy_node()
        rclpy.try_shutdown()
    figures['replan'] = replan_figures()

    print(f'stream over {args.seconds:g} s (paper move, then holding):')
    print(f'{"rate":>6}{"recv":>7}{"miss":>6}{"achieved":>10}  {"period us p50/p99/max":>24}'
          f'  {"jitter us p50/p99/max":>22}  {"latency us p50/p99/max":>23}')
    for rate, r in figures['stream'].items():
        cells = ['/'.join(f'{r[k][p]:.0f}' for p in ('p50', 'p99', 'max'))
                 for k in ('period_us', 'jitter_us', 'latency_us')]
        print(f'{rate:>6}{r["received"]:>7}{r["missing"]:>6}{r["achieved_rate"]:>10.1f}  '
              f'{cells[0]:>24}  {cells[1]:>22}  {cells[2]:>23}')
    print('replan mid-move (ruckig, default limits), us p50 / p99 / max:')
    for name, r in figures['replan'].items():
        if isinstance(r, dict):
            print(f'  {name:<26}{r["p50"]:>8.0f}{r["p99"]:>8.0f}{r["max"]:>8.0f}')
        else:
            print(f'  {name:<26}{r:>8.0f}')
    print()
    print_cpu_table([(f'{s} {r} Hz', cpu[r][s], cpu[r]['timer']) for r in RATES
                     for s in SUBJECTS],
                    'CPU per tick received (two messages; fused: three, the third with the '
                    'forces), over the measured window\n(x baseline: vs the bare timer node '
                    'at the same rate)', unit='tick')
    print()
    print_cpu_table([(f'{s} {r} Hz', cpu[r][s], cpu[r]['timer + joint_states'])
                     for r in RATES for s in SUBJECTS[:2]],
                    'the same, against a timer node that also subscribes the 1 kHz '
                    'joint_states\n(a callback per message keeping the newest)', unit='tick')
    figures['cpu'] = {f'{s} {r}': cpu[r][s].figures() for r in RATES for s in SUBJECTS}
    if args.json:
        with open(args.json, 'w', encoding='utf-8') as stream:
            json.dump(figures, stream, indent=2)
    return 0


if __name__ == '__main__':
    sys.exit(main())
