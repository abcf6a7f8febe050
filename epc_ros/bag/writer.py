"""A rosbag2-layout MCAP bag writer that fsyncs on a period, splits by size or duration (no rclpy).

Layout, as ``ros2 bag record -s mcap`` (Jazzy, metadata version 9) writes it::

    <bag>/<bag>_0.mcap, <bag>_1.mcap, ...   profile ``ros2``, channels ``cdr``, schemas ``ros2msg``
    <bag>/metadata.yaml                     written on close (and at every split), atomically

Durability. A message counts as *kept* once it is fsynced. Every ``flush_period_s`` (default 1 s)
the writer ends the MCAP chunk in progress (``mcap.writer.Writer.flush()``, public since mcap
1.6, which finalizes the chunk and writes its message indexes), flushes the file and fsyncs it.
So each second of data is a complete, CRC-checked chunk on disk: after SIGKILL or power loss the
file is a valid MCAP prefix plus at most one partial chunk, and ``epc_ros.bag.reader.repair``
re-indexes it losing only what was not yet fsynced (less than one flush period). Chunking (rather
than unchunked records) keeps the chunk and message indexes that readers use to seek, and zstd
compression per chunk. With an mcap library without ``Writer.flush()``, the writer falls back
to ``use_chunking=False`` (every message a top-level record, flushed with the file), which has
the same durability but no index until close.

Errors. Any OSError while writing (a full disk, EFBIG under RLIMIT_FSIZE, EIO) raises
:class:`BagWriteError` naming the file and how many messages were kept; the writer then refuses
further writes, and everything fsynced before stays readable (``reader.repair`` makes it a
complete bag). A process that writes under RLIMIT_FSIZE must ignore SIGXFSZ (the recorder's
main() does), otherwise the kernel kills it instead of failing the write.
"""

from __future__ import annotations

import enum
import os
import time
from collections.abc import Callable, Iterable
from dataclasses import dataclass
from datetime import datetime
from pathlib import Path

from mcap.writer import CompressionType, IndexType
from mcap.writer import Writer as McapWriter
from rosbags.interfaces import Qos
from rosbags.typesys.store import Typestore

from epc_ros.bag.metadata import (
    METADATA_RECORD_KEY,
    METADATA_RECORD_NAME,
    NO_MESSAGES_START_NS,
    FileSummary,
    TopicSummary,
    bag_metadata,
    dump_qos_string,
    serialized_metadata,
    write_metadata,
)
from epc_ros.bag.typestore import typestore as project_typestore
from epc_ros.core.files.recording import RecorderParameters, parse_topic_list
from epc_ros.core.units import NS_PER_S
from epc_ros.interfaces import MSGS_PACKAGE, message_definitions

__all__ = [
    "BagWriteError",
    "BagWriter",
    "Compression",
    "RecorderParameters",
    "default_bag_name",
    "default_bag_path",
    "message_definition",
    "parse_topic_list",
]

PROFILE = "ros2"
LIBRARY = "epc_ros.bag.writer"
DEFINITION_SEPARATOR = "=" * 80 + "\n"
HAS_CHUNK_FLUSH = callable(getattr(McapWriter, "flush", None))
"""Whether this mcap library can end a chunk on demand (mcap >= 1.6)."""


class BagWriteError(OSError):
    """Writing the bag failed (disk full, file too large, I/O error); the fsynced part is kept."""


class Compression(enum.Enum):
    """Per-chunk compression of the MCAP files."""

    NONE = "none"
    ZSTD = "zstd"
    LZ4 = "lz4"


_MCAP_COMPRESSION = {
    Compression.NONE: CompressionType.NONE,
    Compression.ZSTD: CompressionType.ZSTD,
    Compression.LZ4: CompressionType.LZ4,
}


def default_bag_name(now: datetime | None = None) -> str:
    """epc_ros_bag_YYYY_MM_DD-HH_MM_SS, as rosbag2 names bags."""
    return (now or datetime.now()).strftime("epc_ros_bag_%Y_%m_%d-%H_%M_%S")


def default_bag_path(parent: os.PathLike | str = "bags", now: datetime | None = None) -> Path:
    """A bag directory under `parent` that does not exist yet (default name, then _1, _2...)."""
    base = Path(parent) / default_bag_name(now)
    candidate, suffix = base, 0
    while candidate.exists():
        suffix += 1
        candidate = base.with_name(f"{base.name}_{suffix}")
    return candidate


def message_definition(msgtype: str, store: Typestore | None = None) -> str:
    """The full rosbag2-style definition of `msgtype`: its .msg text, then one
    ``====...\\nMSG: pkg/Type`` section per nested type.

    The project's own types keep their msg_defs text verbatim (comments and all, as rosbag2
    embeds the installed .msg file); the others come from the rosbags Jazzy typestore.

    Raises:
        KeyError: the typestore does not know `msgtype`.
    """
    store = project_typestore() if store is None else store
    if msgtype not in store.fielddefs:
        raise KeyError(f"message type {msgtype!r} is not in the typestore")
    text, _digest = store.generate_msgdef(msgtype, ros_version=2)
    sections = text.split(DEFINITION_SEPARATOR)
    ours = _project_definitions()
    top = ours.get(msgtype.replace("/msg/", "/"))
    if top is not None:
        sections[0] = top
    for index in range(1, len(sections)):
        header, _, _body = sections[index].partition("\n")
        name = header.removeprefix("MSG: ").strip()
        if name in ours:
            sections[index] = f"{header}\n{ours[name]}"
    return DEFINITION_SEPARATOR.join(_ending_in_newline(s) for s in sections)


def _ending_in_newline(text: str) -> str:
    return text if text.endswith("\n") else text + "\n"


_OUR_DEFINITIONS: dict[str, str] | None = None


def _project_definitions() -> dict[str, str]:
    global _OUR_DEFINITIONS
    if _OUR_DEFINITIONS is None:
        try:
            _OUR_DEFINITIONS = {f"{MSGS_PACKAGE}/{name}": text
                                for name, text in message_definitions().items()}
        except FileNotFoundError:
            _OUR_DEFINITIONS = {}
    return _OUR_DEFINITIONS


@dataclass(slots=True)
class _Topic:
    name: str
    msgtype: str
    definition: str
    type_hash: str
    offered_qos: tuple[Qos, ...]
    is_qos_fixed: bool = False  # a channel carries offered_qos: it can no longer change
    kept_count: int = 0
    pending_count: int = 0


@dataclass(slots=True)
class _File:
    name: str
    channels: dict[str, int]
    start_ns: int = NO_MESSAGES_START_NS
    end_ns: int = 0
    kept_count: int = 0
    pending_count: int = 0
    first_log_ns: int | None = None

    def summary(self) -> FileSummary:
        duration = self.end_ns - self.start_ns if self.kept_count else 0
        start = self.start_ns if self.kept_count else NO_MESSAGES_START_NS
        return FileSummary(self.name, start, duration, self.kept_count)


class BagWriter:
    """Write serialized (CDR) messages into a new rosbag2 MCAP bag.

    Lifecycle: ``open()`` (or ``with``), ``add_topic()`` per topic, ``write()`` per message,
    ``close()``. Times are integer nanoseconds.
    """

    def __init__(
        self,
        bag_dir: os.PathLike | str,
        *,
        flush_period_s: float = 1.0,
        max_bag_size_bytes: int = 0,
        max_bag_duration_s: float = 0.0,
        compression: Compression = Compression.ZSTD,
        chunk_size_bytes: int = 4 * 1024 * 1024,
        store: Typestore | None = None,
        clock: Callable[[], float] = time.monotonic,
    ) -> None:
        """Describe the bag; nothing touches the disk before ``open()``.

        Args:
            bag_dir: directory to create (must not exist, or be empty).
            flush_period_s: longest wall time between fsyncs (s).
            max_bag_size_bytes: split to a new file once the current one reaches this (0: never).
            max_bag_duration_s: split once a file's messages span this long (s, 0: never).
            compression: per-chunk compression.
            chunk_size_bytes: a chunk also ends when its uncompressed size exceeds this.
            store: typestore for definitions and hashes (default: the project's).
            clock: monotonic clock (s) for the flush period (tests inject one).
        """
        if flush_period_s <= 0:
            raise ValueError(f"flush_period_s must be > 0, got {flush_period_s!r}")
        if max_bag_size_bytes < 0 or max_bag_duration_s < 0:
            raise ValueError("max_bag_size_bytes and max_bag_duration_s must be >= 0")
        self.path = Path(bag_dir)
        self.name = self.path.name
        self.flush_period_s = float(flush_period_s)
        self.max_bag_size_bytes = int(max_bag_size_bytes)
        self.max_bag_duration_ns = int(max_bag_duration_s * NS_PER_S)
        self.compression = compression
        self.chunk_size_bytes = int(chunk_size_bytes)
        self._store = store
        self._clock = clock
        self._topics: dict[str, _Topic] = {}
        self._files: list[_File] = []
        self._mcap: McapWriter | None = None
        self._stream = None
        self._schemas: dict[str, int] = {}
        self._flushed_size = 0
        self._pending_bytes = 0
        self._size_ratio = 1.0
        self._last_sync = 0.0
        self._error: BagWriteError | None = None
        self._closed = False

    # -- lifecycle -------------------------------------------------------------------------
    def open(self) -> BagWriter:
        """Create the bag directory and its first storage file."""
        if self._mcap is not None or self._closed:
            raise RuntimeError(f"{self.path}: open() called twice")
        if self.path.exists() and (not self.path.is_dir() or any(self.path.iterdir())):
            raise FileExistsError(f"{self.path} exists already, not overwriting")
        try:
            self.path.mkdir(parents=True, exist_ok=True)
        except OSError as err:
            raise BagWriteError(err.errno, f"{self.path}: cannot create the bag directory: "
                                f"{err.strerror}") from err
        self._open_file()
        return self

    def close(self) -> None:
        """Finish the current file (summary, index), fsync it and write metadata.yaml.

        After a write error only what was fsynced remains (no summary can be written); the
        file is closed and the error is not raised again.
        """
        if self._closed:
            return
        self._closed = True
        if self._mcap is None:
            return
        if self._error is not None:
            self._abandon_file()
            return
        try:
            self._finish_file()
            self._write_metadata()
        except OSError as err:
            self._abandon_file()
            raise self._failure("closing the bag", err) from err

    def __enter__(self) -> BagWriter:
        return self.open()

    def __exit__(self, *_exc: object) -> None:
        self.close()

    # -- topics and messages ---------------------------------------------------------------
    def add_topic(
        self,
        name: str,
        msgtype: str,
        *,
        offered_qos_profiles: Iterable[Qos] = (),
        definition: str | None = None,
        type_hash: str | None = None,
    ) -> None:
        """Register a topic (name, e.g. '/odom'; type, e.g. 'nav_msgs/msg/Odometry').

        The definition and RIHS01 hash come from the typestore unless given; a type the
        typestore does not know is recorded with an empty schema (readers then need it).
        The offered QoS profiles may still change (``set_offered_qos``) until the topic's
        MCAP channel is written, just before its first message; from then on every file's
        channel and metadata.yaml carry that same list (readers such as rosbags match a
        file's channels to metadata.yaml's topics by it, and a channel cannot change).

        Raises:
            ValueError: the topic exists with another type.
        """
        existing = self._topics.get(name)
        if existing is not None:
            if existing.msgtype != msgtype:
                raise ValueError(f"topic {name} is recorded as {existing.msgtype}, "
                                 f"not {msgtype}")
            return
        store = self._store or project_typestore()
        if definition is None:
            try:
                definition = message_definition(msgtype, store)
            except KeyError:
                definition = ""
        if type_hash is None:
            try:
                type_hash = store.hash_rihs01(msgtype) if msgtype in store.fielddefs else ""
            except Exception:  # noqa: BLE001 - a hash is optional metadata
                type_hash = ""
        topic = _Topic(name, msgtype, definition, type_hash, tuple(offered_qos_profiles))
        self._topics[name] = topic

    def set_offered_qos(self, name: str, profiles: Iterable[Qos]) -> bool:
        """Replace a topic's offered QoS (publishers found since add_topic) while its channel
        is not written yet; returns whether the list was taken (False once it is fixed)."""
        topic = self._topics[name]
        if topic.is_qos_fixed:
            return False
        topic.offered_qos = tuple(profiles)
        return True

    def write(self, topic: str, data: bytes, log_time_ns: int,
              publish_time_ns: int | None = None, sequence: int = 0) -> None:
        """Append one serialized message (receive time as log time, like rosbag2).

        ``sequence`` goes into the MCAP record's sequence field (u32; the recorder gives the
        publisher's DDS sequence number, so a reader can tell whether any was lost).

        Raises:
            KeyError: unknown topic (call add_topic first).
            BagWriteError: the disk refused the write (now, or at an earlier write).
        """
        if self._error is not None:
            raise self._error
        if self._mcap is None:
            raise RuntimeError(f"{self.path}: write() before open() or after close()")
        record = self._topics[topic]
        current = self._files[-1]
        if self._is_split_due(current, log_time_ns):
            self._split()
            current = self._files[-1]
        try:
            channel_id = current.channels.get(topic)
            if channel_id is None:
                channel_id = self._register_channel(record)
            self._mcap.add_message(channel_id, log_time_ns, data,
                                   log_time_ns if publish_time_ns is None else publish_time_ns,
                                   sequence & 0xFFFF_FFFF)
        except OSError as err:
            raise self._failure("writing a message", err) from err
        record.pending_count += 1
        current.pending_count += 1
        if current.first_log_ns is None:
            current.first_log_ns = log_time_ns
        if log_time_ns < current.start_ns:
            current.start_ns = log_time_ns
        if log_time_ns > current.end_ns:
            current.end_ns = log_time_ns
        self._pending_bytes += len(data) + 47  # message record + its index entry
        if self._clock() - self._last_sync >= self.flush_period_s:
            self.sync()

    def sync(self) -> int:
        """End the chunk in progress, flush and fsync; returns the number of messages kept.

        Raises:
            BagWriteError: the flush or fsync failed.
        """
        if self._error is not None:
            raise self._error
        if self._mcap is None:
            return self.kept_message_count
        try:
            self._flush_to_disk()
        except OSError as err:
            raise self._failure("flushing to disk", err) from err
        self._mark_kept()
        return self.kept_message_count

    def sync_if_due(self) -> bool:
        """sync() if the flush period has passed since the last one (for idle topics)."""
        if self._mcap is None or self._error is not None:
            return False
        if self._clock() - self._last_sync < self.flush_period_s:
            return False
        self.sync()
        return True

    # -- what was written ------------------------------------------------------------------
    @property
    def topics(self) -> dict[str, str]:
        """{topic name: type} of every registered topic."""
        return {name: t.msgtype for name, t in self._topics.items()}

    @property
    def kept_message_count(self) -> int:
        """Messages fsynced so far (they survive a crash)."""
        return sum(t.kept_count for t in self._topics.values())

    @property
    def message_count(self) -> int:
        """Messages accepted so far (kept or still in memory)."""
        return sum(t.kept_count + t.pending_count for t in self._topics.values())

    def message_counts(self) -> dict[str, int]:
        """{topic: messages accepted}."""
        return {name: t.kept_count + t.pending_count for name, t in self._topics.items()}

    @property
    def file_paths(self) -> list[Path]:
        """The storage files so far."""
        return [self.path / f.name for f in self._files]

    @property
    def error(self) -> BagWriteError | None:
        """The write error that stopped this writer, if any."""
        return self._error

    def metadata(self) -> dict:
        """The bag's information map (metadata.yaml's, bare) for what is kept so far."""
        topics = [TopicSummary(t.name, t.msgtype, t.kept_count, t.offered_qos, t.type_hash)
                  for t in self._topics.values()]
        return bag_metadata(topics, [f.summary() for f in self._files])

    # -- internals -------------------------------------------------------------------------
    def _open_file(self) -> None:
        name = f"{self.name}_{len(self._files)}.mcap"
        path = self.path / name
        try:
            self._stream = open(path, "xb")  # noqa: SIM115 - lives as long as the file
            if HAS_CHUNK_FLUSH:
                writer = McapWriter(self._stream, chunk_size=self.chunk_size_bytes,
                                    compression=_MCAP_COMPRESSION[self.compression],
                                    index_types=IndexType.ALL)
            else:  # pragma: no cover - mcap < 1.6
                writer = McapWriter(self._stream, use_chunking=False,
                                    compression=CompressionType.NONE)
            writer.start(profile=PROFILE, library=LIBRARY)
        except OSError as err:
            raise self._failure(f"creating {name}", err) from err
        self._mcap = writer
        self._files.append(_File(name, {}))
        self._schemas = {}
        for topic in self._topics.values():
            if topic.is_qos_fixed:  # a later file: the channel as in the first
                self._register_channel(topic)
        try:
            self._flush_to_disk()
        except OSError as err:
            raise self._failure(f"creating {name}", err) from err
        self._flushed_size = self._stream.tell()
        self._pending_bytes = 0
        self._last_sync = self._clock()

    def _register_channel(self, topic: _Topic) -> int:
        """Write the topic's schema (once per file) and channel into the current file."""
        assert self._mcap is not None
        try:
            schema_id = self._schemas.get(topic.msgtype)
            if schema_id is None:
                encoding = "ros2msg" if topic.definition else ""
                schema_id = self._mcap.register_schema(
                    topic.msgtype, encoding, topic.definition.encode("utf-8"))
                self._schemas[topic.msgtype] = schema_id
            metadata = {"offered_qos_profiles": dump_qos_string(topic.offered_qos),
                        "topic_type_hash": topic.type_hash}
            channel_id = self._mcap.register_channel(topic.name, "cdr", schema_id, metadata)
        except OSError as err:
            raise self._failure(f"registering {topic.name}", err) from err
        self._files[-1].channels[topic.name] = channel_id
        topic.is_qos_fixed = True
        return channel_id

    def _is_split_due(self, current: _File, log_time_ns: int) -> bool:
        if not (current.pending_count or current.kept_count):
            return False
        if self.max_bag_duration_ns and current.first_log_ns is not None and (
                log_time_ns - current.first_log_ns >= self.max_bag_duration_ns):
            return True
        if self.max_bag_size_bytes and (self._flushed_size + self._pending_bytes
                                        * self._size_ratio >= self.max_bag_size_bytes):
            # The estimate scales the uncompressed bytes in memory by the compression ratio
            # seen so far; end the chunk to measure the real size before deciding.
            self.sync()
            return self._flushed_size >= self.max_bag_size_bytes
        return False

    def _split(self) -> None:
        try:
            self._finish_file()
            self._write_metadata()
        except OSError as err:
            raise self._failure("splitting the bag", err) from err
        self._open_file()

    def _flush_to_disk(self) -> None:
        assert self._mcap is not None and self._stream is not None
        if HAS_CHUNK_FLUSH:
            self._mcap.flush()
        self._stream.flush()
        os.fsync(self._stream.fileno())
        size = self._stream.tell()
        if self._pending_bytes > 0:
            ratio = (size - self._flushed_size) / self._pending_bytes
            self._size_ratio = min(max(ratio, 0.01), 2.0)
        self._flushed_size = size
        self._pending_bytes = 0
        self._last_sync = self._clock()

    def _mark_kept(self) -> None:
        for topic in self._topics.values():
            topic.kept_count += topic.pending_count
            topic.pending_count = 0
        for file in self._files:
            file.kept_count += file.pending_count
            file.pending_count = 0

    def _finish_file(self) -> None:
        assert self._mcap is not None and self._stream is not None
        current = self._files[-1]
        for topic in self._topics.values():
            if topic.name not in current.channels:  # no message yet: listed all the same
                self._register_channel(topic)
        self._flush_to_disk()
        self._mark_kept()
        self._mcap.add_metadata(METADATA_RECORD_NAME, {
            METADATA_RECORD_KEY: serialized_metadata(self.metadata())})
        self._mcap.finish()
        self._stream.flush()
        os.fsync(self._stream.fileno())
        self._stream.close()
        self._mcap = None
        self._stream = None

    def _write_metadata(self) -> None:
        write_metadata(self.path, self.metadata())

    def _abandon_file(self) -> None:
        stream, self._stream, self._mcap = self._stream, None, None
        if stream is not None:
            try:
                stream.close()
            except OSError:
                pass  # the buffered tail cannot be written; the fsynced part is on disk

    def _failure(self, action: str, err: OSError) -> BagWriteError:
        file_name = self._files[-1].name if self._files else self.name
        message = (f"{self.path / file_name}: {action} failed: {err.strerror or err}; "
                   f"{self.kept_message_count} messages were fsynced and are kept "
                   f"(run 'epc-ros bag repair {self.path}' to index them)")
        error = BagWriteError(err.errno, message) if err.errno else BagWriteError(message)
        self._error = error
        return error
