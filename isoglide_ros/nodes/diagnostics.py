"""What the nodes tell about themselves: counts on /diagnostics, throttled warnings, and a
latched ``~/status``."""

import time
from typing import Any
from collections.abc import Iterable, Mapping

from diagnostic_msgs.msg import DiagnosticArray, DiagnosticStatus, KeyValue
from rclpy.node import Node
from rclpy.qos import DurabilityPolicy, QoSProfile

OK, WARN, ERROR = DiagnosticStatus.OK, DiagnosticStatus.WARN, DiagnosticStatus.ERROR
WARN_PERIOD = 1.0   # s: the same warning at most once per period
HARDWARE_ID = 'isoglide_t3'


class Throttle:
    """Whether a key (a reason, a message) may be logged now: once per `period` [s]."""

    def __init__(self, period: float = WARN_PERIOD) -> None:
        self.period = period
        self._last: dict[Any, float] = {}

    def ready(self, key: Any) -> bool:
        now = time.monotonic()
        if now - self._last.get(key, -self.period) < self.period:
            return False
        self._last[key] = now
        return True


class Counters:
    """Counts per key since start and since the last report, throttled logging per key, and
    the last error: what a node's /diagnostics shows."""

    def __init__(self, logger: Any, keys: Iterable[str]) -> None:
        self._logger = logger
        self.total: dict[str, int] = dict.fromkeys(keys, 0)
        self._window = dict(self.total)
        self._throttle = Throttle()
        self.last_error = ''

    def count(self, key: str, n: int = 1) -> None:
        self.total[key] += n
        self._window[key] += n

    def take_window(self) -> dict[str, int]:
        """The counts since the last call (and start a new window)."""
        window, self._window = self._window, dict.fromkeys(self.total, 0)
        return window

    def problem(self, key: str, text: str, error: bool = False) -> None:
        """Count `key`, keep `text` as the last error and log it (throttled)."""
        self.count(key)
        self.last_error = f'{key}: {text}'
        self.warn(key, text, error)

    def warn(self, key: str, text: str, error: bool = False) -> None:
        """Log at most once per WARN_PERIOD per key, with the count so far."""
        if not self._throttle.ready(key):
            return
        text = f'{text} [{key}: {self.total.get(key, 0)} so far]'
        # one call site per severity: rclpy refuses a severity change at a call site
        if error:
            self._logger.error(text)
        else:
            self._logger.warn(text)


def publish_status(node: Node, publisher: Any, name: str, level: int, message: str,
                   values: Mapping[str, Any]) -> None:
    """Publish one diagnostic_msgs/DiagnosticStatus on `publisher` (a DiagnosticArray
    publisher of /diagnostics): `name` (e.g. 'isoglide_ros: dynamics_node'), the node's full
    name as hardware_id, `values` a {key: value} dict (values turned to str)."""
    status = DiagnosticStatus(level=level, name=name, message=message,
                              hardware_id=node.get_fully_qualified_name(),
                              values=[KeyValue(key=k, value=str(v)) for k, v in values.items()])
    array = DiagnosticArray(status=[status])
    array.header.stamp = node.get_clock().now().to_msg()
    publisher.publish(array)


def level_of(errors: Mapping[str, int], warnings: Mapping[str, int],
             quiet: str) -> tuple:
    """(level, message) of a report: ERROR naming the nonzero `errors` counts, else WARN
    naming the nonzero `warnings`, else OK with `quiet` ({text: count} dicts; a count of
    True names the text alone)."""
    for level, counts in ((ERROR, errors), (WARN, warnings)):
        named = [text if n is True else f'{n} {text}' for text, n in counts.items() if n]
        if named:
            return level, '; '.join(named)
    return OK, quiet


class StatusTopic:
    """``~/status`` (diagnostic_msgs/DiagnosticStatus, transient local: a late subscriber
    gets the last one): `message` is the field 'state', `values` every key of `keys`;
    published when a field changes. `levels` ({state: 'warn' or 'error'}) gives a state's
    level, OK for the others."""

    def __init__(self, node: Node, keys: Iterable[str], levels: Mapping[str, str]) -> None:
        latched = QoSProfile(depth=1, durability=DurabilityPolicy.TRANSIENT_LOCAL)
        self._pub = node.create_publisher(DiagnosticStatus, '~/status', latched)
        self._name = node.get_fully_qualified_name()
        self._keys = tuple(keys)
        self._levels = {state: {'warn': WARN, 'error': ERROR}[level]
                        for state, level in levels.items()}
        self.fields: dict[str, str] = {}

    def get(self, key: str, default: str = '') -> str:
        return self.fields.get(key, default)

    def set(self, **fields: str | None) -> None:
        status = {**self.fields, **{k: '' if v is None else v for k, v in fields.items()}}
        if status == self.fields:
            return
        self.fields = status
        state = status.get('state', '')
        self._pub.publish(DiagnosticStatus(
            level=self._levels.get(state, OK), name=self._name, message=state,
            hardware_id=HARDWARE_ID,
            values=[KeyValue(key=k, value=status.get(k, '')) for k in self._keys]))


__all__ = ['Counters', 'ERROR', 'OK', 'StatusTopic', 'Throttle', 'WARN', 'level_of',
           'publish_status']
