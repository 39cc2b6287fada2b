"""Subscriptions that take, in one wake-up, every message that queued meanwhile, and count
the messages the queue lost."""

# Whether the executor hands a callback its message info. rclpy 7.1.6's EventsExecutor fails
# (SystemError: null argument to internal routine) on a callback that takes it, so nodes run
# by it (nodes/run.py) take the message alone: see hand_message_info.
_MESSAGE_INFO = [True]


def hand_message_info(enabled):
    """Whether draining subscriptions created from now on take the message info of the
    message the executor delivers. Without it, the sequence numbers are known only for the
    messages taken in a drain; the delivered ones count as messages of unknown number
    between them (gaps are still counted wherever a drain brackets them: in a backlog)."""
    _MESSAGE_INFO[0] = bool(enabled)


class Drain:
    """Takes what waits on a subscription and notices messages lost on the way.

    A message lost between the publisher and us (the subscriber's history overflowed, a
    best-effort sample that never came) leaves a gap in the publisher's sequence numbers
    (rmw message info); `on_lost(n)` is told of each gap. With several publishers on one
    topic the numbers interleave, so gaps count only while the topic has one publisher.
    """

    def __init__(self, on_lost=None):
        self.subscription = None
        self._on_lost = on_lost
        self._last_sequence = None
        self._unknown = 0          # messages delivered since, their numbers not known

    def delivered(self):
        """A message the executor took without its info (see hand_message_info)."""
        self._unknown += 1

    def note(self, info):
        """Check the sequence number of a message just taken (its rmw message info)."""
        sequence = info['publication_sequence_number']
        last, self._last_sequence = self._last_sequence, sequence
        between, self._unknown = self._unknown, 0
        if (self._on_lost is not None and last is not None and sequence > last + 1 + between
                and self.subscription.get_publisher_count() == 1):
            self._on_lost(sequence - last - 1 - between)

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
                                 on_lost=None):
    """node.create_subscription whose callback hands its message to `handler`, then every
    message that queued meanwhile (at most the history depth).

    Why: a wake-up of rclpy's executor costs ~150 us of Python, several times the work on a
    setpoint, and rclpy's EventsExecutor may announce several queued messages with one
    event. Taking them all here (as rclpy.wait_for_message takes its message) keeps a
    1-2 kHz stream from waiting in, or overflowing, the queue.

    Args:
        batch: hand `handler` the list of messages of one wake-up (oldest first) instead of
            one message at a time: a node that falls behind can serve the newest.
        on_lost: called with the number of messages lost before the one just taken (see
            Drain).
    """
    depth = qos if isinstance(qos, int) else qos.depth
    draining = Drain(on_lost)

    def handle(msg):
        msgs = [msg] + draining.take(depth)
        if batch:
            handler(msgs)
        else:
            for m in msgs:
                handler(m)

    if _MESSAGE_INFO[0]:
        def callback(msg, info):
            draining.note(info)
            handle(msg)
    else:
        def callback(msg):
            draining.delivered()
            handle(msg)

    subscription = node.create_subscription(msg_type, topic, callback, qos)
    draining.subscription = subscription
    subscription.drain = draining
    return subscription
