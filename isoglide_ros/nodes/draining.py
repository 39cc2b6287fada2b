"""Subscriptions that take, in one wake-up, every message that queued meanwhile."""


def drain(subscription, handler, limit):
    """Hand `handler` the messages waiting on `subscription`, in order, at most `limit`."""
    for _ in range(limit):
        with subscription.handle:
            taken = subscription.handle.take_message(subscription.msg_type, subscription.raw)
        if taken is None:
            return
        handler(taken[0])


def create_draining_subscription(node, msg_type, topic, handler, qos, raw=False):
    """node.create_subscription whose callback hands its message to `handler`, then every
    message that queued meanwhile (at most the history depth); with `raw`, messages are
    the serialized bytes.

    Why: a wake-up of rclpy's executor costs ~150 us of Python, several times the work on a
    setpoint, and rclpy's EventsExecutor may announce several queued messages with one
    event. Taking them all here (as rclpy.wait_for_message takes its message) keeps a
    1-2 kHz stream from waiting in, or overflowing, the queue.
    """
    depth = qos if isinstance(qos, int) else qos.depth
    subscription = None

    def callback(msg):
        handler(msg)
        drain(subscription, handler, depth)

    subscription = node.create_subscription(msg_type, topic, callback, qos, raw=raw)
    return subscription
