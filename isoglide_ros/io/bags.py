"""Recorded runs: rosbag2 directories (MCAP or sqlite3) and CSV files, in and out (no ROS).

Bags are written and read with the `rosbags` library, in the format of ROS 2 Jazzy's
``ros2 bag record``: a directory holding metadata.yaml (rosbag2 version 9) and one storage
file (``<name>.mcap``, or ``<name>.db3`` for sqlite3), each topic with its message
definition (``ros2msg``, what Foxglove and PlotJuggler decode) and its RIHS01 type hash.
:class:`BagWriter` writes serialized (CDR) messages as they came off the wire: the `record`
node writes through it, and so can a test or a simulation.

:func:`read_run` reads the joint states of a run for identification: from a bag, a
sensor_msgs/JointState topic (``/joint_states`` by default: what ros2_control's
joint_state_broadcaster publishes) with position, velocity and effort per joint, joints
matched by name (other joints are ignored); or a CSV file (:func:`write_csv`'s layout).
Bad input raises IdentificationError naming the file and the reason, with its `kind`.
"""

import csv
import functools
import glob
import math
import os
import re
import struct
import sys
from typing import NamedTuple

import numpy as np

from isoglide_ros.errors import IdentificationError, IsoglideError

STORAGES = ('mcap', 'sqlite3')
ROSBAG2_VERSION = 9        # metadata version of ROS 2 Jazzy's rosbag2
JOINT_STATE = 'sensor_msgs/msg/JointState'
DEFAULT_TOPIC = '/joint_states'
FIELDS = ('position', 'velocity', 'effort')
UNITS = {'position': 'm', 'velocity': 'm/s', 'effort': 'N'}


class RunData(NamedTuple):
    """Joint states of a run, in the order of `joint_names`.

    Attributes:
        t: sample times [s], (N,) (header stamps; receive times where a stream has none).
        q, qd, effort: positions [m], velocities [m/s], efforts [N], (N, 3).
        joint_names: the joints, in column order.
        source: where the data came from (for reports).
    """

    t: np.ndarray
    q: np.ndarray
    qd: np.ndarray
    effort: np.ndarray
    joint_names: tuple
    source: str


# --- message definitions ------------------------------------------------------------------

@functools.lru_cache(maxsize=1)
def typestore():
    """The rosbags type store of ROS 2 Jazzy (standard messages), extended on demand."""
    from rosbags.typesys import Stores, get_typestore
    return get_typestore(Stores.ROS2_JAZZY)


def message_definition(msgtype):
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


def _register(store, msgtype):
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


def _named_types(fields):
    """The message types that rosbags field definitions (name, (nodetype, ...)) refer to."""
    from rosbags.interfaces import Nodetype
    out = []

    def visit(node):
        kind, detail = node
        if kind == Nodetype.NAME:
            out.append(detail)
        elif kind in (Nodetype.ARRAY, Nodetype.SEQUENCE):
            visit(detail[0])

    for _, definition in fields:
        visit(definition)
    return out


def _find_msg_file(msgtype):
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

    def __init__(self, path, storage='mcap'):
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
        self._connections = {}
        self._hashes = {}
        self.counts = {}
        self.closed = False

    def add_topic(self, topic, msgtype, qos_profiles=(), msgdef=None, type_hash=None):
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

    def type_hash(self, topic):
        """The RIHS01 type hash written for `topic`."""
        return self._hashes[topic]

    def write(self, topic, timestamp, data):
        """Write one serialized (CDR) message received at `timestamp` [ns]."""
        self._writer.write(self._connections[topic], int(timestamp), data)
        self.counts[topic] += 1

    def close(self):
        """Finish the storage file and write metadata.yaml (once)."""
        if not self.closed:
            self.closed = True
            self._writer.close()

    def __enter__(self):
        return self

    def __exit__(self, *exc):
        self.close()
        return False


# --- reading ------------------------------------------------------------------------------

def bag_messages(path, topics=None):
    """(topic, msgtype, timestamp [ns], raw CDR bytes) of a bag's messages in time order."""
    reader = _open_bag(path)
    try:
        connections = [c for c in reader.connections if topics is None or c.topic in topics]
        for connection, timestamp, raw in reader.messages(connections=connections):
            yield connection.topic, connection.msgtype, timestamp, bytes(raw)
    finally:
        reader.close()


def _open_bag(path):
    from rosbags.rosbag2 import Reader
    from rosbags.rosbag2.errors import ReaderError
    try:
        reader = Reader(path)
        reader.open()
    except (ReaderError, OSError, ValueError, KeyError) as error:
        raise IdentificationError('input', f'{path}: not a readable rosbag2 directory '
                                  f'({error})') from None
    return reader


def read_joint_states(path, joint_names, topic=DEFAULT_TOPIC):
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
        stamps, received, values = [], [], []
        for index, (_, timestamp, raw) in enumerate(reader.messages(connections=found)):
            try:
                msg = parse_joint_state(raw)
            except (ValueError, struct.error, UnicodeDecodeError) as error:
                raise IdentificationError('data', f'{path} {topic}: message {index} is not a '
                                          f'JointState in CDR ({error})') from None
            stamps.append(msg.stamp)
            received.append(timestamp)
            values.append(_joint_values(msg, joint_names, index, f'{path} {topic}'))
    finally:
        reader.close()
    if not values:
        raise IdentificationError('samples', f'{path}: {topic} has no messages')
    stamps = np.array(stamps, dtype=np.int64)
    source = f'{path} ({topic})'
    if not stamps.any():   # a publisher that does not stamp: the recorder's receive time
        stamps = np.array(received, dtype=np.int64)
        source += ', receive times (header stamps are 0)'
    data = np.array(values)                                   # (N, 3 fields, 3 joints)
    return _run(stamps, data, joint_names, source)


class JointStateValues(NamedTuple):
    """What identification reads of a sensor_msgs/JointState."""

    stamp: int            # ns
    name: list
    position: np.ndarray
    velocity: np.ndarray
    effort: np.ndarray


def parse_joint_state(raw):
    """A serialized (CDR) sensor_msgs/JointState: its stamp, names and arrays.

    Written here rather than taken from rosbags: Fast DDS pads a message to a multiple of
    8 bytes, and rosbags 0.11 refuses more than 3 bytes of padding (a JointState whose
    last array is empty, or whose names have other lengths, comes out 4 bytes longer).
    """
    raw = memoryview(raw)
    if len(raw) < 4 or raw[0] != 0 or raw[1] not in (0, 1):
        raise ValueError('no CDR encapsulation header')
    order = '<' if raw[1] == 1 else '>'
    position = 4

    def align(size):
        nonlocal position
        position += (-(position - 4)) % size

    def uint32():
        nonlocal position
        align(4)
        value = struct.unpack_from(order + 'I', raw, position)[0]
        position += 4
        return value

    def string():
        nonlocal position
        size = uint32()
        text = bytes(raw[position:position + size]).rstrip(b'\0').decode('utf-8')
        position += size
        return text

    def doubles():
        nonlocal position
        count = uint32()
        if count:
            align(8)
        if position + 8 * count > len(raw):
            raise ValueError(f'array of {count} values past the end of the message')
        values = np.frombuffer(raw, dtype=order + 'f8', count=count, offset=position)
        position += 8 * count
        return values.astype(float)

    sec = struct.unpack_from(order + 'i', raw, position)[0]
    position += 4
    nanosec = uint32()
    string()                                               # frame_id
    names = [string() for _ in range(uint32())]
    return JointStateValues(sec * 1_000_000_000 + nanosec, names, doubles(), doubles(),
                            doubles())


def _run(stamps_ns, data, joint_names, source):
    t = (stamps_ns - stamps_ns[0]) * 1e-9
    return RunData(t, data[:, 0], data[:, 1], data[:, 2], tuple(joint_names), source)


def _joint_values(msg, joint_names, index, where):
    """(3 fields, 3 joints) of one JointState, joints matched by name."""
    names = list(msg.name)
    order = []
    for joint in joint_names:
        if joint not in names:
            raise IdentificationError('data', f'{where}: joint {joint!r} missing from message '
                                      f'{index} (it names {names}; expected '
                                      f'{list(joint_names)})')
        order.append(names.index(joint))
    out = []
    for field in FIELDS:
        values = getattr(msg, field)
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


def csv_header(joint_names):
    """The column names of write_csv: 't [s]', then '<joint>/<field> [unit]'."""
    return ['t [s]'] + [f'{j}/{f} [{UNITS[f]}]' for f in FIELDS for j in joint_names]


def write_csv(path, run):
    """Write RunData as CSV: t, then position, velocity and effort of each joint."""
    rows = np.column_stack([run.t, run.q, run.qd, run.effort])
    with open(path, 'w', newline='', encoding='utf-8') as stream:
        stream.write(','.join(csv_header(run.joint_names)) + '\n')
        np.savetxt(stream, rows, delimiter=',', fmt='%.17g')


def read_csv(path, joint_names):
    """RunData from a CSV file: a header row naming a time column ('t', 'time' or
    '__time') and, for each joint, columns ending in '<joint>/position', '/velocity' and
    '/effort' (units in brackets are ignored; PlotJuggler's '/joint_states/<joint>/position'
    works too). SI units.

    Raises:
        IdentificationError: 'input' (unreadable, no header) or 'data' (a column missing, a
            value not a finite number).
    """
    try:
        with open(path, newline='', encoding='utf-8') as stream:
            rows = list(csv.reader(stream))
    except (OSError, UnicodeDecodeError) as error:
        raise IdentificationError('input', f'{path}: cannot read the CSV file: {error}') \
            from None
    if not rows:
        raise IdentificationError('input', f'{path}: empty CSV file')
    header = [re.sub(r'\s*\[.*\]\s*$', '', h).strip() for h in rows[0]]
    time_columns = [i for i, h in enumerate(header) if h in ('t', 'time', '__time')]
    if not time_columns:
        raise IdentificationError('input', f'{path}: no time column (t, time or __time) in '
                                  f'the header {rows[0]}')
    columns = [time_columns[0]]
    for field in FIELDS:
        for joint in joint_names:
            matches = [i for i, h in enumerate(header)
                       if h == f'{joint}/{field}' or h.endswith(f'/{joint}/{field}')]
            if not matches:
                raise IdentificationError('data', f'{path}: no column {joint}/{field} (joint '
                                          f'{joint!r} missing or its {field} absent)')
            columns.append(matches[0])
    values = []
    for number, row in enumerate(rows[1:], start=2):   # the file's line numbers
        if not row:
            continue
        try:
            values.append([float(row[i]) for i in columns])
        except (ValueError, IndexError):
            bad = next(i for i in columns if i >= len(row) or not _is_number(row[i]))
            cell = f'{row[bad]!r} is not a number' if bad < len(row) else 'no value (short row)'
            raise IdentificationError('data', f'{path}: line {number}, column '
                                      f'{rows[0][bad]!r}: {cell}') from None
    table = np.array(values, dtype=float).reshape(-1, len(columns))
    if not np.isfinite(table).all():
        row = int(np.argwhere(~np.isfinite(table))[0, 0])
        raise IdentificationError('data', f'{path}: data row {row + 1} holds a value that is '
                                  f'not finite')
    if not len(table):
        raise IdentificationError('samples', f'{path}: no data rows')
    t = table[:, 0]
    data = table[:, 1:].reshape(-1, 3, len(joint_names))
    return RunData(t - t[0], data[:, 0], data[:, 1], data[:, 2], tuple(joint_names),
                   str(path))


def _is_number(text):
    try:
        float(text)
        return True
    except ValueError:
        return False


def read_run(path, joint_names, topic=DEFAULT_TOPIC):
    """A run from a bag directory (or its .mcap/.db3 file) or a .csv file: RunData."""
    path = str(path)
    if os.path.isfile(path) and path.lower().endswith('.csv'):
        return read_csv(path, joint_names)
    if os.path.isfile(path) and path.endswith(('.mcap', '.db3')):
        path = os.path.dirname(path) or '.'
    if not os.path.isdir(path):
        raise IdentificationError('input', f'{path}: no such bag directory or CSV file')
    if not os.path.isfile(os.path.join(path, 'metadata.yaml')):
        found = glob.glob(os.path.join(path, '*.mcap')) + glob.glob(os.path.join(path, '*.db3'))
        raise IdentificationError('input', f'{path}: no metadata.yaml: not a rosbag2 directory'
                                  + (' (a bag whose recording was not closed?)' if found else ''))
    return read_joint_states(path, joint_names, topic)
