"""Bags that a crash cut short: read to their last complete chunk, and rewritten (no ROS).

A recorder killed by SIGKILL, an OOM kill or a power loss never finishes its bag: no
metadata.yaml, and an MCAP file without its summary section and footer, which readers that
start from the footer (rosbags, the mcap library) refuse. rosbag2's answer is ``ros2 bag
reindex``, which rebuilds metadata.yaml from the storage files. Here:

- :class:`McapScan` reads an MCAP file from the front, record by record (the MCAP
  specification's data section: Schema, Channel and Message records, most of them inside
  Chunk records, each chunk complete in itself: its records, its size, optionally its CRC
  and compression), up to the first record that the file does not hold whole; every
  complete chunk is read, what follows it is lost. A chunk whose CRC does not match or
  whose records do not parse is skipped and counted.
- :class:`SqliteScan` reads the committed rows of a rosbag2 sqlite3 file (a killed
  recorder's last transaction rolls back when the file is opened).
- :func:`scan_bag` picks the scan for a bag directory, :func:`recover_bag` rewrites a
  complete bag in place (``record --recover DIR``): the recovered messages in a new storage
  file of the same name, the cut original kept beside it as ``<file>.cut``, metadata.yaml
  written last.

The `record` node closes a chunk and flushes it to the disk at least once a second
(io.bags.BagWriter.flush), so a crash loses about the last second.
"""

import glob
import mmap
import os
import re
import shutil
import sqlite3
import struct
import zlib
from collections.abc import Iterator
from pathlib import Path
from typing import Any, NamedTuple

from isoglide_ros.errors import IdentificationError

MAGIC = b'\x89MCAP0\r\n'
OP_HEADER, OP_FOOTER, OP_SCHEMA, OP_CHANNEL, OP_MESSAGE, OP_CHUNK, OP_DATA_END = (
    0x01, 0x02, 0x03, 0x04, 0x05, 0x06, 0x0F)
RECORD_PREFIX = 9   # opcode (uint8) and content length (uint64)


class Topic(NamedTuple):
    """A topic of a scanned bag, as a new bag needs it."""

    id: int
    topic: str
    msgtype: str
    msgdef: str
    type_hash: str          # RIHS01_..., or '' if the storage did not hold it
    qos: str                # the offered_qos_profiles YAML, as stored


class Message(NamedTuple):
    """A message of a scanned bag: its topic's id, receive time [ns], CDR bytes."""

    topic_id: int
    timestamp: int
    data: bytes


class ScanSummary(NamedTuple):
    """What a scan found, once it has run to its end.

    Attributes:
        path: the storage file.
        messages: messages read.
        chunks: complete chunks read (MCAP; 0 for sqlite3).
        skipped: chunks skipped (a CRC that does not match, records that do not parse).
        lost: bytes at the end of the file that hold no complete record.
        closed: whether the file was finished (MCAP: its data end or footer record found).
        first, last: receive times of the first and last message [ns] (0 if none).
    """

    path: str
    messages: int
    chunks: int
    skipped: int
    lost: int
    closed: bool
    first: int
    last: int

    def text(self) -> str:
        """The scan in words, for warnings and the recover command."""
        span = ((self.last - self.first) * 1e-9) if self.messages else 0.0
        what = (f'{self.messages} messages ({span:.2f} s of receive times)'
                + (f' in {self.chunks} complete chunk(s)' if self.chunks else ''))
        if self.closed:
            return f'{self.path}: {what}; the file was finished'
        lost = f'{self.lost} bytes at its end hold no complete record (lost)' if self.lost \
            else 'nothing after them'
        skipped = f'; {self.skipped} damaged chunk(s) skipped' if self.skipped else ''
        return f'{self.path}: {what} read; {lost}{skipped}'


class McapScan:
    """Iterate over an MCAP file's Topics (as their channels appear) and Messages from its
    front, in file order, to the last complete record; then `summary`.

    Raises (while iterating):
        IdentificationError ('input'): not an MCAP file.
    """

    def __init__(self, path: str | os.PathLike[str]) -> None:
        self.path = str(path)
        self.summary = ScanSummary(self.path, 0, 0, 0, 0, False, 0, 0)

    def __iter__(self) -> Iterator[Topic | Message]:
        with open(self.path, 'rb') as stream:
            if not os.fstat(stream.fileno()).st_size:
                raise IdentificationError('input', f'{self.path}: empty (the recorder wrote '
                                          'nothing)')
            with mmap.mmap(stream.fileno(), 0, access=mmap.ACCESS_READ) as data:
                yield from self._scan(data)

    def _scan(self, data: mmap.mmap) -> Iterator[Topic | Message]:
        if data[:len(MAGIC)] != MAGIC[:min(len(data), len(MAGIC))]:
            raise IdentificationError('input', f'{self.path}: not an MCAP file')
        schemas: dict[int, tuple[str, str]] = {}
        counts = {'messages': 0, 'chunks': 0, 'skipped': 0}
        times: list[int] = []
        position, closed = len(MAGIC), False
        while position + RECORD_PREFIX <= len(data):
            opcode, length = struct.unpack_from('<BQ', data, position)
            start, end = position + RECORD_PREFIX, position + RECORD_PREFIX + length
            if end > len(data):
                break                                      # cut: this record is incomplete
            position = end
            if opcode in (OP_DATA_END, OP_FOOTER):
                closed = True
                break
            if opcode == OP_CHUNK:
                try:
                    items = list(_records(_chunk_records(data[start:end]), schemas))
                except (ValueError, struct.error, zlib.error, UnicodeDecodeError):
                    counts['skipped'] += 1
                    continue
                counts['chunks'] += 1
            else:
                try:
                    items = list(_records(data[start - RECORD_PREFIX:end], schemas))
                except (ValueError, struct.error, UnicodeDecodeError):
                    break                                  # a damaged record: stop there
            for item in items:
                if isinstance(item, Message):
                    counts['messages'] += 1
                    times.append(item.timestamp)
                yield item
        lost = 0 if closed else len(data) - position
        self.summary = ScanSummary(self.path, counts['messages'], counts['chunks'],
                                   counts['skipped'], lost, closed,
                                   min(times, default=0), max(times, default=0))


def _chunk_records(content: bytes) -> memoryview:
    """The records of a Chunk record's content, decompressed and checked against its CRC."""
    _, _, size, crc = struct.unpack_from('<QQQI', content, 0)
    compression, offset = _string(content, 28)
    (length,) = struct.unpack_from('<Q', content, offset)
    offset += 8
    packed = content[offset:offset + length]
    if len(packed) != length:
        raise ValueError('chunk records cut')
    if compression == '':
        records = packed
    elif compression == 'zstd':
        records = _zstd().decompress(packed)
    elif compression == 'lz4':
        import lz4.frame  # type: ignore[import-untyped]   # (rosbags' dependency)
        records = lz4.frame.decompress(packed)
    else:
        raise ValueError(f'unknown compression {compression!r}')
    if len(records) != size or (crc and zlib.crc32(records) != crc):
        raise ValueError('chunk size or CRC does not match')
    return memoryview(records)


def _zstd() -> Any:
    try:
        from compression import zstd  # type: ignore[import-not-found]   # Python >= 3.14
    except ImportError:
        from backports import zstd  # type: ignore[import-untyped, no-redef]  # (rosbags')
    return zstd


def _records(view: bytes | memoryview, schemas: dict[int, tuple[str, str]]
             ) -> Iterator[Topic | Message]:
    """The Topics and Messages of a sequence of whole records (other records skipped)."""
    view = memoryview(view)
    position = 0
    while position < len(view):
        opcode, length = struct.unpack_from('<BQ', view, position)
        start = position + RECORD_PREFIX
        position = start + length
        if position > len(view):
            raise ValueError('record beyond its chunk')
        content = bytes(view[start:position])
        if opcode == OP_SCHEMA:
            (key,) = struct.unpack_from('<H', content, 0)
            name, offset = _string(content, 2)
            _, offset = _string(content, offset)                  # encoding
            (size,) = struct.unpack_from('<I', content, offset)
            schemas[key] = (name, content[offset + 4:offset + 4 + size].decode())
        elif opcode == OP_CHANNEL:
            key, schema = struct.unpack_from('<HH', content, 0)
            topic, offset = _string(content, 4)
            _, offset = _string(content, offset)                  # message encoding
            metadata = _string_map(content, offset)
            msgtype, msgdef = schemas.get(schema, ('', ''))
            yield Topic(key, topic, msgtype, msgdef, metadata.get('topic_type_hash', ''),
                        metadata.get('offered_qos_profiles', ''))
        elif opcode == OP_MESSAGE:
            key, _, log_time, _ = struct.unpack_from('<HIQQ', content, 0)
            yield Message(key, log_time, content[22:])


def _string(content: bytes, offset: int) -> tuple[str, int]:
    (size,) = struct.unpack_from('<I', content, offset)
    end = offset + 4 + size
    if end > len(content):
        raise ValueError('string beyond its record')
    return content[offset + 4:end].decode(), end


def _string_map(content: bytes, offset: int) -> dict[str, str]:
    (size,) = struct.unpack_from('<I', content, offset)
    offset += 4
    end = offset + size
    out = {}
    while offset < end:
        key, offset = _string(content, offset)
        value, offset = _string(content, offset)
        out[key] = value
    return out


class SqliteScan:
    """Iterate over a rosbag2 sqlite3 file's Topics and Messages (committed rows, in time
    order); then `summary`."""

    def __init__(self, path: str | os.PathLike[str]) -> None:
        self.path = str(path)
        self.summary = ScanSummary(self.path, 0, 0, 0, 0, False, 0, 0)

    def __iter__(self) -> Iterator[Topic | Message]:
        try:
            connection = sqlite3.connect(self.path)   # (rolls back a hot journal)
            try:
                yield from self._rows(connection)
            finally:
                connection.close()
        except sqlite3.DatabaseError as error:
            raise IdentificationError('input', f'{self.path}: not a readable rosbag2 sqlite3 '
                                      f'file ({error})') from None

    def _rows(self, connection: sqlite3.Connection) -> Iterator[Topic | Message]:
        def columns(table: str) -> set[str]:
            return {row[1] for row in connection.execute(f'PRAGMA table_info({table})')}

        definitions: dict[str, str] = {}
        if 'encoded_message_definition' in columns('message_definitions'):
            definitions = dict(connection.execute(
                'SELECT topic_type, encoded_message_definition FROM message_definitions'))
        hashes = 'type_description_hash' in columns('topics')
        for key, topic, msgtype, qos, *digest in connection.execute(
                'SELECT id, name, type, offered_qos_profiles'
                + (', type_description_hash' if hashes else '') + ' FROM topics'):
            yield Topic(key, topic, msgtype, definitions.get(msgtype, ''),
                        digest[0] if digest else '', qos)
        count, first, last = 0, 0, 0
        for key, timestamp, data in connection.execute(
                'SELECT topic_id, timestamp, data FROM messages ORDER BY timestamp, id'):
            count += 1
            first, last = (timestamp if count == 1 else first), timestamp
            yield Message(key, timestamp, bytes(data))
        self.summary = ScanSummary(self.path, count, 0, 0, 0, False, first, last)


def storage_files(path: str | os.PathLike[str]) -> tuple[str, list[str]]:
    """(storage, its files in order) of a bag directory: 'mcap' or 'sqlite3' (natural order:
    name_2 before name_10).

    Raises:
        IdentificationError ('input'): no storage file, or files of both kinds.
    """
    found = {storage: sorted(glob.glob(os.path.join(str(path), pattern)), key=_natural)
             for storage, pattern in (('mcap', '*.mcap'), ('sqlite3', '*.db3'))}
    kinds = [k for k, files in found.items() if files]
    if len(kinds) != 1:
        raise IdentificationError('input', f'{path}: ' + (
            'no .mcap or .db3 storage file' if not kinds else
            'both .mcap and .db3 storage files: which is the bag?'))
    return kinds[0], found[kinds[0]]


def _natural(name: str) -> list[Any]:
    return [int(part) if part.isdigit() else part for part in re.split(r'(\d+)', name)]


def scan_bag(path: str | os.PathLike[str]) -> list[McapScan | SqliteScan]:
    """A scan per storage file of the bag directory `path`, in order."""
    storage, files = storage_files(path)
    return [McapScan(f) if storage == 'mcap' else SqliteScan(f) for f in files]


def scan_text(scans: list[McapScan | SqliteScan]) -> str:
    """The scans' summaries in words (after they ran)."""
    return '; '.join(scan.summary.text() for scan in scans)


def recover_bag(path: str | os.PathLike[str]) -> str:
    """Rewrite the bag directory `path` that a crash left without metadata.yaml into a
    complete bag, in place: the messages of every complete chunk (the committed rows of a
    sqlite3 file) in one new storage file named as the first original, each original kept
    as ``<file>.cut``; metadata.yaml last.

    Returns:
        What was recovered, in words.

    Raises:
        IdentificationError ('input'): `path` is no bag directory, it is complete already
            (has metadata.yaml), or it holds no message.
        IsoglideError: the new bag cannot be written.
    """
    from isoglide_ros.io.bags import BagWriter, qos_profiles, type_hash_of

    folder = Path(path)
    if not folder.is_dir():
        raise IdentificationError('input', f'{path}: no such bag directory')
    if (folder / 'metadata.yaml').exists():
        raise IdentificationError('input', f'{path}: has a metadata.yaml: the bag is complete '
                                  '(nothing to recover)')
    storage, files = storage_files(folder)
    name = Path(files[0]).stem
    work = folder / f'.recover-{name}'
    if work.exists():
        shutil.rmtree(work)                       # a recovery that was itself interrupted
    work.mkdir()
    scans = scan_bag(folder)
    topics: dict[tuple[int, int], str] = {}
    try:
        with BagWriter(work / name, storage) as writer:
            for index, scan in enumerate(scans):
                for item in scan:
                    if isinstance(item, Topic):
                        if item.topic not in writer.counts:
                            writer.add_topic(item.topic, item.msgtype, qos_profiles(item.qos),
                                             item.msgdef or None,
                                             item.type_hash or type_hash_of(item.msgtype,
                                                                            item.msgdef))
                        topics[index, item.id] = item.topic
                    elif (index, item.topic_id) in topics:
                        writer.write(topics[index, item.topic_id], item.timestamp, item.data)
            count = sum(writer.counts.values())
        if not count:
            raise IdentificationError('input', f'{path}: no message to recover ('
                                      + scan_text(scans) + ')')
        suffix = '.mcap' if storage == 'mcap' else '.db3'
        for original in files:
            os.replace(original, original + '.cut')
        os.replace(work / name / (name + suffix), folder / (name + suffix))
        os.replace(work / name / 'metadata.yaml', folder / 'metadata.yaml')
    finally:
        shutil.rmtree(work, ignore_errors=True)
    return (f'{path}: recovered {count} messages into {name}{suffix} and a new metadata.yaml '
            f'(the original kept as {", ".join(Path(f).name + ".cut" for f in files)}): '
            + scan_text(scans))


__all__ = ['McapScan', 'Message', 'ScanSummary', 'SqliteScan', 'Topic', 'recover_bag',
           'scan_bag', 'scan_text', 'storage_files']
