"""The benches' baseline nodes: the floor of rclpy for what the package's nodes do.

Each is spun by the package's own `isoglide_ros.nodes.run.run` (same executor, gc settings,
shutdown), so beside a package node only the work differs:

  relay   subscribes a JointState topic and republishes the same message, no computation:
          the floor of a node that answers a stream (baseline of the dynamics node).
  timer   a timer at a rate that refills and publishes, each tick, the trajectory node's
          two messages (JointState q, qd on joint_setpoints; JointTrajectory with one point
          q, qd, qdd on joint_setpoints_full), from a fixed state, stamped now: the floor of
          a node that streams setpoints (baseline of the trajectory node, which adds the
          evaluation of its move, its clock bookkeeping and its diagnostics to the same
          tick). With --subscribe-states it also subscribes joint_states, a callback per
          message keeping the newest (rclpy's minimal subscriber): the floor of a node
          that streams setpoints and reads the measured state.

    python bench/baseline_nodes.py relay --input /ns/joint_setpoints \
        --output /ns/joint_feedforward [--depth 100] [--namespace /ns]
    python bench/baseline_nodes.py timer --namespace /ns --rate 1000
    python bench/baseline_nodes.py states --namespace /ns --rate 1000

  states  publishes joint_states (JointState: q, qd, stamped now) at a rate, as
          joint_state_broadcaster does, from the newest joint_setpoints it received (P1
          before any): a robot that follows perfectly, the measured state a trajectory node
          starts from and supervises (its input, not a baseline).
"""

import argparse
import sys

NAMES = ['q_a', 'q_b', 'q_c']
SETPOINT_DEPTH = 100   # keep last 100 (the trajectory node's setpoint publishers keep 1000)


def qos(depth):
    """Reliable, keep last `depth`, volatile: the benches' QoS on every endpoint."""
    from rclpy.qos import DurabilityPolicy, HistoryPolicy, QoSProfile, ReliabilityPolicy
    return QoSProfile(history=HistoryPolicy.KEEP_LAST, depth=depth,
                      reliability=ReliabilityPolicy.RELIABLE,
                      durability=DurabilityPolicy.VOLATILE)


def relay_main(input_topic, output_topic, depth, namespace=''):
    from rclpy.node import Node
    from sensor_msgs.msg import JointState

    from isoglide_ros.nodes.run import run

    def relay():
        node = Node('relay', namespace=namespace)
        pub = node.create_publisher(JointState, output_topic, qos(depth))
        node.create_subscription(JointState, input_topic, pub.publish, qos(depth))
        return node

    run(relay, args=[])


def timer_main(namespace, rate, subscribe_states=False):
    from rclpy.node import Node
    from sensor_msgs.msg import JointState
    from trajectory_msgs.msg import JointTrajectory, JointTrajectoryPoint

    from isoglide_ros.nodes.run import run
    from isoglide_ros.model.paper import P1

    def timer():
        node = Node('timer_baseline', namespace=namespace)
        setpoints = node.create_publisher(JointState, 'joint_setpoints', SETPOINT_DEPTH)
        full_pub = node.create_publisher(JointTrajectory, 'joint_setpoints_full',
                                         SETPOINT_DEPTH)
        clock = node.get_clock()
        q, zero = list(P1), [0.0] * 3
        msg, full = JointState(), JointTrajectory(points=[JointTrajectoryPoint()])

        def tick():   # refills its two messages, as the trajectory node does
            stamp = clock.now().to_msg()
            msg.header.stamp, msg.name, msg.position, msg.velocity = stamp, NAMES, q, zero
            setpoints.publish(msg)
            point = full.points[0]
            full.header.stamp, full.joint_names = stamp, NAMES
            point.positions, point.velocities, point.accelerations = q, zero, zero
            full_pub.publish(full)

        node.create_timer(1.0 / rate, tick)
        if subscribe_states:   # the newest joint_states kept, as minimal_subscriber does
            newest = []
            node.create_subscription(JointState, 'joint_states',
                                     lambda m: newest.__setitem__(slice(None), [m]),
                                     SETPOINT_DEPTH)
        return node

    run(timer, args=[])


def states_main(namespace, rate):
    from rclpy.node import Node
    from sensor_msgs.msg import JointState

    from isoglide_ros.model.paper import P1
    from isoglide_ros.nodes.run import run

    def states():
        node = Node('states_feeder', namespace=namespace)
        pub = node.create_publisher(JointState, 'joint_states', SETPOINT_DEPTH)
        clock = node.get_clock()
        msg = JointState(name=NAMES, position=list(P1), velocity=[0.0] * 3)

        def follow(setpoint):
            msg.position, msg.velocity = setpoint.position, setpoint.velocity

        node.create_subscription(JointState, 'joint_setpoints', follow, SETPOINT_DEPTH)

        def tick():
            msg.header.stamp = clock.now().to_msg()
            pub.publish(msg)

        node.create_timer(1.0 / rate, tick)
        return node

    run(states, args=[])


def main(argv=None):
    parser = argparse.ArgumentParser(description=__doc__.split('\n\n')[0])
    sub = parser.add_subparsers(dest='node', required=True)
    relay = sub.add_parser('relay')
    relay.add_argument('--input', required=True)
    relay.add_argument('--output', required=True)
    relay.add_argument('--depth', type=int, default=100)
    relay.add_argument('--namespace', default='', help="the relay node's own namespace")
    timer = sub.add_parser('timer')
    timer.add_argument('--namespace', required=True)
    timer.add_argument('--rate', type=float, required=True)
    timer.add_argument('--subscribe-states', action='store_true',
                       help='also subscribe joint_states (a callback keeps the newest)')
    states = sub.add_parser('states')
    states.add_argument('--namespace', required=True)
    states.add_argument('--rate', type=float, required=True)
    args = parser.parse_args(argv)
    if args.node == 'relay':
        relay_main(args.input, args.output, args.depth, args.namespace)
    elif args.node == 'states':
        states_main(args.namespace, args.rate)
    else:
        timer_main(args.namespace, args.rate, args.subscribe_states)
    return 0


if __name__ == '__main__':
    sys.exit(main())
