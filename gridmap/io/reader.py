"""One reader for every ROS log: ROS 1 bags, rosbag2 folders, single MCAP / SQLite files.

:func:`open_log` opens a ROS 1 ``.bag``, a rosbag2 folder (sqlite3 or MCAP storage), a single
``.mcap`` or ``.db3`` file, an MCAP with ROS 1 message encoding (which rosbags refuses; read
here with the ``mcap`` package and decoded with rosbags' ROS 1 deserializer), or several of
these as one log. Messages come out decoded, merged in log-time order, streamed.

Definitions are resolved per topic, so one bad topic never stops the others: the log's own
definition is used when it parses and is complete, else the built-in definition of the type
(rosbags' store for the ROS version, gridmap's grid_map_msgs / foxglove_msgs, ``msg_paths``);
topics with neither are listed in :attr:`LogReader.unreadable` with the reason.
"""

from __future__ import annotations

import heapq
import logging
import mmap
import os
import re
import struct
from collections.abc import Callable, Iterable, Iterator, Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, NamedTuple

from rosbags.interfaces import MessageDefinitionFormat, QosDurability
from rosbags.typesys import Stores, get_types_from_idl, get_types_from_msg
from rosbags.typesys import get_typestore as _rosbags_typestore
from rosbags.typesys.base import Nodetype
from rosbags.typesys.store import Typestore

from gridmap.errors import GridMapError, LogReadError
from gridmap.io.typestore import get_typestore, time_to_ns

logger = logging.getLogger(__name__)

_ROSBAG1_MAGIC = b"#ROSBAG V2.0"
_MCAP_MAGIC = b"\x89MCAP"
_MCAP_END = b"\x89MCAP0\r\n"
_SQLITE_MAGIC = b"SQLite format 3\x00"
_ZSTD_MAGIC = b"\x28\xb5\x2f\xfd"
_LZ4_MAGIC = b"\x04\x22\x4d\x18"
_STORAGE_SUFFIXES = (".mcap", ".db3")
_SEP = "=" * 80 + "\n"
_SERVICE_SPLIT = re.compile(r"^---\s*$", re.MULTILINE)


@dataclass(frozen=True)
class TopicInfo:
    """What a log holds on one topic.

    Attributes:
        name: topic name.
        msgtype: ROS 2 style type name (``sensor_msgs/msg/PointCloud2``) for both ROS versions.
        count: number of messages (from the log's index / metadata).
        serialization_format: ``ros1`` or ``cdr`` (or what the log says, when unsupported).
        connections: number of connections (publishers / files) recorded on the topic.
        latched: ROS 1 latching or ROS 2 transient-local durability (e.g. ``/tf_static``).
        readable: whether its messages can be decoded.
    """

    name: str
    msgtype: str
    count: int
    serialization_format: str
    connections: int
    latched: bool
    readable: bool


@dataclass(frozen=True)
class LogFile:
    """One opened file or folder of a log."""

    path: Path
    storage: str  # "rosbag1", "sqlite3" or "mcap"
    ros_version: int
    compression: str | None
    message_count: int
    note: str | None = None  # e.g. what was recovered from a truncated file


class LogMessage(NamedTuple):
    """One decoded message: topic, type, log time [ns], header stamp [ns], message object.

    ``stamp`` is the message's ``header.stamp`` when it has a header, else the log time.
    """

    topic: str
    msgtype: str
    log_time: int
    stamp: int
    msg: Any


@dataclass(eq=False)
class _Channel:
    """A connection (rosbags) or channel (mcap) of one source."""

    topic: str
    msgtype: str
    serialization_format: str
    msgdef_format: str  # "msg", "idl" or "none"
    msgdef: str
    count: int
    latched: bool
    native: Any  # rosbags Connection or mcap channel id
    decoders: list[tuple[Typestore, str]] = field(default_factory=list)
    reason: str | None = None


class _Source:
    """One opened file or folder."""

    path: Path
    storage: str
    ros_version: int
    compression: str | None = None
    note: str | None = None
    channels: list[_Channel]
    start_time: int  # first message [ns]
    end_time: int  # last message [ns]
    message_count: int

    def raw(
        self, channels: list[_Channel], start: int | None, stop: int | None
    ) -> Iterator[tuple[int, _Channel, bytes]]:
        """Yield (log_time, channel, rawdata) in log-time order; ``stop`` exclusive."""
        raise NotImplementedError

    def close(self) -> None:
        """Release the file handles."""


class _RosbagsSource(_Source):
    """A ROS 1 bag (rosbags.rosbag1) or a rosbag2 folder / single file (rosbags.rosbag2)."""

    def __init__(self, path: Path, ros_version: int) -> None:
        self.path = path
        self.ros_version = ros_version
        if ros_version == 1:
            from rosbags.rosbag1 import Reader

            self.storage = "rosbag1"
        else:
            from rosbags.rosbag2 import Reader

        try:
            self.reader = Reader(path)
            self.reader.open()
        except GridMapError:
            raise
        except Exception as error:
            unindexed = _rosbag1_missing_index(path, error) if ros_version == 1 else None
            if unindexed:
                raise LogReadError(f"{path}: {unindexed}") from None
            raise LogReadError(f"{path}: {_describe_open_error(error, ros_version)}") from None
        if ros_version == 2:
            self.storage, self.compression = _rosbag2_storage(self.reader)
        else:
            self.compression = _rosbag1_compression(self.reader)
        self.channels = [self._channel(c) for c in self.reader.connections]
        count = int(self.reader.message_count)
        self.message_count = count
        self.start_time = int(self.reader.start_time) if count else 0
        self.end_time = max(int(self.reader.end_time) - 1, self.start_time) if count else 0

    def _channel(self, connection: Any) -> _Channel:
        ext = connection.ext
        if self.ros_version == 1:
            serialization = "ros1"
            latched = bool(getattr(ext, "latching", 0))
        else:
            serialization = ext.serialization_format
            latched = any(
                q.durability == QosDurability.TRANSIENT_LOCAL for q in ext.offered_qos_profiles
            )
        fmt = {
            MessageDefinitionFormat.MSG: "msg",
            MessageDefinitionFormat.IDL: "idl",
        }.get(connection.msgdef.format, "none")
        return _Channel(
            topic=connection.topic,
            msgtype=connection.msgtype,
            serialization_format=serialization,
            msgdef_format=fmt,
            msgdef=connection.msgdef.data or "",
            count=int(connection.msgcount),
            latched=latched,
            native=connection,
        )

    def raw(
        self, channels: list[_Channel], start: int | None, stop: int | None
    ) -> Iterator[tuple[int, _Channel, bytes]]:
        by_connection = {id(c.native): c for c in channels}
        storages = getattr(getattr(self.reader, "storage", None), "storages", None)
        if storages is not None:
            yield from self._raw_directory(storages, channels, start, stop)
            return
        connections = [c.native for c in channels]
        storage = getattr(self.reader, "storage", None)
        if self.ros_version == 2 and connections and storage is not None:
            stream = _storage_messages(storage, connections, start, stop)  # a single file
        else:
            stream = self.reader.messages(connections, start, stop)
        for connection, timestamp, data in stream:
            yield timestamp, by_connection[id(connection)], data

    def _raw_directory(
        self,
        storages: list[Any],
        channels: list[_Channel],
        start: int | None,
        stop: int | None,
    ) -> Iterator[tuple[int, _Channel, bytes]]:
        # rosbags' folder reader matches the storage's connections to metadata.yaml by QoS too,
        # and yields nothing when the two spell the same QoS differently (Foxy-era bags write
        # "infinite" deadlines in one and 0 in the other); match by topic and type only.
        by_key = {(c.topic, c.msgtype): c for c in channels}
        decompress: Callable[[bytes], bytes] | None = None
        if self.reader.compression_mode == "message":
            decompress = _zstd_decompress()
        streams = []
        for storage in storages:
            mapping = {
                sc.id: by_key[(sc.topic, sc.msgtype)]
                for sc in storage.connections
                if (sc.topic, sc.msgtype) in by_key
            }
            wanted = [sc for sc in storage.connections if sc.id in mapping]
            if wanted:
                streams.append(
                    (t, mapping[sc.id], d)
                    for sc, t, d in _storage_messages(storage, wanted, start, stop)
                )
        for timestamp, channel, data in heapq.merge(*streams, key=lambda item: item[0]):
            yield timestamp, channel, (decompress(data) if decompress else data)

    def close(self) -> None:
        try:
            self.reader.close()
        except Exception:  # closing a half-opened reader must not mask the real error
            logger.debug("closing %s failed", self.path, exc_info=True)


def _storage_messages(
    storage: Any, connections: list[Any], start: int | None, stop: int | None
) -> Iterator[tuple[Any, int, Any]]:
    """``storage.messages(connections, start, stop)``; for an indexed MCAP storage the same
    messages in the same order, but each one a memoryview into its chunk instead of two copies
    of it (rosbags copies every record out of the chunk and then out of the record), and only
    the chunks overlapping the current time in memory (rosbags keeps a generator and a heap
    entry for every chunk of the file), so memory does not grow with the log's length."""
    from rosbags.rosbag2 import storage_mcap

    chunks = getattr(storage, "chunks", None)
    if not isinstance(storage, storage_mcap.McapReader) or not chunks or storage.bio is None:
        yield from storage.messages(connections, start, stop)
        return
    channel_map = {connection.id: connection for connection in connections}
    wanted = sorted(
        (
            chunk
            for chunk in chunks
            if (start is None or start < chunk.message_end_time + 1)
            and (stop is None or chunk.message_start_time < stop)
            and any(chunk.channel_count.get(cid, 0) for cid in channel_map)
        ),
        key=lambda chunk: (chunk.message_start_time, chunk.chunk_start_offset),
    )
    # Large chunks are memory-mapped, not read into fresh bytes (a 640×480 cloud is 3.7 MB:
    # the copy was a tenth of a replay's time).
    # (log time, chunk offset, position in the chunk, connection, data): the order of rosbags'
    # merge (time, then file position of the chunk, then record order within the chunk).
    heap: list[tuple[int, int, int, Any, Any]] = []
    opened = 0
    while opened < len(wanted) or heap:
        # Open every chunk that may hold a message as early as the earliest one waiting.
        while opened < len(wanted) and (
            not heap or wanted[opened].message_start_time <= heap[0][0]
        ):
            chunk = wanted[opened]
            opened += 1
            chunk_start = chunk.message_start_time if start is None else start
            chunk_stop = chunk.message_end_time + 1 if stop is None else stop
            for message in _mcap_chunk_messages(
                chunk, channel_map, chunk_start, chunk_stop, storage.bio
            ):
                heapq.heappush(heap, message)
        if heap:
            timestamp, _, _, connection, data = heapq.heappop(heap)
            yield connection, timestamp, data


# chunks from this size on are memory-mapped rather than read (below, a read is as cheap)
_MAP_MIN_BYTES = 1 << 20


def _read_at(bio: Any, offset: int, size: int) -> Any:
    """``size`` bytes at ``offset`` of an open file: for a large record a read-only memory map
    of just that range (no copy; unmapped when the last view of it goes), else a read."""
    from rosbags.rosbag2 import storage_mcap as mcap

    try:
        fileno = bio.fileno() if size >= _MAP_MIN_BYTES else None
    except (AttributeError, OSError):  # not a real file
        fileno = None
    if fileno is not None:
        available = max(0, os.fstat(fileno).st_size - offset)
        if available < size:
            raise mcap.ReaderError(
                f"Truncated record at offset {offset}: expected {size} bytes, got {available}."
            )
        start = offset - offset % mmap.ALLOCATIONGRANULARITY
        try:
            mapped = mmap.mmap(fileno, offset + size - start, offset=start, access=mmap.ACCESS_READ)
        except (OSError, ValueError):  # not mappable (a pipe, some file systems): read it
            pass
        else:
            return memoryview(mapped)[offset - start :]
    bio.seek(offset)
    return mcap.read_exact(bio, size)


def _mcap_chunk_messages(
    chunk: Any, channel_map: dict[int, Any], start: int, stop: int, bio: Any
) -> list[tuple[int, int, int, Any, Any]]:
    """The wanted messages of one chunk as (log time, chunk offset, position, connection,
    memoryview of the data), sorted by log time (rosbags' ``storage_mcap.msgsrc`` without
    copying the records)."""
    from rosbags.rosbag2 import storage_mcap as mcap

    (crc,) = mcap.deserialize_uint32(_read_at(bio, chunk.chunk_start_offset + 9 + 24, 4))
    compressed = _read_at(
        bio, chunk.chunk_start_offset + 9 + 40 + len(chunk.compression), chunk.compressed_size
    )
    raw = memoryview(mcap.decompress(compressed, chunk.compression, chunk.uncompressed_size, crc))
    end = chunk.uncompressed_size
    messages: list[tuple[int, int, int, Any, Any]] = []
    position = 0
    while position < end:
        opcode = raw[position]
        (size,) = _UINT64.unpack_from(raw, position + 1)
        body = position + 9
        if body + size > end:
            raise mcap.ReaderError(
                f"Truncated record in the chunk at offset {chunk.chunk_start_offset}."
            )
        if opcode == 0x05:  # message: channel id, sequence, log time, publish time, data
            channel_id, _, log_time, _ = _MESSAGE_HEADER.unpack_from(raw, body)
            if start <= log_time < stop and channel_id in channel_map:
                messages.append(
                    (
                        log_time,
                        chunk.chunk_start_offset,
                        len(messages),
                        channel_map[channel_id],
                        raw[body + 22 : body + size],
                    )
                )
        position = body + size
    messages.sort(key=lambda message: message[0])
    return messages


_UINT64 = struct.Struct("<Q")
_MESSAGE_HEADER = struct.Struct("<HIQQ")


class _McapSource(_Source):
    """An MCAP file read with the ``mcap`` package (ROS 1 encoding, or non-ros2 profiles)."""

    storage = "mcap"

    def __init__(self, path: Path) -> None:
        from mcap.reader import make_reader

        self.path = path
        try:
            self.file = path.open("rb")
        except OSError as error:
            raise LogReadError(f"{path}: cannot open ({error.strerror})") from None
        try:
            self.reader = make_reader(self.file)
            summary = self.reader.get_summary()
        except Exception as error:
            self.file.close()
            raise LogReadError(
                f"{path}: MCAP file is truncated or corrupt ({_first_line(error)})"
            ) from None
        try:
            if summary is None:
                summary = self._scan()
            self._init_from_summary(summary)
        except GridMapError:
            self.file.close()
            raise
        except Exception as error:
            self.file.close()
            raise LogReadError(
                f"{path}: MCAP file is truncated or corrupt ({_first_line(error)})"
            ) from None

    def _scan(self) -> Any:
        """Build a summary by reading every record (MCAP files written without one)."""
        from mcap.records import Statistics
        from mcap.summary import Summary

        summary = Summary()
        counts: dict[int, int] = {}
        times: list[int] = []
        for schema, channel, message in self.reader.iter_messages(log_time_order=False):
            if schema is not None:
                summary.schemas[schema.id] = schema
            summary.channels[channel.id] = channel
            counts[channel.id] = counts.get(channel.id, 0) + 1
            times.append(message.log_time)
        summary.statistics = Statistics(
            message_count=len(times),
            schema_count=len(summary.schemas),
            channel_count=len(summary.channels),
            attachment_count=0,
            metadata_count=0,
            chunk_count=0,
            message_start_time=min(times, default=0),
            message_end_time=max(times, default=0),
            channel_message_counts=counts,
        )
        return summary

    def _init_from_summary(self, summary: Any) -> None:
        stats = summary.statistics
        counts = dict(stats.channel_message_counts) if stats else {}
        encodings = {ch.message_encoding for ch in summary.channels.values()}
        self.ros_version = 1 if "ros1" in encodings else 2
        self.channels = []
        for channel in summary.channels.values():
            schema = summary.schemas.get(channel.schema_id)
            schema_encoding = schema.encoding if schema is not None else ""
            fmt = {"ros1msg": "msg", "ros2msg": "msg", "ros2idl": "idl"}.get(
                schema_encoding, "none"
            )
            name = _normalize_msgtype(schema.name) if schema is not None else ""
            latched = channel.metadata.get("latching", "0") in ("1", "true")
            if "offered_qos_profiles" in channel.metadata:
                latched = "transient_local" in channel.metadata["offered_qos_profiles"]
            self.channels.append(
                _Channel(
                    topic=channel.topic,
                    msgtype=name,
                    serialization_format=channel.message_encoding,
                    msgdef_format=fmt,
                    msgdef=schema.data.decode("utf-8", "replace") if schema is not None else "",
                    count=int(counts.get(channel.id, 0)),
                    latched=latched,
                    native=channel.id,
                )
            )
        self.message_count = int(stats.message_count) if stats else 0
        self.start_time = int(stats.message_start_time) if stats and self.message_count else 0
        self.end_time = int(stats.message_end_time) if stats and self.message_count else 0
        self.compression = None

    def raw(
        self, channels: list[_Channel], start: int | None, stop: int | None
    ) -> Iterator[tuple[int, _Channel, bytes]]:
        by_id = {c.native: c for c in channels}
        iterator = self.reader.iter_messages(
            topics=sorted({c.topic for c in channels}),
            start_time=start,
            end_time=stop,
            log_time_order=True,
        )
        for _schema, channel, message in iterator:
            target = by_id.get(channel.id)
            if target is not None:
                yield message.log_time, target, message.data

    def close(self) -> None:
        self.file.close()


class _TruncatedMcapSource(_McapSource):
    """An MCAP file cut off before its footer (a recorder that crashed or was killed).

    Its summary section is missing, so the records are read from the start with mcap's
    StreamReader up to the cut: every complete chunk (and unchunked message) before it is kept,
    the incomplete last one is dropped. Messages are put in log-time order through a heap that
    holds only the messages within the file's largest lateness (how far a log time falls behind
    the latest one before it, measured when the file is opened; 0 for a file in order).
    """

    def __init__(self, path: Path) -> None:
        from mcap.records import Channel, Message, Schema, Statistics
        from mcap.summary import Summary

        self.path = path
        summary = Summary()
        counts: dict[int, int] = {}
        self.lateness = 0
        start = end = None
        total = 0
        self.cut = ""
        self.readable = 0
        for record in self._records():
            if isinstance(record, Schema):
                summary.schemas[record.id] = record
            elif isinstance(record, Channel):
                summary.channels[record.id] = record
            elif isinstance(record, Message):
                counts[record.channel_id] = counts.get(record.channel_id, 0) + 1
                time = record.log_time
                start = time if start is None else min(start, time)
                if end is not None and time < end:
                    self.lateness = max(self.lateness, end - time)
                end = time if end is None else max(end, time)
                total += 1
        size = path.stat().st_size
        if not total:
            raise LogReadError(
                f"{path}: MCAP file is truncated (ends at byte {size} without its footer) and "
                "holds no complete message or chunk"
            )
        summary.statistics = Statistics(
            message_count=total,
            schema_count=len(summary.schemas),
            channel_count=len(summary.channels),
            attachment_count=0,
            metadata_count=0,
            chunk_count=0,
            message_start_time=start or 0,
            message_end_time=end or 0,
            channel_message_counts=counts,
        )
        self._init_from_summary(summary)
        self.note = (
            f"truncated at byte {size}: read the {total} messages of bytes 0..{self.readable}"
        )
        logger.warning(
            "%s: MCAP file is truncated (ends at byte %d without its footer); reading the %d "
            "complete messages before the cut",
            path,
            size,
            total,
        )

    def _records(self) -> Iterator[Any]:
        from mcap.stream_reader import StreamReader

        try:
            stream = self.path.open("rb")
        except OSError as error:
            raise LogReadError(f"{self.path}: cannot open ({error.strerror})") from None
        with stream:
            try:
                for record in StreamReader(stream).records:
                    self.readable = stream.tell()
                    yield record
            except Exception as error:  # the cut (or garbage after it) ends the readable part
                self.cut = _first_line(error)

    def raw(
        self, channels: list[_Channel], start: int | None, stop: int | None
    ) -> Iterator[tuple[int, _Channel, bytes]]:
        from mcap.records import Message

        by_id = {c.native: c for c in channels}
        # every later message's time is at least (latest time so far - lateness): what lies
        # below that in the heap can go out in order
        heap: list[tuple[int, int, _Channel, bytes]] = []
        latest: int | None = None
        for order, record in enumerate(self._records()):
            if not isinstance(record, Message):
                continue
            time = record.log_time
            latest = time if latest is None else max(latest, time)
            floor = latest - self.lateness
            target = by_id.get(record.channel_id)
            if (
                target is not None
                and (start is None or time >= start)
                and (stop is None or time < stop)
            ):
                heapq.heappush(heap, (time, order, target, record.data))
            while heap and heap[0][0] < floor:
                ready = heapq.heappop(heap)
                yield ready[0], ready[2], ready[3]
            if stop is not None and floor >= stop:
                break  # nothing before stop can follow
        while heap:
            ready = heapq.heappop(heap)
            yield ready[0], ready[2], ready[3]

    def close(self) -> None:
        """Nothing stays open between reads."""


class LogReader:
    """An opened log (one or several files / folders). Use :func:`open_log` to create one.

    Attributes:
        paths: the paths opened.
        files: one :class:`LogFile` per opened file or folder.
        ros_version: 1 or 2.
        typestore: a rosbags Typestore of that ROS version with gridmap's types, ``msg_paths``
            and the log's own (compatible) definitions; use it to build messages for the log.
        unreadable: topic → reason, for topics whose messages cannot be decoded.
        skipped: number of messages skipped because they failed to decode.
    """

    def __init__(self, paths: Sequence[Path], msg_paths: Sequence[Path | str] = ()) -> None:
        if not paths:
            raise LogReadError("no log given")
        self.paths = _unique_paths(paths)
        self.skipped = 0
        self._sources: list[_Source] = []
        try:
            for path in self.paths:
                self._sources.extend(_open_sources(path))
            versions = {s.ros_version for s in self._sources}
            if len(versions) > 1:
                raise LogReadError(
                    f"{', '.join(map(str, self.paths))}: mixes ROS 1 and ROS 2 logs; "
                    "open them separately"
                )
            self.ros_version = versions.pop()
            self.typestore = get_typestore(self.ros_version, msg_paths)
            _Resolver(self.typestore, self.ros_version).resolve(
                [c for s in self._sources for c in s.channels]
            )
        except BaseException:
            self.close()
            raise
        self.files = [
            LogFile(s.path, s.storage, s.ros_version, s.compression, s.message_count, s.note)
            for s in self._sources
        ]
        self.topics = self._topic_infos()
        self.unreadable = {
            name: self._topic_reason(name)
            for name, info in self.topics.items()
            if not info.readable
        }

    # --- summary -------------------------------------------------------------------------
    def _topic_infos(self) -> dict[str, TopicInfo]:
        grouped: dict[str, list[_Channel]] = {}
        for source in self._sources:
            for channel in source.channels:
                grouped.setdefault(channel.topic, []).append(channel)
        infos = {}
        for name in sorted(grouped):
            channels = grouped[name]
            infos[name] = TopicInfo(
                name=name,
                msgtype=channels[0].msgtype,
                count=sum(c.count for c in channels),
                serialization_format=channels[0].serialization_format,
                connections=len(channels),
                latched=any(c.latched for c in channels),
                readable=any(c.decoders for c in channels),
            )
        return infos

    def _topic_reason(self, topic: str) -> str:
        reasons = [c.reason for s in self._sources for c in s.channels if c.topic == topic]
        return next((r for r in reasons if r), "cannot be decoded")

    @property
    def start_time(self) -> int:
        """Log time of the first message [ns] (0 for an empty log)."""
        times = [s.start_time for s in self._sources if s.message_count]
        return min(times, default=0)

    @property
    def end_time(self) -> int:
        """Log time of the last message [ns] (0 for an empty log)."""
        times = [s.end_time for s in self._sources if s.message_count]
        return max(times, default=0)

    @property
    def duration(self) -> int:
        """``end_time - start_time`` [ns]."""
        return self.end_time - self.start_time

    @property
    def message_count(self) -> int:
        """Number of messages in the log, all topics."""
        return sum(s.message_count for s in self._sources)

    @property
    def name(self) -> str:
        """The log's path(s) as one string, for messages."""
        return ", ".join(str(p) for p in self.paths)

    def topics_of_type(self, *msgtypes: str) -> list[str]:
        """Readable topics whose type is one of ``msgtypes`` (ROS 1 or ROS 2 spelling)."""
        wanted = {_normalize_msgtype(t) for t in msgtypes}
        return [n for n, i in self.topics.items() if i.msgtype in wanted and i.readable]

    # --- messages ------------------------------------------------------------------------
    def messages(
        self,
        topics: str | Iterable[str] | None = None,
        start: int | None = None,
        end: int | None = None,
        use_header_stamp: bool = False,
    ) -> Iterator[LogMessage]:
        """Decoded messages in log-time order, streamed.

        Args:
            topics: a topic or topics to read (default: every readable topic).
            start, end: time window [ns], both inclusive, on the log time, or on the header
                stamp when ``use_header_stamp`` (then the whole log is scanned, since stamps
                need not follow the log time).
            use_header_stamp: apply the window to :attr:`LogMessage.stamp`.

        Raises:
            LogReadError: a topic does not exist or cannot be decoded, or the log is corrupt.
        """
        channels = self._select(topics)
        stop = None if end is None else end + 1
        storage_start, storage_stop = (None, None) if use_header_stamp else (start, stop)
        streams = [
            source.raw([c for c in channels if c in source.channels], storage_start, storage_stop)
            for source in self._sources
            if any(c in source.channels for c in channels)
        ]
        if not streams:
            return
        merged = streams[0] if len(streams) == 1 else heapq.merge(*streams, key=lambda m: m[0])
        for log_time, channel, data in self._guard(merged):
            msg = self._decode(channel, data, log_time)
            if msg is None:
                continue
            stamp = _header_stamp(msg, log_time)
            if use_header_stamp and (
                (start is not None and stamp < start) or (end is not None and stamp > end)
            ):
                continue
            yield LogMessage(channel.topic, channel.msgtype, log_time, stamp, msg)

    def first_message(self, topic: str) -> LogMessage | None:
        """The first decodable message on ``topic``, or None when it has none."""
        stream = self.messages(topic)
        try:
            return next(stream, None)
        finally:
            stream.close()

    def _select(self, topics: str | Iterable[str] | None) -> list[_Channel]:
        every = [c for s in self._sources for c in s.channels]
        if topics is None:
            return [c for c in every if c.decoders]
        names = [topics] if isinstance(topics, str) else list(topics)
        for name in names:
            if name not in self.topics:
                known = ", ".join(self.topics) or "none"
                raise LogReadError(f"{self.name}: no topic {name} in the log (topics: {known})")
            if name in self.unreadable:
                raise LogReadError(
                    f"{self.name}: topic {name} cannot be read: {self.unreadable[name]}"
                )
        wanted = set(names)
        return [c for c in every if c.topic in wanted and c.decoders]

    def _guard(self, stream: Iterator[tuple[int, _Channel, bytes]]) -> Iterator[Any]:
        """Turn storage errors in the middle of a log into one-line LogReadErrors."""
        try:
            yield from stream
        except GridMapError:
            raise
        except Exception as error:
            raise LogReadError(
                f"{self.name}: log is truncated or corrupt ({_first_line(error)})"
            ) from None

    def _decode(self, channel: _Channel, data: bytes, log_time: int) -> Any:
        errors = []
        for position, (store, kind) in enumerate(channel.decoders):
            try:
                if kind == "ros1":
                    msg = store.deserialize_ros1(data, channel.msgtype)
                else:
                    # rosbags slices off the 4-byte CDR header: on a memoryview that costs no
                    # copy of the payload (e.g. 3.7 MB per 640×480 PointCloud2)
                    msg = store.deserialize_cdr(memoryview(data), channel.msgtype)
            except Exception as error:  # a corrupt message: try the next definition, then skip
                errors.append(_first_line(error))
                continue
            if position:
                # the fallback definition works where the log's own did not: keep using it
                channel.decoders.insert(0, channel.decoders.pop(position))
            return msg
        self.skipped += 1
        logger.warning(
            "%s: skipped a message on %s at %d ns: %s",
            self.name,
            channel.topic,
            log_time,
            "; ".join(errors),
        )
        return None

    # --- context manager ----------------------------------------------------------------
    def close(self) -> None:
        """Close every file of the log."""
        for source in self._sources:
            source.close()
        self._sources = []

    def __enter__(self) -> LogReader:
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()


def open_log(
    paths: str | Path | Sequence[str | Path], msg_paths: Sequence[Path | str] = ()
) -> LogReader:
    """Open one log (or several files / folders as one log); use as a context manager.

    Args:
        paths: a ROS 1 ``.bag``, a rosbag2 folder (sqlite3 or MCAP), a single ``.mcap`` or
            ``.db3`` file (also MCAP with ROS 1 encoding), or a sequence of these.
        msg_paths: extra ``.msg`` / ``.idl`` files or folders (see ``get_typestore``).

    Raises:
        LogReadError: a path is missing, is not a log, is truncated, or the paths mix ROS 1 and
            ROS 2. The message is one line naming the file.
    """
    if isinstance(paths, (str, Path)):
        paths = [paths]
    return LogReader([Path(p) for p in paths], msg_paths)


# --- opening -------------------------------------------------------------------------------
def _unique_paths(paths: Sequence[Path]) -> list[Path]:
    """``paths`` without repeats: a path given twice, or a file inside a folder also given
    (``logs/*`` next to ``logs/bag``), would double every message. Raises LogReadError when a
    folder comes after a file inside it (which one was meant is unclear)."""
    kept: list[tuple[Path, Path]] = []
    for path in paths:
        resolved = path.resolve()
        if any(r == resolved for _, r in kept):
            logger.warning("%s is given twice; read once", path)
            continue
        earlier = next((given for given, r in kept if r in resolved.parents), None)
        if earlier is not None:
            logger.warning("%s is already read as part of %s; ignored", path, earlier)
            continue
        inside = next((given for given, r in kept if resolved in r.parents), None)
        if inside is not None:
            raise LogReadError(
                f"{path}: holds {inside}, given before it; give the folder or its files, not both"
            )
        kept.append((path, resolved))
    return [given for given, _ in kept]


def _open_all(files: Sequence[Path]) -> list[_Source]:
    """Open every storage file; on a failure close the ones already open and re-raise."""
    sources: list[_Source] = []
    try:
        for file in files:
            sources.extend(_open_sources(file))
    except BaseException:
        for source in sources:
            source.close()
        raise
    return sources


def _open_sources(path: Path) -> list[_Source]:
    if not path.exists():
        raise LogReadError(f"{path}: no such file or folder")
    if path.is_dir():
        files = sorted(p for p in path.iterdir() if p.suffix in _STORAGE_SUFFIXES)
        cut = [p for p in files if p.suffix == ".mcap" and not _mcap_complete(p)]
        if (path / "metadata.yaml").is_file() and not cut:
            try:
                return [_RosbagsSource(path, 2)]
            except LogReadError as error:
                if not files:
                    raise
                # e.g. a metadata.yaml rosbags rejects, or one naming files that are gone:
                # the storage files themselves still hold the messages
                reason = str(error).removeprefix(f"{path}: ")
                reason = reason.removeprefix("cannot read ROS 2 bag: ").rstrip(".")
                try:
                    sources = _open_all(files)
                except LogReadError:
                    raise error from None  # the storage is broken too: the first reason stands
                logger.warning(
                    "%s: metadata.yaml not used (%s); reading its storage files", path, reason
                )
                for source in sources:
                    note = f"metadata.yaml not used: {reason}"
                    source.note = f"{source.note}; {note}" if source.note else note
                return sources
        if cut:
            logger.warning("%s: %s truncated; reading its storage files", path, cut[0].name)
        if not files:
            raise LogReadError(f"{path}: not a ROS 2 bag folder (no metadata.yaml, no .mcap/.db3)")
        logger.info("%s has no metadata.yaml; reading its %d storage files", path, len(files))
        return _open_all(files)
    try:
        with path.open("rb") as stream:
            head = stream.read(16)
    except OSError as error:
        raise LogReadError(f"{path}: cannot open ({error.strerror})") from None
    if not head:
        raise LogReadError(f"{path}: empty file")
    for magic, kind in ((_ROSBAG1_MAGIC, "ROS 1 bag"), (_MCAP_MAGIC + b"0\r\n", "MCAP file")):
        if 4 <= len(head) < len(magic) and magic.startswith(head):
            raise LogReadError(f"{path}: {kind} truncated after {len(head)} bytes")
    if head.startswith(_ROSBAG1_MAGIC):
        return [_RosbagsSource(path, 1)]
    if head.startswith(_MCAP_MAGIC):
        if not _mcap_complete(path):
            return [_TruncatedMcapSource(path)]
        if path.suffix == ".mcap" and _mcap_profile(path) == "ros2":
            return [_RosbagsSource(path, 2)]
        return [_McapSource(path)]
    if head.startswith(_SQLITE_MAGIC):
        if path.suffix != ".db3":
            raise LogReadError(f"{path}: an SQLite file; rosbag2 SQLite storage must end in .db3")
        return [_RosbagsSource(path, 2)]
    if head.startswith((_ZSTD_MAGIC, _LZ4_MAGIC)):
        raise LogReadError(
            f"{path}: a compressed file; open the bag folder with its metadata.yaml instead"
        )
    raise LogReadError(f"{path}: not a ROS log (not a ROS 1 bag, MCAP or rosbag2 SQLite file)")


def _mcap_complete(path: Path) -> bool:
    """Whether an MCAP file ends with the closing magic (a recording cut off does not)."""
    try:
        size = path.stat().st_size
        with path.open("rb") as stream:
            stream.seek(max(size - len(_MCAP_END), 0))
            return size > 2 * len(_MCAP_END) and stream.read() == _MCAP_END
    except OSError:
        return True  # let the regular reader report it


def _mcap_profile(path: Path) -> str:
    from mcap.reader import make_reader

    try:
        with path.open("rb") as stream:
            return make_reader(stream).get_header().profile
    except Exception as error:
        raise LogReadError(
            f"{path}: MCAP file is truncated or corrupt ({_first_line(error)})"
        ) from None


def _rosbag1_missing_index(path: Path, error: Exception) -> str | None:
    """Why a ROS 1 bag has no usable index (cut off, or never closed), or None if it has one.

    The bag header record near the start holds ``index_pos``, the offset of the index records
    written when the recording is closed; 0 or an offset at/after the end means they are missing.
    """
    try:
        with path.open("rb") as stream:
            head = stream.read(4096)
        size = path.stat().st_size
    except OSError:
        return None
    where = head.find(b"index_pos=")
    if where < 0 or where + 18 > len(head):
        return None
    index_pos = int.from_bytes(head[where + 10 : where + 18], "little")
    hint = "`rosbag reindex` can rebuild the index"
    if index_pos == 0:
        return f"ROS 1 bag without index (the recording was not closed); {hint}"
    if index_pos >= size:
        return (
            f"ROS 1 bag is truncated: the file ends at byte {size}, before its index "
            f"(at byte {index_pos}); {hint}"
        )
    if "index" in str(error).lower() or "header could not be read" in str(error).lower():
        return (
            f"ROS 1 bag is truncated or corrupt: its index (bytes {index_pos}..{size}) "
            f"cannot be read; {hint}"
        )
    return None


def _describe_open_error(error: Exception, ros_version: int) -> str:
    text = _first_line(error)
    kind = "ROS 1 bag" if ros_version == 1 else "ROS 2 bag"
    missing_key = re.search(r"metadata key is missing KeyError\('([^']+)'\)", text)
    if missing_key:  # rosbags' wording for a metadata.yaml without a required entry
        return f"cannot read {kind}: metadata.yaml has no '{missing_key[1]}' entry"
    lowered = text.lower()
    words = ("index", "unpack", "header", "truncat", "eof", "seek", "magic", "malformed", "damaged")
    if any(word in lowered for word in words):
        return f"cannot read {kind}: truncated or corrupt ({text})"
    return f"cannot read {kind}: {text}"


def _rosbag2_storage(reader: Any) -> tuple[str, str | None]:
    storage = getattr(reader, "storage", None)
    inner = getattr(storage, "storages", None) or [storage]
    name = type(inner[0]).__name__.lower() if inner and inner[0] is not None else ""
    kind = "mcap" if "mcap" in name else "sqlite3" if "sqlite" in name else name
    compression = None
    if reader.compression_mode:
        compression = f"{reader.compression_format} ({reader.compression_mode})"
    return kind, compression


def _rosbag1_compression(reader: Any) -> str | None:
    try:
        from rosbags.rosbag1.reader import decompressors
    except ImportError:  # pragma: no cover - rosbags internals moved
        return None
    names = {id(function): name for name, function in decompressors.items()}
    chunks = getattr(reader, "chunks", None) or {}
    kinds = {names.get(id(chunk.decompressor), "") for chunk in chunks.values()}
    kinds -= {"", "none"}
    return ", ".join(sorted(kinds)) or None


def _zstd_decompress() -> Callable[[bytes], bytes]:
    try:
        from compression import zstd  # type: ignore[import-not-found]
    except ImportError:
        from backports import zstd  # type: ignore[import-not-found,no-redef]
    return zstd.decompress


# --- definitions ---------------------------------------------------------------------------
class _Resolver:
    """Choose, per channel, the type store(s) that decode its messages."""

    def __init__(self, store: Typestore, ros_version: int) -> None:
        self.store = store
        self.kind = "ros1" if ros_version == 1 else "cdr"
        self.cache: dict[tuple[str, str, str], tuple[list[Typestore], str | None]] = {}

    def resolve(self, channels: list[_Channel]) -> None:
        for channel in channels:
            if channel.serialization_format != self.kind:
                channel.reason = (
                    f"serialization format {channel.serialization_format!r} is not supported"
                )
                continue
            if not channel.msgtype:
                channel.reason = "no message type recorded"
                continue
            key = (channel.msgtype, channel.msgdef_format, channel.msgdef)
            if key not in self.cache:
                self.cache[key] = self._stores_for(channel)
            stores, reason = self.cache[key]
            channel.decoders = [(s, self.kind) for s in stores]
            channel.reason = reason

    def _stores_for(self, channel: _Channel) -> tuple[list[Typestore], str | None]:
        msgtype = channel.msgtype
        known = msgtype in self.store.fielddefs
        builtin = [self.store] if known else []
        if channel.msgdef_format == "none" or not channel.msgdef.strip():
            if known:
                return builtin, None
            return [], "the log has no definition of this type and it is unknown (--msg-path)"
        try:
            if _SERVICE_SPLIT.search(channel.msgdef):
                types = _service_event_types(channel)
            else:
                types = _parse_definition(channel)
        except _UnsupportedError as error:
            return self._fallback(builtin, str(error))
        except Exception as error:
            return self._fallback(
                builtin, f"its definition cannot be parsed ({_first_line(error)})"
            )
        if msgtype not in types:
            return self._fallback(builtin, "its definition does not define the type")
        missing = sorted(_referenced(types) - types.keys() - self.store.fielddefs.keys())
        if missing:
            return self._fallback(
                builtin, f"its definition is incomplete (no {', '.join(missing)})"
            )
        try:
            self.store.register(types)
        except Exception:
            # the log's definition differs from the built-in one: decode with the log's own,
            # fall back to the built-in one if that fails
            try:
                private = _rosbags_typestore(Stores.EMPTY)
                deps = _closure(self.store.fielddefs, _referenced(types) - types.keys())
                private.register({**deps, **types})
            except Exception as error:
                return self._fallback(builtin, f"its definition is invalid ({_first_line(error)})")
            return [private, *builtin], None
        return [self.store], None

    @staticmethod
    def _fallback(builtin: list[Typestore], reason: str) -> tuple[list[Typestore], str | None]:
        if builtin:
            logger.debug("%s; using the built-in definition", reason)
            return builtin, None
        return [], reason


class _UnsupportedError(Exception):
    """A definition gridmap knows it cannot decode (the message says why)."""


def _service_event_types(channel: _Channel) -> dict[str, Any]:
    """Types of a ROS 2 service event (``pkg/srv/Name_Event``) from a ``.srv``-style definition.

    rosbag2 records service events with the service's ``request --- response`` text as the
    definition; the event message is ``service_msgs/ServiceEventInfo info``,
    ``Name_Request[<=1] request`` and ``Name_Response[<=1] response``.
    """
    if channel.msgdef_format != "msg" or not channel.msgtype.endswith("_Event"):
        raise _UnsupportedError("a service type; only service event topics can be decoded")
    base = channel.msgtype[: -len("_Event")]
    main, separator, dependencies = channel.msgdef.partition("=" * 80 + "\n")
    parts = _SERVICE_SPLIT.split(main)
    if len(parts) != 2:
        raise _UnsupportedError("a service event type with a malformed request/response definition")
    tail = separator + dependencies
    types: dict[str, Any] = {}
    package, _, name = base.partition("/srv/")
    for suffix, text in (("_Request", parts[0]), ("_Response", parts[1])):
        # rosbags only parses msg names; parse as pkg/msg/... and file the type under srv/
        temporary = f"{package}/msg/{name}{suffix}"
        parsed = get_types_from_msg(text.strip("\n") + "\n" + tail, temporary)
        types[base + suffix] = parsed.pop(temporary)
        types.update(parsed)
    name, sequence = Nodetype.NAME, Nodetype.SEQUENCE
    types[channel.msgtype] = (
        [],
        [
            ("info", (name, "service_msgs/msg/ServiceEventInfo")),
            ("request", (sequence, ((name, base + "_Request"), 1))),
            ("response", (sequence, ((name, base + "_Response"), 1))),
        ],
    )
    return types


def _parse_definition(channel: _Channel) -> dict[str, Any]:
    text = channel.msgdef
    if channel.msgdef_format == "idl":
        types: dict[str, Any] = {}
        if text.startswith(f"{_SEP}IDL: "):
            for part in text.split(_SEP)[1:]:
                _header, idl = part.split("\n", 1)
                types.update(get_types_from_idl(idl))
        else:
            types.update(get_types_from_idl(text))
        return types
    return dict(get_types_from_msg(text, channel.msgtype))


def _referenced(types: dict[str, Any]) -> set[str]:
    """Every type name the fields of ``types`` refer to."""
    names: set[str] = set()
    for _consts, fields in types.values():
        for _name, desc in fields:
            names.update(_names_in(desc))
    return names


def _names_in(desc: Any) -> set[str]:
    nodetype, rest = desc
    value = getattr(nodetype, "value", nodetype)
    if value == 2:  # NAME
        return {rest}
    if value in (3, 4):  # ARRAY, SEQUENCE: (inner, size)
        return _names_in(rest[0])
    return set()


def _closure(fielddefs: dict[str, Any], names: set[str]) -> dict[str, Any]:
    out: dict[str, Any] = {}
    todo = list(names)
    while todo:
        name = todo.pop()
        if name in out or name not in fielddefs:
            continue
        out[name] = fielddefs[name]
        todo.extend(_referenced({name: fielddefs[name]}))
    return out


# --- helpers -------------------------------------------------------------------------------
def _normalize_msgtype(name: str) -> str:
    """``pkg/Name`` (ROS 1 / MCAP schema) → ``pkg/msg/Name``."""
    parts = name.split("/")
    if len(parts) == 2:
        return f"{parts[0]}/msg/{parts[1]}"
    return name


def _header_stamp(msg: Any, default: int) -> int:
    header = getattr(msg, "header", None)
    if header is None:  # ROS 1 grid_map_msgs/GridMap keeps its header in info
        header = getattr(getattr(msg, "info", None), "header", None)
    stamp = getattr(header, "stamp", None)
    if stamp is None:
        return default
    try:
        return time_to_ns(stamp)
    except (AttributeError, TypeError, ValueError):
        return default


def _first_line(error: BaseException) -> str:
    text = str(error).strip()
    if not text and error.args:
        text = " ".join(str(a) for a in error.args)
    return text.splitlines()[0] if text else type(error).__name__
