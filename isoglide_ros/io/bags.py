"""rosbag2 directories (MCAP or sqlite3), written and read without ROS.

Bags are written and read with the `rosbags` library, in the format of ROS 2 Jazzy's
``ros2 bag record``: a directory holding metadata.yaml (rosbag2 version 9) and one storage
file (``<name>.mcap``, or ``<name>.db3`` for sqlite3), each topic with its message
definition (``ros2msg``, what Foxglove and PlotJuggler decode) and its RIHS01 type hash.
:class:`BagWriter` writes serialized (CDR) messages as they came off the wire: the `record`
node writes through it, and so can a test or a simulation.

:func:`read_joint_states` reads the joint states of a run for identification from a
sensor_msgs/JointState topic (``/joint_states`` by default: what ros2_control's
joint_state_broadcaster publishes) with position, velocity and effort per joint, joints
matched by name (other joints are ignored). The messages are decoded by
:class:`isoglide_ros.io.cdr.JointStateReader`, the nodes' decoder, not by rosbags: Fast DDS
pads a message to a multiple of 8 bytes, and rosbags 0.11 refuses more than 3 bytes of
padding (a JointState whose last array is empty, or whose names have other lengths).
Bad input raises IdentificationError naming the file and the reason, with its `kind`.
"""

import functools
import math
import os
import sys
from collections.abc import Iterable, Iterator, Sequence
from pathlib import Path
from typing import Any, Final

import numpy as np

from isoglide_ros.constants import NS_PER_S, S_PER_NS
from isoglide_ros.errors import IdentificationError, IsoglideError, MessageError
from isoglide_ros.io.cdr import JointStateReader
from isoglide_ros.io.run_data import FIELDS, RunData

STORAGES = ('mcap', 'sqlite3')
ROSBAG2_VERSION: Final = 9   # metadata version of ROS 2 Jazzy's rosbag2
JOINT_STATE = 'sensor_msgs/msg/JointState'
DEFAULT_TOPIC = '/joint_states'


# --- message definitions ------------------------------------------------------------------

@functools.lru_cache(maxsize=1)
def typestore() -> Any:
    """The rosbags type store of ROS 2 Jazzy (standard messages), extended on demand."""
    from rosbags.typesys import Stores, get_typestore
    return get_typestore(Stores.ROS2_JAZZY)


def message_definition(msgtype: str) -> tuple[str, str]:
    """(ros2msg text with its dependencies, 'RIHS01_...') of a message type
    ('pkg/msg/Name'), as ``ros2 bag record`` stores them.

    Types outside the standard set are read from the ``share/<pkg>/msg/<Name>.msg`` files of
    the ROS installation (AMENT_PREFIX_PATH, or the Python environment's share folder).

    Raises:
        IdentificationError ('input'): no definition found.
    """
    store = typestore()
    _register(store, msgtype)
    text, _ = store.generate_msgdef(msgtype, ros_version=2)
    return text, store.hash_rihs01(msgtype)


def _register(store: Any, msgtype: str) -> None:
    """Add msgtype and the types it uses to `store`, from their .msg files."""
    from rosbags.typesys import get_types_from_msg
    pending = [msgtype]
    while pending:
        name = pending.pop()
        if name in store.fielddefs:
            continue
        path = _find_msg_file(name)
        if path is None:
            raise IdentificationError('input', f'no message definition of {name} (not a '
                                      f'standard message, and no share/.../{name}.msg file)')
        with open(path, encoding='utf-8') as stream:
            types = get_types_from_msg(stream.read(), name)
        missing = [d for _, fields in types.values() for d in _named_types(fields)
                   if d not in store.fielddefs]
        if missing:   # ROS messages cannot nest themselves: this ends
            pending += [name] + missing
            continue
        store.register(types)


def _named_types(fields: Iterable[tuple[str, Any]]) -> list[str]:
    """The message types that rosbags field definitions (name, (nodetype, ...)) refer to."""
    from rosbags.interfaces import Nodetype
    out: list[str] = []

    def visit(node: tuple[Any, Any]) -> None:
        kind, detail = node
        if kind == Nodetype.NAME:
            out.append(detail)
        elif kind in (Nodetype.ARRAY, Nodetype.SEQUENCE):
            visit(detail[0])

    for _, definition in fields:
        visit(definition)
    return out


def _find_msg_file(msgtype: str) -> str | None:
    """share/<pkg>/msg/<Name>.msg under AMENT_PREFIX_PATH or this Python's prefix."""
    package, _, name = msgtype.partition('/msg/')
    prefixes = [p for p in os.environ.get('AMENT_PREFIX_PATH', '').split(os.pathsep) if p]
    for prefix in prefixes + [sys.prefix]:
        path = os.path.join(prefix, 'share', package, 'msg', name + '.msg')
        if os.path.isfile(path):
            return path
    return None


# --- writing bags -------------------------------------------------------------------------

class BagWriter:
    """A rosbag2 directory being written; use as a context manager or call close().

    Args:
        path: the bag directory to create (must not exist).
        storage: 'mcap' (default) or 'sqlite3'.
    """

    def __init__(self, path: str | os.PathLike[str], storage: str = 'mcap') -> None:
        from rosbags.rosbag2 import StoragePlugin, Writer
        if storage not in STORAGES:
            raise IsoglideError(f'storage: expected one of {", ".join(STORAGES)}, got {storage!r}')
        from rosbags.rosbag2.errors import WriterError
        plugin = StoragePlugin.MCAP if storage == 'mcap' else StoragePlugin.SQLITE3
        self.path = str(path)
        self.storage = storage
        try:
            self._writer = Writer(self.path, version=ROSBAG2_VERSION, storage_plugin=plugin)
            self._writer.open()
        except (WriterError, OSError) as error:
            raise IsoglideError(f'{path}: cannot create the bag: {error}') from None
        self._connections: dict[str, Any] = {}
        self._hashes: dict[str, str] = {}
        self.counts: dict[str, int] = {}
        self.closed = False

    def add_topic(self, topic: str, msgtype: str, qos_profiles: Iterable[Any] = (),
                  msgdef: str | None = None, type_hash: str | None = None) -> None:
        """Register a topic before writing to it.

        Args:
            topic: its name ('/joint_states').
            msgtype: 'pkg/msg/Name'.
            qos_profiles: rosbags Qos of its publishers (metadata offered_qos_profiles).
            msgdef, type_hash: the definition and RIHS01 hash; default message_definition.
        """
        if msgdef is None or type_hash is None:
            default_def, default_hash = message_definition(msgtype)
            msgdef, type_hash = msgdef or default_def, type_hash or default_hash
        self._connections[topic] = self._writer.add_connection(
            topic, msgtype, msgdef=msgdef, rihs01=type_hash,
            offered_qos_profiles=list(qos_profiles))
        self._hashes[topic] = type_hash
        self.counts[topic] = 0

    def type_hash(self, topic: str) -> str:
        """The RIHS01 type hash written for `topic`."""
        return self._hashes[topic]

    def write(self, topic: str, timestamp: int, data: bytes) -> None:
        """Write one serialized (CDR) message received at `timestamp` [ns]."""
        self._writer.write(self._connections[topic], int(timestamp), data)
        self.counts[topic] += 1

    def close(self) -> None:
        """Finish the storage file and write metadata.yaml (once)."""
        if not self.closed:
            self.closed = True
            self._writer.close()

    def __enter__(self) -> 'BagWriter':
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()


# --- reading ------------------------------------------------------------------------------

def bag_messages(path: str | os.PathLike[str], topics: Iterable[str] | None = None
                 ) -> Iterator[tuple[str, str, int, bytes]]:
    """(topic, msgtype, timestamp [ns], raw CDR bytes) of a bag's messages in time order."""
    reader = _open_bag(path)
    try:
        wanted = None if topics is None else set(topics)
        connections = [c for c in reader.connections if wanted is None or c.topic in wanted]
        for connection, timestamp, raw in reader.messages(connections=connections):
            yield connection.topic, connection.msgtype, timestamp, bytes(raw)
    finally:
        reader.close()


def _open_bag(path: str | os.PathLike[str]) -> Any:
    from rosbags.rosbag2 import Reader
    from rosbags.rosbag2.errors import ReaderError
    try:
        reader = Reader(Path(path))
        reader.open()
    except (ReaderError, OSError, ValueError, KeyError) as error:
        raise IdentificationError('input', f'{path}: not a readable rosbag2 directory '
                                  f'({error})') from None
    return reader


def read_joint_states(path: str | os.PathLike[str], joint_names: Sequence[str],
                      topic: str = DEFAULT_TOPIC) -> RunData:
    """The joint states of a bag's JointState topic as RunData.

    Raises:
        IdentificationError: 'input' (unreadable, no such topic, another type) or 'data'
            (a joint missing, a field absent or of the wrong length, a value not finite).
    """
    reader = _open_bag(path)
    try:
        found = [c for c in reader.connections if c.topic == topic]
        if not found:
            topics = sorted({f'{c.topic} ({c.msgtype})' for c in reader.connections})
            raise IdentificationError('input', f'{path}: no topic {topic} in the bag (it has '
                                      f'{", ".join(topics) or "no topics"})')
        wrong = [c.msgtype for c in found if c.msgtype != JOINT_STATE]
        if wrong:
            raise IdentificationError('input', f'{path}: {topic} is a {wrong[0]}, expected '
                                      f'{JOINT_STATE}')
        decoder = JointStateReader(joint_names)   # its shortcut: names in this order
        where = f'{path} {topic}'
        stamps: list[int] = []
        received: list[int] = []
        values: list[list[list[float]]] = []
        for index, (_, timestamp, raw) in enumerate(reader.messages(connections=found)):
            sec, nanosec, names, *arrays = _decoded(decoder, raw, index, where)
            stamps.append(sec * NS_PER_S + nanosec)
            received.append(timestamp)
            values.append(_joint_values(names, arrays, joint_names, index, where))
    finally:
        reader.close()
    if not values:
        raise IdentificationError('samples', f'{path}: {topic} has no messages')
    stamps_ns = np.array(stamps, dtype=np.int64)
    source = f'{path} ({topic})'
    if not stamps_ns.any():   # a publisher that does not stamp: the recorder's receive time
        stamps_ns = np.array(received, dtype=np.int64)
        source += ', receive times (header stamps are 0)'
    data = np.array(values)                                   # (N, 3 fields, 3 joints)
    return _run(stamps_ns, data, joint_names, source)


def _decoded(reader: JointStateReader, raw: bytes, index: int, where: str) -> tuple[Any, ...]:
    """The fields of message `index` (JointStateReader.fields), or IdentificationError."""
    try:
        return reader.fields(raw)
    except MessageError as error:
        raise IdentificationError('data', f'{where}: message {index} is not a JointState in '
                                  f'CDR ({error})') from None


def _run(stamps_ns: np.ndarray, data: np.ndarray, joint_names: Sequence[str],
         source: str) -> RunData:
    t = (stamps_ns - stamps_ns[0]) * S_PER_NS
    return RunData(t, data[:, 0], data[:, 1], data[:, 2], tuple(joint_names), source)


def _joint_values(names: Sequence[str], arrays: Sequence[Sequence[float]],
                  joint_names: Sequence[str], index: int, where: str) -> list[list[float]]:
    """(3 fields, 3 joints) of one JointState (its names and its position, velocity and
    effort arrays), joints matched by name."""
    names = list(names)
    order = []
    for joint in joint_names:
        if joint not in names:
            raise IdentificationError('data', f'{where}: joint {joint!r} missing from message '
                                      f'{index} (it names {names}; expected '
                                      f'{list(joint_names)})')
        order.append(names.index(joint))
    out = []
    for field, values in zip(FIELDS, arrays):
        if len(values) == 0:
            raise IdentificationError('data', f'{where}: {field} absent from message {index} '
                                      f'(identification needs position, velocity and the '
                                      f'measured effort of every joint)')
        if len(values) != len(names):
            raise IdentificationError('data', f'{where}: message {index} has {len(values)} '
                                      f'{field} values for {len(names)} joint names')
        picked = [float(values[i]) for i in order]
        if not all(map(math.isfinite, picked)):
            raise IdentificationError('data', f'{where}: message {index}: {field} not finite '
                                      f'({picked})')
        out.append(picked)
    return out


__all__ = ['DEFAULT_TOPIC', 'JOINT_STATE', 'ROSBAG2_VERSION', 'STORAGES', 'BagWriter',
           'bag_messages', 'message_definition', 'read_joint_states', 'typestore']
