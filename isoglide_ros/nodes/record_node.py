"""`record` / ``ros2 run isoglide_ros record``: write topics of a running graph to a rosbag2.

    record [-o DIR] [--storage mcap|sqlite3] [--duration S] [TOPIC[:TYPE] ...]
    record --recover DIR

The bag is a standard rosbag2 directory (runlog.BagWriter: metadata.yaml of rosbag2 version
9 as ROS 2 Jazzy writes it, MCAP by default, sqlite3 on request) that ``ros2 bag info``,
``ros2 bag play``, Foxglove and PlotJuggler open. Messages are written as they arrive, as
serialized CDR bytes (raw subscriptions: nothing is decoded), stamped with their receive
time on the node's clock (``use_sim_time`` works), each topic with its message definition,
type hash and its publishers' QoS profiles.

A topic given with its type (``/joint_states:sensor_msgs/msg/JointState``) is subscribed at
once, reliable. A topic given by name waits until it appears in the graph; its type and the
QoS are then taken from its publishers, as ``ros2 bag record`` does: best effort if any
publisher is, transient local if all are. Default: ``/joint_states``.

Ctrl-C (SIGINT) or the end of ``--duration`` stops the recording: the storage file is
finished and metadata.yaml written, so the bag is complete. A bag directory that exists
already is refused.

What was received is written to the disk at least every FLUSH_PERIOD (io.bags.BagWriter
.flush: an MCAP chunk closed, flushed and fsync'ed; a sqlite3 transaction committed), so
that a recorder killed by SIGKILL, the OOM killer or a power loss loses at most about the
last second. ``identify`` reads such a bag to its last complete chunk (with a warning), and
``record --recover DIR`` rewrites it as a complete bag (io.recovery.recover_bag; what
rosbag2's ``ros2 bag reindex`` does for its own bags).
"""

import argparse
import datetime
import importlib
import signal
import sys

import rclpy
from rclpy.node import Node
from rclpy.qos import DurabilityPolicy, QoSProfile, ReliabilityPolicy
from rclpy.utilities import remove_ros_args
from rclpy.validate_topic_name import InvalidTopicNameException, validate_topic_name

from isoglide_ros.errors import IsoglideError
from isoglide_ros.nodes.draining import create_draining_subscription
from isoglide_ros.nodes.run import STOP_TIMEOUT, run
from isoglide_ros.io.bags import STORAGES, BagWriter, bag_qos
from isoglide_ros.io.recovery import recover_bag

NAME = 'record'
DEFAULT_TOPICS = ('/joint_states',)
DEPTH = 1000            # queued messages per topic at most (a 1 kHz stream: 1 s)
DISCOVERY_PERIOD = 0.1  # s between looks at the graph for topics not yet subscribed
FLUSH_PERIOD = 0.5      # s: what was received is on the disk at least this often


def message_class(msgtype):
    """The Python class of 'pkg/msg/Name'."""
    package, _, name = msgtype.partition('/msg/')
    try:
        return getattr(importlib.import_module(f'{package}.msg'), name)
    except (ImportError, AttributeError):
        raise IsoglideError(f'message type {msgtype!r} is not installed (no Python module '
                            f'{package}.msg with {name})') from None


def type_name(msg):
    """'pkg/msg/Name' of a message instance or class."""
    cls = msg if isinstance(msg, type) else type(msg)
    return f'{cls.__module__.split(".")[0]}/msg/{cls.__name__}'


def write_messages(path, topic, messages, storage='mcap', qos_profiles=()):
    """Write (receive time [ns], message) pairs of one topic into a new bag, serialized as
    the record node receives them and through the same writer (runlog.BagWriter): a
    simulated or converted run becomes a bag like a recorded one.

    Returns:
        The number of messages written.
    """
    from rclpy.serialization import serialize_message
    count = 0
    with BagWriter(path, storage) as writer:
        for timestamp, msg in messages:
            if not count:
                writer.add_topic(topic, type_name(msg), qos_profiles)
            writer.write(topic, timestamp, serialize_message(msg))
            count += 1
    return count


def subscription_qos(publishers):
    """The QoS that receives everything the publishers offer (ros2 bag record's rule)."""
    qos = QoSProfile(depth=DEPTH)
    offers = [p.qos_profile for p in publishers]
    if any(o.reliability == ReliabilityPolicy.BEST_EFFORT for o in offers):
        qos.reliability = ReliabilityPolicy.BEST_EFFORT
    if offers and all(o.durability == DurabilityPolicy.TRANSIENT_LOCAL for o in offers):
        qos.durability = DurabilityPolicy.TRANSIENT_LOCAL
    return qos


class RecordNode(Node):
    """Records `topics` ([(name, type or None)]) into a bag at `output`."""

    def __init__(self, output, topics, storage='mcap', duration=None, **kwargs):
        super().__init__(NAME, **kwargs)
        self.writer = BagWriter(output, storage)
        self._waiting = {}
        # not self._subscriptions: that is rclpy's own list of the node's subscriptions,
        # which destroy_node walks
        self._recorded = []
        for topic, msgtype in topics:
            topic = self.resolve_topic_name(topic)
            if msgtype:
                self._subscribe(topic, msgtype, QoSProfile(depth=DEPTH), [])
            else:
                self._waiting[topic] = None
        if self._waiting:
            self._discovery = self.create_timer(DISCOVERY_PERIOD, self._discover)
            self._discover()
        self.create_timer(FLUSH_PERIOD, self.writer.flush)
        if duration:
            self.create_timer(duration, self._finish)
        self.get_logger().info(f'recording {", ".join(t for t, _ in topics)} into '
                               f'{output} ({storage})')

    def _discover(self):
        types = dict(self.get_topic_names_and_types())
        for topic in list(self._waiting):
            publishers = self.get_publishers_info_by_topic(topic)
            if topic not in types or not publishers:
                continue
            msgtype = types[topic][0]
            del self._waiting[topic]
            try:
                self._subscribe(topic, msgtype, subscription_qos(publishers), publishers)
            except IsoglideError as error:
                self.get_logger().error(f'{topic} not recorded: {error}')
        if not self._waiting:
            self._discovery.cancel()

    def _subscribe(self, topic, msgtype, qos, publishers):
        cls = message_class(msgtype)
        offered = [bag_qos(p.qos_profile) for p in publishers]
        graph_hash = next((str(p.topic_type_hash) for p in publishers
                           if str(p.topic_type_hash).startswith('RIHS01_')), None)
        self.writer.add_topic(topic, msgtype, offered)
        if graph_hash and graph_hash != self.writer.type_hash(topic):
            self.get_logger().warn(f'{topic}: the publishers\' type hash {graph_hash} differs '
                                   f'from the installed definition of {msgtype}')

        def write(data, topic=topic):
            self.writer.write(topic, self.get_clock().now().nanoseconds, data)

        self._recorded.append(create_draining_subscription(
            self, cls, topic, write, qos, raw=True))
        self.get_logger().info(f'subscribed to {topic} ({msgtype})')

    def _finish(self):
        self.get_logger().info('duration reached: stopping')
        rclpy.try_shutdown(context=self.context)

    def close(self):
        """Finish the bag (once); returns the message counts per topic."""
        if not self.writer.closed:
            self.writer.close()
        return dict(self.writer.counts)


def parse_args(argv):
    parser = argparse.ArgumentParser(
        prog='record', description='Record topics of a running graph into a rosbag2 '
        'directory (MCAP or sqlite3), as ros2 bag record does. Ctrl-C stops and closes it; '
        f'what was received is on the disk at least every {FLUSH_PERIOD:g} s.')
    parser.add_argument('topics', nargs='*', metavar='TOPIC[:TYPE]',
                        help='topics to record, optionally with their type '
                             '(/joint_states:sensor_msgs/msg/JointState); default '
                             f'{" ".join(DEFAULT_TOPICS)}')
    parser.add_argument('-o', '--output', help='bag directory to create (default '
                        'rosbag2_<date>-<time>)')
    parser.add_argument('-s', '--storage', choices=STORAGES, default='mcap',
                        help='storage plugin (default mcap)')
    parser.add_argument('-d', '--duration', type=float,
                        help='stop after this many seconds [s] (default: until Ctrl-C)')
    parser.add_argument('--recover', metavar='DIR',
                        help='rewrite a bag that a crash left unfinished (no metadata.yaml) '
                        'as a complete bag, in place, from its complete chunks (the original '
                        'storage file kept as <file>.cut); records nothing')
    args = parser.parse_args(argv)
    if args.recover:
        if args.topics or args.output or args.duration is not None:
            parser.error('--recover DIR takes no topics, --output or --duration')
        return args
    if args.duration is not None and not args.duration > 0:
        parser.error(f'--duration must be > 0, got {args.duration}')
    topics = []
    for item in args.topics or DEFAULT_TOPICS:   # all checked before the bag is created
        name, _, msgtype = item.partition(':')
        if not name or (msgtype and msgtype.count('/') != 2):
            parser.error(f'{item!r}: expected TOPIC or TOPIC:pkg/msg/Type')
        try:
            validate_topic_name(name)
            if msgtype:
                message_class(msgtype)
        except (InvalidTopicNameException, IsoglideError) as error:
            parser.error(f'{item!r}: {str(error).splitlines()[0]}')
        if name in (t for t, _ in topics):
            parser.error(f'{name!r} given twice')
        topics.append((name, msgtype or None))
    args.topics = topics
    if not args.output:
        args.output = datetime.datetime.now().strftime('rosbag2_%Y_%m_%d-%H_%M_%S')
    return args


def main(argv=None):
    argv = sys.argv if argv is None else argv
    args = parse_args(remove_ros_args(argv)[1:])
    if args.recover:
        try:
            print(f'record: {recover_bag(args.recover)}', file=sys.stderr)
        except (IsoglideError, OSError) as error:   # (IdentificationError is one)
            print(f'record: {error}', file=sys.stderr)
            sys.exit(1)
        return
    nodes = []

    class Recorder(RecordNode):
        def __init__(self):
            super().__init__(args.output, args.topics, args.storage, args.duration)
            nodes.append(self)

    def close_bags():
        signal.alarm(0)   # run() bounds its own teardown; closing the bag is not part of it
        for node in nodes:
            counts = node.close()
            print(f'record: {sum(counts.values())} messages in {args.output} '
                  f'({", ".join(f"{t}: {n}" for t, n in counts.items()) or "no topics"})',
                  file=sys.stderr)
        signal.alarm(int(STOP_TIMEOUT))

    try:
        run(Recorder, argv, then=close_bags)
    finally:   # a start-up failure (SystemExit), or an error raised while it ran
        if any(not node.writer.closed for node in nodes):
            close_bags()


if __name__ == '__main__':
    main()
