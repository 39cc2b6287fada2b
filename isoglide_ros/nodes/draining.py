"""Subscriptions that take, in one wake-up, every message that queued meanwhile, and count
the messages the queue lost."""


class Drain:
    """Takes what waits on a subscription and notices messages lost on the way.

    A message lost between the publisher and us (the subscriber's history overflowed, a
    best-effort sample that never came) leaves a gap in the publisher's sequence numbers
    (rmw message info); `on_lost(n)` is told of each gap. The message the executor hands
    the callback comes without its info (rclpy's EventsExecutor cannot call a callback
    that takes it), so it is counted as seen, between the numbered ones around it. With
    several publishers on one topic the numbers interleave, so gaps count only while the
    topic has one publisher.
    """

    def __init__(self, on_lost=None):
        self.subscription = None
        self._on_lost = on_lost
        self._last_sequence = None
        self._unnumbered = 0    # messages seen since the last numbered one

    def delivered(self):
        """A message the executor took and handed over without its sequence number."""
        self._unnumbered += 1

    def note(self, info):
        """Check the sequence number of a message just taken (its rmw message info)."""
        sequence = info['publication_sequence_number']
        last, self._last_sequence = self._last_sequence, sequence
        between, self._unnumbered = self._unnumbered, 0
        if self._on_lost is None or last is None:
            return
        missing = sequence - last - 1 - between
        if missing > 0 and self.subscription.get_publisher_count() == 1:
            self._on_lost(missing)

    def take(self, limit):
        """The messages waiting (at most `limit`), oldest first."""
        subscription, taken_all = self.subscription, []
        for _ in range(limit):
            with subscription.handle:
                taken = subscription.handle.take_message(subscription.msg_type,
                                                         subscription.raw)
            if taken is None:
                break
            self.note(taken[1])
            taken_all.append(taken[0])
        return taken_all


def drain(subscription, handler, limit):
    """Hand `handler` the messages waiting on a draining `subscription`, in order, at most
    `limit`."""
    for msg in subscription.drain.take(limit):
        handler(msg)


def create_draining_subscription(node, msg_type, topic, handler, qos, batch=False,
                                 on_lost=None, raw=False, qos_overriding_options=None):
    """node.create_subscription whose callback hands its message to `handler`, then every
    message that queued meanwhile (at most the history depth); with `raw`, messages are
    the serialized bytes.

    Why: a wake-up of rclpy's executor costs ~150 us of Python, several times the work on a
    setpoint, and rclpy's EventsExecutor may announce several queued messages with one
    event. Taking them all here (as rclpy.wait_for_message takes its message) keeps a
    1-2 kHz stream from waiting in, or overflowing, the queue.

    Args:
        batch: hand `handler` the list of messages of one wake-up (oldest first) instead of
            one message at a time: a node that falls behind can serve the newest.
        on_lost: called with the number of messages lost before the one just taken (see
            Drain).
        qos_overriding_options: rclpy's, to let parameters override the QoS.
    """
    draining = Drain(on_lost)
    depth = []   # the history depth, once the QoS overrides applied

    def callback(msg):    # one argument: the EventsExecutor calls no other kind
        draining.delivered()
        msgs = [msg] + draining.take(depth[0])
        if batch:
            handler(msgs)
        else:
            for m in msgs:
                handler(m)

    subscription = node.create_subscription(msg_type, topic, callback, qos, raw=raw,
                                            qos_overriding_options=qos_overriding_options)
    depth.append(max(1, subscription.qos_profile.depth))
    draining.subscription = subscription
    subscription.drain = draining
    return subscription


class StateTaker:
    """A topic whose messages a node takes when it wants them, not when they come: the
    subscription lives on a reader node of its own that no executor spins (no wake-up per
    message), resolved through the node's own name rules (its remappings apply).

    Args:
        node: the node that takes them.
        topic: the topic, as the node names it.
        depth: messages kept between two takes (1: the newest only, DDS drops the rest).
    """

    def __init__(self, node, topic, depth=1):
        from rclpy.node import Node
        from sensor_msgs.msg import JointState

        self._node = Node(f'{node.get_name()}_{topic.strip("/").replace("/", "_")}_reader',
                            namespace=node.get_namespace(), context=node.context,
                            start_parameter_services=False, enable_rosout=False)
        self.drain = Drain()
        self.drain.subscription = self._node.create_subscription(
            JointState, node.resolve_topic_name(topic), lambda msg: None, depth, raw=True)
        self._depth = depth
        self._names, self._cdr = None, None

    def newest(self):
        """The newest message waiting (serialized bytes), or None; the older are dropped."""
        taken = self.drain.take(self._depth)
        return taken[-1] if taken else None

    def newest_state(self, joint_names, now):
        """The newest JointState waiting as a MeasuredState of `joint_names` received at
        `now` [ns] (convert.measured_state), or None. Raises MessageError."""
        from isoglide_ros.io.cdr import JointStateReader
        from isoglide_ros.nodes.convert import measured_state

        raw = self.newest()
        if raw is None:
            return None
        if self._names != tuple(joint_names):   # its shortcut reads the robot's names
            self._names, self._cdr = tuple(joint_names), JointStateReader(joint_names)
        return measured_state(self._cdr, raw, joint_names, now)

    def destroy(self):
        self._node.destroy_node()

