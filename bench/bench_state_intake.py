"""What 1 kHz joint_states cost an rclpy process that ticks at 500 Hz, by how it takes them.

Each subject is a fresh process with an EventsExecutor spinning one node with a 500 Hz timer
(the trajectory node's skeleton), 8 s measured after 3 s, CPU from getrusage, beside a feeder
publishing joint_states at 1 kHz (bench/baseline_nodes.py states):

  timer              the timer alone, no states (the baseline)
  callback           a subscription of the spun node: an executor wake-up per message
  reader, taken      a reader node no executor spins, the newest taken in each tick (what
                     the trajectory node does: nodes/draining.StateTaker)

    PYTHONPATH=. .venv/bin/python bench/bench_state_intake.py [--seconds 8]
"""

import argparse
import os
import resource
import subprocess
import sys
import time

SUBJECTS = ('timer', 'callback', 'reader, taken')
BASELINES = os.path.join(os.path.dirname(os.path.abspath(__file__)), 'baseline_nodes.py')


def subject(mode: str, seconds: float) -> None:
    """Run one subject in this process and print its CPU share of one core [%]."""
    import rclpy
    from rclpy.experimental import EventsExecutor
    from rclpy.node import Node
    from sensor_msgs.msg import JointState

    from isoglide_ros.nodes.draining import Drain

    rclpy.init()
    node = Node('intake', namespace='/intake')
    executor = EventsExecutor()
    executor.add_node(node)
    drain = None
    if mode == 'reader, taken':
        reader = Node('intake_reader', namespace='/intake', start_parameter_services=False,
                      enable_rosout=False)
        drain = Drain()
        drain.subscription = reader.create_subscription(JointState, 'joint_states',
                                                        lambda msg: None, 1, raw=True)
    elif mode == 'callback':
        node.create_subscription(JointState, 'joint_states', lambda msg: None, 1, raw=True)
    node.create_timer(0.002, lambda: drain.take(1) if drain is not None else None)

    def cpu() -> float:
        usage = resource.getrusage(resource.RUSAGE_SELF)
        return usage.ru_utime + usage.ru_stime

    for measured in (False, True):   # 3 s to settle, then the measurement
        began, start = cpu(), time.monotonic()
        while time.monotonic() - start < (seconds if measured else 3.0):
            executor.spin_once(timeout_sec=0.1)
    print(f'{(cpu() - began) / seconds * 100:.2f}', flush=True)


def main(argv: list | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.split('\n\n')[0])
    parser.add_argument('--seconds', type=float, default=8.0)
    parser.add_argument('--subject', help=argparse.SUPPRESS)
    args = parser.parse_args(argv)
    if args.subject:
        subject(args.subject, args.seconds)
        return 0
    from isoglide_ros.tools.process_graph import use_local_domain
    use_local_domain()
    env = {**os.environ, 'PYTHONPATH': os.pathsep.join(filter(None, [
        os.path.dirname(os.path.dirname(BASELINES)), os.environ.get('PYTHONPATH')]))}
    shares = {}
    for mode in SUBJECTS:
        feeder = (None if mode == 'timer' else subprocess.Popen(
            [sys.executable, BASELINES, 'states', '--namespace', '/intake', '--rate', '1000'],
            env=env))
        try:
            out = subprocess.run([sys.executable, __file__, '--subject', mode, '--seconds',
                                  str(args.seconds)], env=env, capture_output=True, text=True,
                                 check=True)
            shares[mode] = float(out.stdout.split()[-1])
        finally:
            if feeder is not None:
                feeder.terminate()
                feeder.wait()
    print(f'joint_states at 1 kHz into a process ticking at 500 Hz, {args.seconds:g} s each')
    print(f'{"":20s} {"CPU % of a core":>16s} {"x timer":>8s}')
    for mode in SUBJECTS:
        print(f'{mode:20s} {shares[mode]:16.2f} {shares[mode] / shares["timer"]:8.2f}')
    return 0


if __name__ == '__main__':
    sys.exit(main())
