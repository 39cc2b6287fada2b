"""Soak run of the three-node pipeline at 1 kHz (not in CI): lost messages, memory, latency.

trajectory_node (setpoints at --rate) -> dynamics_node -> simulator_node (joint_states at
--rate, RK4 at 2 kHz), three processes, moving back and forth between the paper's P1 and P2
(quintic, 3 s a move) for --minutes. A recorder node in this process takes
joint_setpoints, joint_feedforward and joint_states as raw bytes (the stamp is read from the
CDR header: no deserialization, so the recorder stays light) and /diagnostics.

Reports, per minute: messages, the latency percentiles of joint_feedforward (its stamp is
the setpoint's planned time: trajectory node lateness + dynamics node + two hops) and the
age of joint_states on arrival (includes the simulator's `delay`), and each node's resident
memory. At the end: lost messages (target 0) on each hop, counted at rest after the
trajectory node has stopped, and each node's memory growth after the first minute
(target < 5 MB).

    python bench/soak_pipeline.py                    # 10 minutes at 1 kHz
    python bench/soak_pipeline.py --minutes 2 --nodes source
"""

import argparse
import math
import os
import signal
import struct
import subprocess
import sys
import time
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))

from isoglide_ros.cli.demo import NODES, find_executables  # noqa: E402
from isoglide_ros.paper import P1, P2  # noqa: E402

MOVE_DURATION = 3.0   # s: the quintic P1 <-> P2 within the trajectory node's default limits
PERCENTILES = (50, 90, 99, 99.9)


def parse_args():
    parser = argparse.ArgumentParser(description=__doc__.split('\n')[0])
    parser.add_argument('--minutes', type=float, default=10.0)
    parser.add_argument('--rate', type=float, default=1000.0,
                        help='setpoint and joint_states rate [Hz] (default 1000)')
    parser.add_argument('--nodes', choices=('auto', 'installed', 'build', 'source'),
                        default='auto', help='as for the demo (default auto)')
    parser.add_argument('--build-dir', default=str(Path(__file__).resolve().parents[1]
                                                   / 'build' / 'demo_ws'))
    parser.add_argument('--domain-id', type=int, default=1 + os.getpid() % 100)  # 0-101: safe on Linux
    return parser.parse_args()


def stamp_of(raw):
    """header.stamp [ns] of a serialized message that starts with a std_msgs/Header."""
    sec, nanosec = struct.unpack_from('<iI', raw, 4)   # after the 4-byte CDR encapsulation
    return sec * 1_000_000_000 + nanosec


def rss_mb(pid):
    with open(f'/proc/{pid}/status', encoding='ascii') as status:
        for line in status:
            if line.startswith('VmRSS:'):
                return int(line.split()[1]) / 1024.0
    return float('nan')


class Recorder:
    def __init__(self, context):
        from diagnostic_msgs.msg import DiagnosticArray, DiagnosticStatus
        from rclpy.node import Node
        from rclpy.qos import DurabilityPolicy, QoSProfile
        from sensor_msgs.msg import JointState

        self.node = Node('soak_recorder', context=context)
        self.clock = self.node.get_clock()
        self.stamps = {'joint_setpoints': [], 'joint_feedforward': [], 'joint_states': []}
        self.arrivals = {k: [] for k in self.stamps}
        deep = QoSProfile(depth=1000)
        self._subs = {}
        for topic in self.stamps:
            self._subs[topic] = self.node.create_subscription(
                JointState, topic, self._taker(topic), deep, raw=True)
        self.diagnostics = {}
        self.node.create_subscription(DiagnosticArray, '/diagnostics', self._on_diagnostics,
                                      50)
        self.status = []
        latched = QoSProfile(depth=1, durability=DurabilityPolicy.TRANSIENT_LOCAL)
        self.node.create_subscription(DiagnosticStatus, 'trajectory_node/status',
                                      self.status.append, latched)
        self.goal = self.node.create_publisher(JointState, 'joint_goal', 10)

    def _taker(self, topic):
        stamps, arrivals, now = self.stamps[topic], self.arrivals[topic], time.time_ns

        def take(raw):
            # then drain the queue, as the nodes do: the EventsExecutor may announce several
            # messages with one event, and would leave the rest waiting until they overflow
            sub = self._subs[topic]
            while raw is not None:
                arrivals.append(now())
                stamps.append(stamp_of(raw))
                with sub.handle:
                    taken = sub.handle.take_message(sub.msg_type, sub.raw)
                raw = taken[0] if taken else None
        return take

    def _on_diagnostics(self, msg):
        for status in msg.status:
            self.diagnostics[status.name] = {kv.key: kv.value for kv in status.values}


def main():
    args = parse_args()
    os.environ.update(ROS_DOMAIN_ID=str(args.domain_id),
                      ROS_AUTOMATIC_DISCOVERY_RANGE='LOCALHOST')
    os.environ.pop('ROS_LOCALHOST_ONLY', None)

    def progress(text):
        print(text, file=sys.stderr, flush=True)

    executables = find_executables(args, progress)
    executables.env.update(ROS_DOMAIN_ID=str(args.domain_id),
                           ROS_AUTOMATIC_DISCOVERY_RANGE='LOCALHOST')
    import rclpy
    from rclpy.experimental import EventsExecutor  # as the nodes: the recorder stays light

    from isoglide_ros.nodes.convert import joint_state

    rclpy.init(signal_handler_options=rclpy.SignalHandlerOptions.NO)
    recorder = Recorder(None)
    executor = EventsExecutor()
    executor.add_node(recorder.node)
    extra = {'trajectory_node': ['-p', 'goals:=[]', '-p', f'rate:={args.rate}',
                                 '-p', f'duration:={MOVE_DURATION}'],
             'dynamics_node': [],
             'simulator_node': ['-p', f'publish_rate:={args.rate}']}
    logs = Path('out') / 'soak'
    logs.mkdir(parents=True, exist_ok=True)
    processes = {}
    for name in NODES:
        with open(logs / f'{name}.log', 'w', encoding='utf-8') as log:
            processes[name] = subprocess.Popen(
                executables.commands[name] + ['--ros-args', '--params-file',
                                              executables.params_file] + extra[name],
                env=executables.env, stdin=subprocess.DEVNULL, stdout=log,
                stderr=subprocess.STDOUT, start_new_session=True)
    print(f'soak: {args.minutes:g} min at {args.rate:g} Hz, {executables.how}, '
          f'ROS_DOMAIN_ID={args.domain_id}, logs in {logs}/', flush=True)

    def spin(seconds):
        end = time.monotonic() + seconds
        while time.monotonic() < end:
            executor.spin_once(timeout_sec=0.1)   # runs what came in, then back here
            dead = [n for n, p in processes.items() if p.poll() is not None]
            if dead:
                raise SystemExit(f'soak: {dead[0]} died, see {logs / (dead[0] + ".log")}')

    try:
        deadline = time.monotonic() + 60
        while not (recorder.stamps['joint_states'] and recorder.stamps['joint_feedforward']
                   and recorder.status and recorder.goal.get_subscription_count()):
            if time.monotonic() > deadline:
                raise SystemExit('soak: the nodes did not come up within 60 s')
            spin(0.1)
        names = ('q_a', 'q_b', 'q_c')
        goals = [P2, P1]
        moves = 0
        start = time.monotonic()
        minute_mark = {k: 0 for k in recorder.stamps}
        rss = {n: [] for n in NODES}
        print(f'\n{"min":>4} {"setpoints":>9} {"forces":>7} {"states":>7} | '
              f'{"feedforward latency [ms] p50/p90/p99/p99.9/max":>44} | '
              f'{"joint_states age [ms] p50/p99/max":>33} | RSS [MB] traj/dyn/sim', flush=True)
        minute = 0
        while minute < math.ceil(args.minutes):
            status = recorder.status[-1].message
            if status == 'refused':
                raise SystemExit(f'soak: goal refused: {recorder.status[-1].values}')
            if status in ('holding', 'arrived') and moves == len(
                    [s for s in recorder.status if s.message == 'moving']):
                recorder.goal.publish(joint_state(names, 0, position=goals[moves % 2]))
                moves += 1
            spin(0.05)
            if time.monotonic() - start >= 60.0 * (minute + 1):
                minute += 1
                row = {}
                for topic in recorder.stamps:
                    n = len(recorder.stamps[topic])
                    st = np.array(recorder.stamps[topic][minute_mark[topic]:n])
                    ar = np.array(recorder.arrivals[topic][minute_mark[topic]:n])
                    row[topic] = (len(st), (ar - st) / 1e6)
                    minute_mark[topic] = n
                for name, process in processes.items():
                    rss[name].append(rss_mb(process.pid))
                ff = np.percentile(row['joint_feedforward'][1], PERCENTILES)
                age = np.percentile(row['joint_states'][1], (50, 99))
                print(f'{minute:4d} {row["joint_setpoints"][0]:9d} '
                      f'{row["joint_feedforward"][0]:7d} {row["joint_states"][0]:7d} | '
                      + '/'.join(f'{v:.2f}' for v in ff)
                      + f'/{row["joint_feedforward"][1].max():.1f}'.rjust(8) + ' | '
                      + '/'.join(f'{v:.2f}' for v in age)
                      + f'/{row["joint_states"][1].max():.1f} | '
                      + '/'.join(f'{rss[n][-1]:.1f}' for n in NODES[::-1]), flush=True)
        # at rest: stop the setpoints, let the counters settle, read them
        _sigint(processes['trajectory_node'])
        processes['trajectory_node'].wait(timeout=20)
        finished = processes.pop('trajectory_node')
        recorder.diagnostics.clear()
        spin(2.5)
        processes['trajectory_node'] = finished
    finally:
        codes = {}
        for name, process in processes.items():
            if process.poll() is None:
                _sigint(process)
        for name, process in processes.items():
            try:
                codes[name] = process.wait(timeout=20)
            except subprocess.TimeoutExpired:
                os.killpg(process.pid, signal.SIGKILL)
                codes[name] = 'killed'
        executor.remove_node(recorder.node)   # destroy_node would wait for the executor
        executor.shutdown()
        rclpy.try_shutdown()
    report(recorder, rss, codes, moves)


def _sigint(process):
    try:
        os.killpg(process.pid, signal.SIGINT)
    except ProcessLookupError:
        pass


def report(recorder, rss, codes, moves):
    dyn = recorder.diagnostics.get('isoglide_ros: dynamics_node', {})
    sim = recorder.diagnostics.get('isoglide_ros: simulator_node', {})
    seen = {k: len(v) for k, v in recorder.stamps.items()}
    sp, ff = set(recorder.stamps['joint_setpoints']), set(recorder.stamps['joint_feedforward'])
    print(f'\n{moves} moves; exit codes {codes}')
    print('lost messages (target 0):')
    if dyn:
        lost = seen['joint_setpoints'] - int(dyn['received'])
        print(f'  joint_setpoints -> dynamics_node:   {lost}  (recorder saw '
              f'{seen["joint_setpoints"]}, dynamics_node received {dyn["received"]}, '
              f'dropped {dyn["dropped"]}, published {dyn["published"]})')
    if dyn and sim:
        commands = int(sim['commands']) + int(sim['dropped'])
        print(f'  joint_feedforward -> simulator_node: {int(dyn["published"]) - commands}'
              f'  (dynamics_node published {dyn["published"]}, simulator_node took '
              f'{commands})')
        lost = int(dyn['published']) - seen['joint_feedforward']
        print(f'  joint_feedforward -> recorder:      {lost}')
    print(f'  setpoints seen without their feedforward (by stamp): {len(sp - ff)}')
    if sim:
        print(f'  simulator: {sim.get("slipped_steps", "?")} slipped steps, '
              f'{sim.get("published", "?")} joint_states published')
    print('memory (RSS) growth after the first minute (target < 5 MB):')
    for name, values in rss.items():
        if values:
            print(f'  {name:<16} {values[0]:7.1f} MB -> {values[-1]:7.1f} MB: '
                  f'{values[-1] - values[0]:+.2f} MB')


if __name__ == '__main__':
    main()
