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

    def flush(self) -> None:
        """Make what was written so far survive a crash of this process, and of the
        machine: MCAP: the pending chunk is closed (a complete Chunk record and its message
        indexes, what io.recovery reads back) and the file flushed and fsync'ed; sqlite3:
        the transaction is committed. Nothing to do once closed.

        rosbags writes a chunk only when it holds 1 MB (about 5 s of a 1 kHz JointState):
        this reaches into its writer's storage (rosbags 0.11, pinned in requirements.txt;
        test/nodes/test_bags.py reads a flushed, unclosed bag back).
        """
        storage = None if self.closed else getattr(self._writer, 'storage', None)
        if storage is None:
            return
        if self.storage == 'sqlite3':
            storage.conn.commit()
            return
        if storage.chunk.msgs:
            storage.close_chunk()
        storage.bio.flush()
        os.fsync(storage.bio.fileno())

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


def bag_qos(profile: Any) -> Any:
    """An rclpy QoSProfile (read by its attributes: no rclpy here) as rosbags' Qos, the
    metadata's offered_qos_profiles."""
    from rosbags.interfaces import (
        Qos, QosDurability, QosHistory, QosLiveliness, QosReliability, QosTime)

    def duration(value: Any) -> Any:
        sec, nsec = divmod(int(value.nanoseconds), 1_000_000_000)
        return QosTime(sec, nsec)

    return Qos(QosHistory(int(profile.history)), int(profile.depth),
               QosReliability(int(profile.reliability)), QosDurability(int(profile.durability)),
               duration(profile.deadline), duration(profile.lifespan),
               QosLiveliness(int(profile.liveliness)),
               duration(profile.liveliness_lease_duration),
               bool(profile.avoid_ros_namespace_conventions))


def qos_profiles(text: str) -> list[Any]:
    """rosbags Qos profiles of an offered_qos_profiles YAML text ('' : none)."""
    from rosbags.rosbag2.errors import ReaderError
    from rosbags.rosbag2.metadata import parse_qos
    try:
        return parse_qos(text) if text else []
    except ReaderError:
        return []


def type_hash_of(msgtype: str, msgdef: str) -> str:
    """The RIHS01 hash of a message type from its recorded definition (ros2msg with its
    dependencies), or of the installed definition when that one cannot be parsed."""
    from rosbags.typesys import Stores, get_types_from_msg, get_typestore
    try:
        store = get_typestore(Stores.EMPTY)
        store.register(get_types_from_msg(msgdef, msgtype))
        return str(store.hash_rihs01(msgtype))
    except Exception:   # rosbags raises many kinds on a definition it cannot read
        return message_definition(msgtype)[1]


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

    A bag directory without metadata.yaml (a recording that a crash cut short) is read by
    io.recovery to its last complete chunk; the RunData's warnings say so, and what was
    lost.

    Raises:
        IdentificationError: 'input' (unreadable, no such topic, another type) or 'data'
            (a joint missing, a field absent or of the wrong length, a value not finite).
    """
    if os.path.isdir(path) and not os.path.isfile(os.path.join(path, 'metadata.yaml')):
        return _recovered_joint_states(path, joint_names, topic)
    reader = _open_bag(path)
    try:
        found = [c for c in reader.connections if c.topic == topic]
        _check_topic(path, topic, [(c.topic, c.msgtype) for c in reader.connections])
        return _joint_state_run(path, topic, ((timestamp, raw) for _, timestamp, raw in
                                              reader.messages(connections=found)), joint_names)
    finally:
        reader.close()


def _recovered_joint_states(path: str | os.PathLike[str], joint_names: Sequence[str],
                            topic: str) -> RunData:
    """read_joint_states of a bag that was not closed (io.recovery)."""
    from isoglide_ros.io.recovery import Topic, scan_bag, scan_text
    scans = scan_bag(path)
    topics: list[tuple[str, str]] = []
    messages: list[tuple[int, bytes]] = []
    for scan in scans:
        wanted = set()
        for item in scan:
            if isinstance(item, Topic):
                topics.append((item.topic, item.msgtype))
                if item.topic == topic:
                    wanted.add(item.id)
            elif item.topic_id in wanted:
                messages.append((item.timestamp, item.data))
    note = (f'{path}: a recording that was not closed (no metadata.yaml: the recorder was '
            f'killed?), read to its last complete chunk: ' + scan_text(scans)
            + f'; `record --recover {path}` rewrites it as a complete bag')
    if not messages:
        raise IdentificationError('input', note.replace('read to its last complete chunk',
                                                        'holding no complete message'))
    _check_topic(path, topic, topics)
    return _joint_state_run(path, topic, messages, joint_names)._replace(warnings=(note,))


def _check_topic(path: str | os.PathLike[str], topic: str,
                 topics: Sequence[tuple[str, str]]) -> None:
    """IdentificationError ('input') unless the bag's (topic, type) pairs have `topic` as a
    JointState."""
    found = [msgtype for name, msgtype in topics if name == topic]
    if not found:
        names = sorted({f'{name} ({msgtype})' for name, msgtype in topics})
        raise IdentificationError('input', f'{path}: no topic {topic} in the bag (it has '
                                  f'{", ".join(names) or "no topics"})')
    wrong = [msgtype for msgtype in found if msgtype != JOINT_STATE]
    if wrong:
        raise IdentificationError('input', f'{path}: {topic} is a {wrong[0]}, expected '
                                  f'{JOINT_STATE}')


def _joint_state_run(path: str | os.PathLike[str], topic: str,
                     messages: Iterable[tuple[int, bytes]], joint_names: Sequence[str]
                     ) -> RunData:
    """RunData of a topic's (receive time [ns], CDR bytes) messages."""
    decoder = JointStateReader(joint_names)   # its shortcut: names in this order
    where = f'{path} {topic}'
    stamps: list[int] = []
    received: list[int] = []
    values: list[list[list[float]]] = []
    for index, (timestamp, raw) in enumerate(messages):
        sec, nanosec, names, *arrays = _decoded(decoder, raw, index, where)
        stamps.append(sec * NS_PER_S + nanosec)
        received.append(timestamp)
        values.append(_joint_values(names, arrays, joint_names, index, where))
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
           'bag_messages', 'bag_qos', 'message_definition', 'qos_profiles', 'read_joint_states',
           'type_hash_of', 'typestore']
