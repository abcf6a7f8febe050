"""Read rosbag2 bags (MCAP or sqlite3, with or without metadata.yaml) and repair crashed ones.

Reading goes through rosbags (``rosbags.rosbag2.Reader`` per storage file), decoding with the
bag's own definition of each type (epc_ros.bag.definitions) and the project's typestore for the
rest. A bag is read from what is on disk, not from metadata.yaml alone: every storage file in the
directory is read (in split order), so a bag with no metadata.yaml, a stale one, one of any
metadata version (4-9), or a bare ``.mcap`` file all read the same; metadata.yaml contributes
only what the files cannot hold (offered QoS of sqlite3 bags). rosbag2's zstd compression is
undone on reading: file compression (``.mcap.zstd``/``.db3.zstd``, decompressed into a temporary
directory while the reader is open) and message compression (each message a zstd frame).

A damaged MCAP file (a truncated tail after SIGKILL or power loss, a corrupt record) is read up to
its first incomplete or corrupt record by a tolerant scanner; the damage is reported in
``BagReader.damage`` (or raised as :class:`BagReadError` naming the file with ``strict=True``).
:func:`repair` rewrites such files as complete, indexed MCAP files and regenerates metadata.yaml.
"""

from __future__ import annotations

import heapq
import os
import re
import shutil
import struct
import tempfile
import zlib
from collections.abc import Iterable, Iterator
from dataclasses import dataclass, field
from io import BytesIO
from pathlib import Path
from typing import Any, NamedTuple

import zstandard
from mcap.data_stream import ReadDataStream
from mcap.opcode import Opcode
from mcap.records import Channel, Chunk, Footer, Header, Message, Metadata, Schema
from mcap.stream_reader import breakup_chunk
from mcap.writer import CompressionType, IndexType
from mcap.writer import Writer as McapWriter
from rosbags.interfaces import MessageDefinitionFormat, Qos
from rosbags.rosbag2 import Reader as Rosbag2Reader
from rosbags.rosbag2 import ReaderError
from rosbags.typesys.store import Typestore

from epc_ros.bag.conversion import MessageConverter
from epc_ros.bag.definitions import bag_typestore
from epc_ros.bag.metadata import (
    METADATA_RECORD_KEY,
    METADATA_RECORD_NAME,
    NO_MESSAGES_START_NS,
    FileSummary,
    TopicSummary,
    bag_metadata,
    parse_qos_profiles,
    read_metadata,
    serialized_metadata,
    write_metadata,
)
from epc_ros.bag.typestore import typestore as project_typestore

__all__ = [
    "BagMessage",
    "BagReadError",
    "BagReader",
    "DamageReport",
    "FileRepair",
    "McapScanner",
    "RepairReport",
    "TopicInfo",
    "read_messages",
    "repair",
    "storage_files",
]

MCAP_MAGIC = b"\x89MCAP0\r\n"
ZSTD_MAGIC = b"\x28\xb5\x2f\xfd"
ZSTD_SUFFIX = ".zstd"
STORAGE_SUFFIXES = (".mcap", ".db3", ".mcap.zstd", ".db3.zstd")
SERIALIZATION_FORMAT = "cdr"
"""The one message serialization this reader decodes (rosbag2's default, ROS 2's wire format)."""
_VALID_OPCODES = frozenset(int(op) for op in Opcode)
_SPLIT_INDEX = re.compile(r"_(\d+)$")


class BagReadError(Exception):
    """A bag (or one of its files) cannot be read; the message names the file."""


@dataclass(frozen=True, slots=True)
class DamageReport:
    """Where a storage file stops being readable and why."""

    path: Path
    offset: int
    reason: str

    def __str__(self) -> str:
        return f"{self.path}: {self.reason} at byte {self.offset}"


@dataclass(frozen=True, slots=True)
class TopicInfo:
    """A recorded topic: name, type, message count, the publishers' offered QoS."""

    name: str
    msgtype: str
    message_count: int
    offered_qos_profiles: tuple[Qos, ...] = ()


class BagMessage(NamedTuple):
    """One recorded message: topic, type, log (receive) time in ns, CDR bytes, and the
    deserialized rosbags message (None when read with ``deserialize=False``)."""

    topic: str
    msgtype: str
    log_time_ns: int
    data: bytes
    message: Any


# -- the tolerant MCAP scanner --------------------------------------------------------------
class McapScanner:
    """Read an MCAP file record by record, stopping at the first incomplete or corrupt record.

    ``records()`` yields mcap ``Schema``, ``Channel``, ``Message`` and ``Metadata`` records of
    the data section (chunks are opened and CRC-checked). Afterwards ``complete`` tells whether
    the footer was reached, ``damage`` says where and why reading stopped otherwise, and
    ``valid_end`` is the offset of the end of the last good record.
    """

    def __init__(self, path: os.PathLike | str) -> None:
        self.path = Path(path)
        self.complete = False
        self.damage: DamageReport | None = None
        self.valid_end = 0
        self.profile = ""

    def records(self) -> Iterator[Schema | Channel | Message | Metadata]:
        """The file's records in file order (see the class docstring)."""
        with open(self.path, "rb") as handle:
            size = os.fstat(handle.fileno()).st_size
            magic = handle.read(len(MCAP_MAGIC))
            if magic != MCAP_MAGIC:
                reason = "empty file" if not magic else "not an MCAP file (bad magic)"
                self.damage = DamageReport(self.path, 0, reason)
                return
            offset = self.valid_end = len(MCAP_MAGIC)
            in_summary = False
            while True:
                head = handle.read(9)
                if len(head) < 9:
                    self._stop(offset, "file ends without an MCAP footer (truncated)")
                    return
                opcode, length = struct.unpack("<BQ", head)
                if opcode not in _VALID_OPCODES:
                    self._stop(offset, f"invalid record opcode 0x{opcode:02x}")
                    return
                if offset + 9 + length > size:
                    self._stop(offset, f"record 0x{opcode:02x} of {length} bytes is cut off "
                               "(truncated)")
                    return
                body = handle.read(length)
                try:
                    yield from self._parse(opcode, body, length, in_summary)
                except _CorruptChunkError as err:
                    self._stop(offset, str(err))
                    return
                except Exception as err:  # noqa: BLE001 - any parse failure is damage
                    self._stop(offset, f"corrupt record 0x{opcode:02x}: {err}")
                    return
                offset += 9 + length
                self.valid_end = offset
                if opcode == Opcode.DATA_END:
                    in_summary = True
                if opcode == Opcode.FOOTER:
                    self.complete = handle.read(len(MCAP_MAGIC)) == MCAP_MAGIC
                    if not self.complete:
                        self._stop(offset, "footer without closing magic")
                    return

    def _parse(self, opcode: int, body: bytes, length: int, in_summary: bool):
        stream = ReadDataStream(BytesIO(body))
        if opcode == Opcode.HEADER:
            self.profile = Header.read(stream).profile
        elif opcode == Opcode.SCHEMA:
            yield Schema.read(stream)
        elif opcode == Opcode.CHANNEL:
            yield Channel.read(stream)
        elif opcode == Opcode.MESSAGE and not in_summary:
            yield Message.read(stream, length)
        elif opcode == Opcode.METADATA and not in_summary:
            yield Metadata.read(stream)
        elif opcode == Opcode.CHUNK:
            chunk = Chunk.read(stream)
            try:
                inner = breakup_chunk(chunk, validate_crc=True)
            except Exception as err:  # noqa: BLE001 - decompression or CRC failure
                raise _CorruptChunkError(f"corrupt chunk ({type(err).__name__}: {err})") from err
            yield from inner
        elif opcode == Opcode.FOOTER:
            Footer.read(stream)

    def _stop(self, offset: int, reason: str) -> None:
        self.damage = DamageReport(self.path, offset, reason)


class _CorruptChunkError(Exception):
    pass


def _check_serialization_format(path: Path, topic: str, serialization_format: str) -> None:
    """Refuse a topic whose messages are not CDR (the only format decoded and replayed)."""
    if serialization_format != SERIALIZATION_FORMAT:
        raise BagReadError(f"{path}: topic {topic} has serialization_format "
                           f"{serialization_format!r}; only {SERIALIZATION_FORMAT!r} can be read")


def _is_intact_mcap(path: Path) -> bool:
    """Whether the file ends with a footer and its closing magic (a finished MCAP file)."""
    try:
        with open(path, "rb") as handle:
            size = os.fstat(handle.fileno()).st_size
            if size < 8 + 9 + 20 + 8 + 8:
                return False
            if handle.read(8) != MCAP_MAGIC:
                return False
            handle.seek(size - 8 - 29)
            tail = handle.read()
    except OSError:
        return False
    return tail[-8:] == MCAP_MAGIC and tail[0] == Opcode.FOOTER


# -- storage files ----------------------------------------------------------------------------
def storage_files(bag: os.PathLike | str) -> list[Path]:
    """The storage files of a bag: a bare storage file itself, or a directory's, in split
    order (``x_0``, ``x_1``, ... ``x_10``). Storage files are ``.mcap`` and ``.db3``, and
    the same zstd-compressed (``.mcap.zstd``, ``.db3.zstd``: rosbag2's file compression)."""
    path = Path(bag)
    if path.is_file():
        return [path]
    if not path.is_dir():
        raise BagReadError(f"{path}: no such bag (neither a directory nor a file)")
    files = [p for p in path.iterdir()
             if p.is_file() and storage_kind(p) and not p.name.startswith(".")]

    def order(file: Path) -> tuple[int, str]:
        match = _SPLIT_INDEX.search(file.name[: -len(storage_kind(file))])
        return (int(match.group(1)) if match else -1, file.name)

    return sorted(files, key=order)


def storage_kind(path: Path) -> str:
    """The storage suffix of a file ('.mcap', '.db3', '.mcap.zstd', '.db3.zstd'), or ''."""
    return next((suffix for suffix in STORAGE_SUFFIXES if path.name.endswith(suffix)), "")


def decompress_message(data: bytes) -> bytes:
    """A message's CDR bytes, zstd-decompressed if rosbag2 message compression wrote it so.

    A zstd frame starts with its magic number, which no CDR message can (CDR starts with
    the encapsulation kind 0x00 0x0N), so this needs no metadata.yaml.

    Raises:
        BagReadError: a zstd frame that does not decompress.
    """
    if data[:4] != ZSTD_MAGIC:
        return data
    decompressor = zstandard.ZstdDecompressor().decompressobj()
    try:
        message = decompressor.decompress(data)
    except zstandard.ZstdError as err:
        raise BagReadError(f"a zstd-compressed message does not decompress: {err}") from err
    if not decompressor.eof:
        raise BagReadError("a zstd-compressed message does not decompress: the frame is cut off")
    return message


def decompress_file(path: Path, directory: Path) -> Path:
    """Decompress a ``.mcap.zstd``/``.db3.zstd`` file into `directory`; returns the copy.

    Raises:
        BagReadError: the file is not zstd or is cut off (names the file).
    """
    target = Path(directory) / path.name.removesuffix(ZSTD_SUFFIX)
    try:
        with open(path, "rb") as source, open(target, "wb") as copy:
            reader = zstandard.ZstdDecompressor().stream_reader(source, read_across_frames=True)
            shutil.copyfileobj(reader, copy, length=1 << 20)
    except zstandard.ZstdError as err:
        raise BagReadError(f"{path}: cannot decompress this zstd file: {err}") from err
    return target


@dataclass(slots=True)
class _Source:
    path: Path                                   # as in the bag (named in errors)
    storage_path: Path                           # what is read (a decompressed copy of .zstd)
    reader: Rosbag2Reader | None = None          # rosbags, for intact files
    scanned: list[tuple[int, str, bytes]] | None = None  # (log time, topic, data), damaged
    topics: dict[str, list[Any]] = field(default_factory=dict)  # name -> [type, count, qos]
    definitions: dict[str, tuple[str, str]] = field(default_factory=dict)  # type -> (fmt, text)
    start_ns: int = NO_MESSAGES_START_NS
    end_ns: int = 0
    message_count: int = 0


class BagReader:
    """Read a bag directory, a bare .mcap file or a sqlite3 (.db3) bag.

    Use as a context manager; iterate :meth:`messages`. Times are integer nanoseconds.
    """

    def __init__(self, path: os.PathLike | str, *, store: Typestore | None = None,
                 strict: bool = False) -> None:
        """Describe the bag to read.

        Args:
            path: bag directory, .mcap or .db3 file.
            store: the installed types (default: the project's typestore). Messages are
                deserialized with the bag's own definition of each type it defines (see
                epc_ros.bag.definitions), with these for the rest.
            strict: raise BagReadError on a damaged file instead of reading its good part.
        """
        self.path = Path(path)
        self.strict = strict
        self.damage: list[DamageReport] = []
        self._store = store
        self._sources: list[_Source] = []
        self._topics: dict[str, TopicInfo] = {}
        self._installed: Typestore | None = None
        self._decompressed: tempfile.TemporaryDirectory | None = None
        self._differing: frozenset[str] = frozenset()
        self._is_open = False

    def open(self) -> BagReader:
        """Open every storage file; a damaged MCAP file is scanned up to its damage.

        Raises:
            BagReadError: no storage file, an unreadable file (sqlite3, or any file with
                ``strict``), or a bag holding no readable data at all.
        """
        files = storage_files(self.path)
        if not files:
            raise BagReadError(f'{self.path}: no storage file in the bag (none of '
                               f'{", ".join(STORAGE_SUFFIXES)})')
        try:
            metadata = read_metadata(self.path) if self.path.is_dir() else None
        except ValueError:
            metadata = None  # a broken metadata.yaml is ignored: the files are the truth
        for file in files:
            self._sources.append(self._open_source(file))
        self._topics = self._merge_topics(metadata)
        self._store = self._typestore_for_bag(self._store)
        self._is_open = True
        return self

    def close(self) -> None:
        """Close every storage file (and delete decompressed copies)."""
        for source in self._sources:
            if source.reader is not None:
                source.reader.close()
        self._sources = []
        if self._decompressed is not None:
            self._decompressed.cleanup()
            self._decompressed = None
        self._is_open = False

    def __enter__(self) -> BagReader:
        return self.open()

    def __exit__(self, *_exc: object) -> None:
        self.close()

    # -- what the bag holds --------------------------------------------------------------------
    @property
    def topics(self) -> dict[str, TopicInfo]:
        """{topic name: TopicInfo} over every file."""
        return dict(self._topics)

    @property
    def files(self) -> list[Path]:
        """The storage files read."""
        return [s.path for s in self._sources]

    @property
    def message_count(self) -> int:
        """Messages readable in the bag."""
        return sum(s.message_count for s in self._sources)

    @property
    def start_ns(self) -> int:
        """Log time of the first message (NO_MESSAGES_START_NS if none)."""
        return min((s.start_ns for s in self._sources if s.message_count),
                   default=NO_MESSAGES_START_NS)

    @property
    def end_ns(self) -> int:
        """Log time of the last message (0 if none)."""
        return max((s.end_ns for s in self._sources if s.message_count), default=0)

    @property
    def duration_ns(self) -> int:
        """end_ns - start_ns (0 without messages)."""
        return self.end_ns - self.start_ns if self.message_count else 0

    @property
    def typestore(self) -> Typestore:
        """The typestore messages are deserialized with."""
        assert self._store is not None
        return self._store

    @property
    def installed_typestore(self) -> Typestore:
        """The installed types the bag's are compared with (the project's by default)."""
        assert self._installed is not None
        return self._installed

    @property
    def types_differing_from_installed(self) -> frozenset[str]:
        """Recorded types whose bag definition differs from the installed one (or that are
        not installed): their bytes decode only with the bag's definition."""
        return self._differing

    def converter(self, msgtype: str) -> MessageConverter:
        """Converts `msgtype`'s recorded bytes to the installed definition (for replay).

        Raises:
            ConversionError: the type is not installed.
        """
        return MessageConverter(msgtype, self.typestore, self.installed_typestore)

    def deserialize(self, data: bytes, msgtype: str) -> Any:
        """A CDR message as a rosbags message object.

        Raises:
            BagReadError: the type is unknown or the bytes do not match it.
        """
        store = self.typestore
        if msgtype not in store.fielddefs:
            raise BagReadError(f"{self.path}: no definition of message type {msgtype!r} in "
                               "the bag or the typestore")
        try:
            return store.deserialize_cdr(data, msgtype)
        except Exception as err:
            raise BagReadError(f"{self.path}: cannot deserialize a {msgtype}: {err}") from err

    def messages(
        self,
        topics: Iterable[str] | None = None,
        *,
        start_ns: int | None = None,
        stop_ns: int | None = None,
        deserialize: bool = True,
    ) -> Iterator[BagMessage]:
        """Messages in log-time order (message-compressed ones decompressed).

        Args:
            topics: only these topics (None: all).
            start_ns: only messages logged at or after this time.
            stop_ns: only messages logged before this time.
            deserialize: also deserialize each message (else ``message`` is None).
        """
        if not self._is_open:
            raise BagReadError(f"{self.path}: messages() before open()")
        wanted = None if topics is None else set(topics)
        types = {name: info.msgtype for name, info in self._topics.items()}
        streams = [self._source_messages(s, wanted, start_ns, stop_ns) for s in self._sources]
        for log_time_ns, topic, data in heapq.merge(*streams, key=lambda item: item[0]):
            try:
                data = decompress_message(data)
            except BagReadError as err:
                raise BagReadError(f"{self.path}: {topic} at {log_time_ns} ns: {err}") from err
            msgtype = types[topic]
            message = self.deserialize(data, msgtype) if deserialize else None
            yield BagMessage(topic, msgtype, log_time_ns, data, message)

    # -- internals -----------------------------------------------------------------------------
    def _open_source(self, path: Path) -> _Source:
        storage_path = path
        if path.name.endswith(ZSTD_SUFFIX):
            if self._decompressed is None:
                self._decompressed = tempfile.TemporaryDirectory(prefix="epc_ros_bag_")
            storage_path = decompress_file(path, Path(self._decompressed.name))
        source = _Source(path, storage_path)
        is_mcap = storage_path.suffix == ".mcap"
        if is_mcap and not _is_intact_mcap(storage_path):
            self._scan_damaged(source)
            return source
        reader = Rosbag2Reader(storage_path)
        try:
            reader.open()
        except (ReaderError, OSError, ValueError, KeyError) as err:
            if is_mcap:
                self._scan_damaged(source)
                return source
            raise BagReadError(f"{path}: cannot read this storage file: {err}") from err
        source.reader = reader
        for connection in reader.connections:
            _check_serialization_format(
                path, connection.topic, getattr(connection.ext, "serialization_format", "cdr"))
            entry = source.topics.setdefault(
                connection.topic, [connection.msgtype, 0, tuple(
                    getattr(connection.ext, "offered_qos_profiles", ()) or ())])
            entry[1] += connection.msgcount
            if connection.msgdef.format != MessageDefinitionFormat.NONE:
                fmt = "msg" if connection.msgdef.format == MessageDefinitionFormat.MSG else "idl"
                source.definitions.setdefault(connection.msgtype, (fmt, connection.msgdef.data))
        source.message_count = reader.message_count
        if reader.message_count:
            source.start_ns = reader.start_time
            source.end_ns = reader.end_time - 1
        return source

    def _scan_damaged(self, source: _Source) -> None:
        scanner = McapScanner(source.storage_path)
        schemas: dict[int, Schema] = {}
        channels: dict[int, Channel] = {}
        messages: list[tuple[int, str, bytes]] = []
        for record in scanner.records():
            if isinstance(record, Schema):
                schemas[record.id] = record
            elif isinstance(record, Channel):
                _check_serialization_format(source.path, record.topic, record.message_encoding)
                channels[record.id] = record
                schema = schemas.get(record.schema_id)
                msgtype = schema.name if schema else ""
                if record.topic not in source.topics:
                    qos = parse_qos_profiles(record.metadata.get("offered_qos_profiles", ""))
                    source.topics[record.topic] = [msgtype, 0, tuple(qos)]
                if schema and schema.encoding == "ros2msg" and schema.data:
                    source.definitions.setdefault(msgtype, ("msg", schema.data.decode()))
            elif isinstance(record, Message):
                channel = channels.get(record.channel_id)
                if channel is None:
                    continue
                messages.append((record.log_time, channel.topic, record.data))
                source.topics[channel.topic][1] += 1
        damage = scanner.damage or DamageReport(source.path, scanner.valid_end, "damaged")
        if self.strict:
            raise BagReadError(f"{damage}; {len(messages)} messages before it are readable "
                               f"(run 'epc-ros bag repair')")
        self.damage.append(damage)
        messages.sort(key=lambda item: item[0])
        source.scanned = messages
        source.message_count = len(messages)
        if messages:
            source.start_ns, source.end_ns = messages[0][0], messages[-1][0]

    def _merge_topics(self, metadata: dict | None) -> dict[str, TopicInfo]:
        recorded_qos: dict[str, tuple[Qos, ...]] = {}
        if metadata:
            for entry in metadata.get("topics_with_message_count") or ():
                topic = entry.get("topic_metadata") or {}
                try:
                    qos = tuple(parse_qos_profiles(topic.get("offered_qos_profiles")))
                except Exception:  # noqa: BLE001 - stale metadata is advisory only
                    qos = ()
                if topic.get("name"):
                    recorded_qos[topic["name"]] = qos
                    _check_serialization_format(self.path / "metadata.yaml", topic["name"],
                                                topic.get("serialization_format", "cdr"))
        merged: dict[str, list[Any]] = {}
        for source in self._sources:
            for name, (msgtype, count, qos) in source.topics.items():
                entry = merged.setdefault(name, [msgtype, 0, qos])
                entry[1] += count
                if not entry[2]:
                    entry[2] = qos
        return {name: TopicInfo(name, msgtype, count, qos or recorded_qos.get(name, ()))
                for name, (msgtype, count, qos) in merged.items()}

    def _typestore_for_bag(self, store: Typestore | None) -> Typestore:
        installed = project_typestore() if store is None else store
        definitions: dict[str, tuple[str, str]] = {}
        for source in self._sources:
            for msgtype, definition in source.definitions.items():
                definitions.setdefault(msgtype, definition)
        types = bag_typestore(definitions, installed)
        self._installed = installed
        self._differing = types.differing
        return types.store

    def _source_messages(self, source: _Source, wanted: set[str] | None,
                         start_ns: int | None, stop_ns: int | None
                         ) -> Iterator[tuple[int, str, bytes]]:
        if source.scanned is not None:
            for log_time_ns, topic, data in source.scanned:
                if wanted is not None and topic not in wanted:
                    continue
                if start_ns is not None and log_time_ns < start_ns:
                    continue
                if stop_ns is not None and log_time_ns >= stop_ns:
                    continue
                yield log_time_ns, topic, data
            return
        assert source.reader is not None
        connections = [c for c in source.reader.connections
                       if wanted is None or c.topic in wanted]
        if not connections:
            return
        try:
            for connection, log_time_ns, data in source.reader.messages(
                    connections, start=start_ns, stop=stop_ns):
                yield log_time_ns, connection.topic, bytes(data)
        except (ReaderError, zlib.error, ValueError) as err:
            raise BagReadError(f"{source.path}: {err}") from err


def read_messages(path: os.PathLike | str, topics: Iterable[str] | None = None, *,
                  start_ns: int | None = None, stop_ns: int | None = None,
                  ) -> Iterator[BagMessage]:
    """Every (deserialized) message of a bag, in log-time order; see BagReader.messages."""
    with BagReader(path) as reader:
        yield from reader.messages(topics, start_ns=start_ns, stop_ns=stop_ns)


# -- repair ---------------------------------------------------------------------------------
@dataclass(frozen=True, slots=True)
class FileRepair:
    """What repair did to one storage file."""

    path: Path
    message_count: int
    rewritten: bool
    damage: DamageReport | None = None


@dataclass(frozen=True, slots=True)
class RepairReport:
    """The outcome of :func:`repair`."""

    bag: Path
    files: tuple[FileRepair, ...]
    metadata_path: Path | None

    @property
    def message_count(self) -> int:
        """Messages in the bag after repair."""
        return sum(f.message_count for f in self.files)

    @property
    def recovered_count(self) -> int:
        """Messages in the files that had to be rewritten (recovered from damage)."""
        return sum(f.message_count for f in self.files if f.rewritten)


@dataclass(slots=True)
class _TopicTally:
    msgtype: str
    count: int = 0
    qos: tuple[Qos, ...] = ()
    type_hash: str = ""


def repair(bag: os.PathLike | str, *, keep_original: bool = False) -> RepairReport:
    """Re-index a bag after SIGKILL or power loss; regenerate metadata.yaml.

    Each .mcap file that lacks its footer (or is otherwise damaged) is rewritten, next to it
    and then renamed over it, as a complete, indexed MCAP file holding every message of its
    good prefix; intact files are left as they are. metadata.yaml is then written afresh from
    the files (so a stale one is replaced). A bare .mcap file is repaired in place, without
    metadata.yaml.

    Args:
        bag: bag directory or .mcap file.
        keep_original: keep each rewritten file's original as ``<file>.orig``.

    Raises:
        BagReadError: no .mcap file, or a file with no readable MCAP header.
    """
    bag = Path(bag)
    files = [f for f in storage_files(bag) if f.suffix == ".mcap"]
    if not files:
        raise BagReadError(f"{bag}: no .mcap storage file to repair")
    tallies: dict[str, _TopicTally] = {}
    summaries: list[FileSummary] = []
    repairs: list[FileRepair] = []
    for file in files:
        intact = _is_intact_mcap(file)
        tally_before = {k: v.count for k, v in tallies.items()}
        if intact:
            summary, damage = _tally_file(file, tallies, rewrite_to=None)
            if damage is not None:  # footer present but a corrupt record inside
                intact = False
                for name, tally in tallies.items():
                    tally.count = tally_before.get(name, 0)
        if not intact:
            tmp = file.with_name(f".{file.name}.repair.tmp")
            summary, damage = _tally_file(file, tallies, rewrite_to=tmp)
            if damage is not None and damage.offset == 0:
                tmp.unlink(missing_ok=True)
                raise BagReadError(f"{damage}: nothing to recover")
            if keep_original:
                os.replace(file, file.with_name(file.name + ".orig"))
            os.replace(tmp, file)
        repairs.append(FileRepair(file, summary.message_count, not intact,
                                  None if intact else damage))
        summaries.append(summary)
    metadata_path = None
    if bag.is_dir():
        topics = [TopicSummary(name, t.msgtype, t.count, t.qos, t.type_hash)
                  for name, t in tallies.items()]
        metadata_path = write_metadata(bag, bag_metadata(topics, summaries))
    return RepairReport(bag, tuple(repairs), metadata_path)


def _tally_file(path: Path, tallies: dict[str, _TopicTally], *, rewrite_to: Path | None
                ) -> tuple[FileSummary, DamageReport | None]:
    """Scan one file, counting messages per topic; optionally copy its good part to a new
    complete MCAP file."""
    scanner = McapScanner(path)
    writer: McapWriter | None = None
    stream = None
    if rewrite_to is not None:
        stream = open(rewrite_to, "wb")  # noqa: SIM115 - closed below
        writer = McapWriter(stream, compression=CompressionType.ZSTD, index_types=IndexType.ALL)
    schemas: dict[int, Schema] = {}
    schema_ids: dict[int, int] = {}
    channel_ids: dict[int, int] = {}
    channel_topics: dict[int, str] = {}
    count, start_ns, end_ns = 0, NO_MESSAGES_START_NS, 0
    file_counts: dict[str, int] = {}
    store = project_typestore()
    started = False
    try:
        for record in scanner.records():
            if writer is not None and not started:
                writer.start(profile=scanner.profile or "ros2", library="epc_ros.bag.repair")
                started = True
            if isinstance(record, Schema):
                if writer is not None and record.id not in schema_ids:
                    schema_ids[record.id] = writer.register_schema(
                        record.name, record.encoding, record.data)
                schemas[record.id] = record
            elif isinstance(record, Channel):
                if record.id in channel_topics:
                    continue
                channel_topics[record.id] = record.topic
                schema = schemas.get(record.schema_id)
                msgtype = schema.name if schema else ""
                tally = tallies.setdefault(record.topic, _TopicTally(msgtype))
                qos = parse_qos_profiles(record.metadata.get("offered_qos_profiles", ""))
                if qos:
                    tally.qos = tuple(qos)
                tally.type_hash = tally.type_hash or record.metadata.get("topic_type_hash", "")
                if not tally.type_hash and msgtype in store.fielddefs:
                    tally.type_hash = store.hash_rihs01(msgtype)
                if writer is not None:
                    channel_ids[record.id] = writer.register_channel(
                        record.topic, record.message_encoding,
                        schema_ids.get(record.schema_id, 0), dict(record.metadata))
            elif isinstance(record, Message):
                topic = channel_topics.get(record.channel_id)
                if topic is None:
                    continue
                if writer is not None:
                    writer.add_message(channel_ids[record.channel_id], record.log_time,
                                       record.data, record.publish_time, record.sequence)
                tallies[topic].count += 1
                file_counts[topic] = file_counts.get(topic, 0) + 1
                count += 1
                start_ns = min(start_ns, record.log_time)
                end_ns = max(end_ns, record.log_time)
            elif isinstance(record, Metadata) and writer is not None:
                if record.name != METADATA_RECORD_NAME:  # rosbag2's is regenerated from the files
                    writer.add_metadata(record.name, dict(record.metadata))
        if writer is not None:
            if not started:
                writer.start(profile="ros2", library="epc_ros.bag.repair")
            file_summary = FileSummary(path.name, start_ns if count else NO_MESSAGES_START_NS,
                                       end_ns - start_ns if count else 0, count)
            file_topics = [TopicSummary(name, tallies[name].msgtype, file_counts.get(name, 0),
                                        tallies[name].qos, tallies[name].type_hash)
                           for name in dict.fromkeys(channel_topics.values())]
            writer.add_metadata(METADATA_RECORD_NAME, {METADATA_RECORD_KEY: serialized_metadata(
                bag_metadata(file_topics, [file_summary]))})
            writer.finish()
            stream.flush()
            os.fsync(stream.fileno())
    finally:
        if stream is not None:
            stream.close()
    summary = FileSummary(path.name, start_ns if count else NO_MESSAGES_START_NS,
                          end_ns - start_ns if count else 0, count)
    return summary, (None if scanner.complete else scanner.damage)

