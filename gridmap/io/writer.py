"""Writing ROS 1 and ROS 2 bags (through rosbags) and other outputs, atomically.

Every output is first written under a temporary name in a hidden folder beside the target and
renamed into place only when it is complete, so a crash, an error or a full disk never leaves a
half-written file where the user expects a good one. Existing outputs are refused unless
``overwrite`` is given.

A ROS 2 target is a bag folder (``metadata.yaml`` plus one ``.mcap`` or ``.db3`` file), except
when the path ends in ``.mcap`` or ``.db3``: then it is that single storage file, which ROS 2
tools and rosbags open directly.
"""

from __future__ import annotations

import contextlib
import logging
import os
import shutil
import tempfile
from collections.abc import Iterator, Sequence
from dataclasses import dataclass
from pathlib import Path
from types import TracebackType
from typing import Any, Literal

from rosbags.interfaces import (
    Qos,
    QosDurability,
    QosHistory,
    QosLiveliness,
    QosReliability,
    QosTime,
)
from rosbags.rosbag1 import Writer as Rosbag1Writer
from rosbags.rosbag1 import WriterError as Rosbag1WriterError
from rosbags.rosbag2 import StoragePlugin
from rosbags.rosbag2 import Writer as Rosbag2Writer
from rosbags.rosbag2 import WriterError as Rosbag2WriterError
from rosbags.typesys.store import Typestore

from gridmap.errors import OutputError

logger = logging.getLogger(__name__)

#: Storage identifiers accepted for ROS 2 bags.
STORAGES: dict[str, StoragePlugin] = {"mcap": StoragePlugin.MCAP, "sqlite3": StoragePlugin.SQLITE3}
_SINGLE_FILE_SUFFIXES = {".mcap": "mcap", ".db3": "sqlite3"}

# rclcpp's "infinite" duration as rosbag2 writes it into metadata.yaml.
_INFINITE = QosTime(sec=9223372036, nsec=854775807)


def recorder_qos(*, latched: bool = False) -> Qos:
    """The QoS profile ``ros2 bag record`` stores for a reliable (optionally latched) topic.

    Latched topics are offered with transient-local durability, so a replaying ``ros2 bag
    play`` re-publishes them to late subscribers as ROS 1 latching did.
    """
    return Qos(
        history=QosHistory.KEEP_LAST,
        depth=1 if latched else 10,
        reliability=QosReliability.RELIABLE,
        durability=QosDurability.TRANSIENT_LOCAL if latched else QosDurability.VOLATILE,
        deadline=_INFINITE,
        lifespan=_INFINITE,
        liveliness=QosLiveliness.AUTOMATIC,
        liveliness_lease_duration=_INFINITE,
        avoid_ros_namespace_conventions=False,
    )


def ros_version_for_path(path: Path | str) -> int:
    """ROS version implied by an output path: ``.bag`` → 1, anything else → 2."""
    return 1 if Path(path).suffix == ".bag" else 2


def check_output(
    path: Path | str,
    overwrite: bool,
    *,
    inputs: Sequence[Path | str] = (),
    option: str = "the output",
    replaces_folder: bool = True,
) -> Path:
    """Return ``path`` as a Path, raising OutputError when it exists and ``overwrite`` is off.

    An output that is one of ``inputs`` is refused even with ``overwrite`` (a mistyped name must
    not replace the log being read), and so is a folder around one unless the output only adds
    files to an existing folder (``replaces_folder=False``).
    """
    target = Path(path)
    resolved = target.resolve()
    for given in inputs:
        source = Path(given).resolve()
        if resolved == source or (replaces_folder and resolved in source.parents):
            raise OutputError(
                f"{target}: {option} would replace the input {given}; choose another name"
            )
    if (target.exists() or target.is_symlink()) and not overwrite:
        raise OutputError(f"{target} exists; pass --overwrite to replace it")
    return target


def folder_problem(path: Path, error: OSError) -> str:
    """Why a folder for ``path`` could not be made: a parent that is a file, else the OS error."""
    blocker = next((p for p in path.parents if p.exists() and not p.is_dir()), None)
    return f"{blocker} is not a folder" if blocker else error.strerror or str(error)


def _remove(path: Path) -> None:
    """Delete a file, link or folder tree if it is there."""
    if path.is_dir() and not path.is_symlink():
        shutil.rmtree(path, ignore_errors=True)
    elif path.exists() or path.is_symlink():
        with contextlib.suppress(FileNotFoundError):
            path.unlink()


def _commit(tmp: Path, target: Path, overwrite: bool) -> None:
    """Move the finished ``tmp`` to ``target`` (replacing it when ``overwrite``)."""
    if not tmp.exists():
        raise OutputError(f"{target}: nothing was written")
    exists = target.exists() or target.is_symlink()
    if exists and not overwrite:
        raise OutputError(f"{target} exists; pass --overwrite to replace it")
    try:
        if exists and (target.is_dir() or tmp.is_dir()):
            # A folder cannot be replaced by one rename: move the old one aside first, so the
            # target never holds a mixture of old and new files.
            trash = target.with_name(f".{target.name}.old-{os.getpid()}")
            _remove(trash)
            target.rename(trash)
            tmp.rename(target)
            _remove(trash)
        else:
            tmp.replace(target)
    except OSError as error:
        raise OutputError(
            f"{target}: cannot move the finished output into place ({error})"
        ) from None


def _temporary_folder(target: Path) -> Path:
    """A new hidden folder beside ``target`` (its parents created) for the partial output."""
    parent = target.parent if str(target.parent) else Path()
    try:
        parent.mkdir(parents=True, exist_ok=True)
        return Path(tempfile.mkdtemp(prefix=f".{target.name}.", suffix=".partial", dir=parent))
    except OSError as error:
        reason = folder_problem(target, error)
        raise OutputError(f"{target}: cannot write here ({reason})") from None


@contextlib.contextmanager
def atomic_output(path: Path | str, overwrite: bool = False) -> Iterator[Path]:
    """Context manager yielding a temporary path to write ``path``'s content to.

    The temporary path lies in a hidden folder beside ``path`` (same file system, so the final
    rename is atomic). When the block finishes, the result is renamed to ``path``; when the block
    raises (including KeyboardInterrupt), the temporary output is removed and ``path`` is left
    untouched.

    Raises:
        OutputError: ``path`` exists and ``overwrite`` is false, or it cannot be written.
    """
    target = check_output(path, overwrite)
    folder = _temporary_folder(target)
    tmp = folder / target.name
    try:
        yield tmp
        _commit(tmp, target, overwrite)
    finally:
        shutil.rmtree(folder, ignore_errors=True)


@dataclass
class _Topic:
    msgtype: str
    connection: Any
    count: int = 0


class BagWriter:
    """Write messages to a ROS 1 ``.bag`` or a ROS 2 bag (MCAP or sqlite3), atomically.

    Use as a context manager::

        with BagWriter("out.bag", typestore=store) as bag:
            bag.add_topic("/elevation_map", "grid_map_msgs/msg/GridMap", latched=True)
            bag.write("/elevation_map", stamp_ns, message)

    Args:
        path: the output; ``.bag`` → ROS 1, otherwise ROS 2 (a bag folder, or a single storage
            file when the name ends in ``.mcap`` / ``.db3``).
        ros_version: 1 or 2; default from the suffix of ``path``.
        storage: ROS 2 storage plugin, ``"mcap"`` or ``"sqlite3"`` (ignored for ROS 1; a
            ``.mcap`` / ``.db3`` suffix decides it).
        overwrite: replace an existing output.
        typestore: the store whose message classes are written; default
            ``gridmap.io.typestore.get_typestore(ros_version)``.
        finalize_on_interrupt: when the block is left by KeyboardInterrupt, close the bag
            properly and move it into place (a complete bag with the messages written so far),
            instead of discarding it. Other exceptions always discard the output.

    Raises:
        OutputError: the output exists without ``overwrite``, or cannot be written.
        ValueError: unknown storage or ROS version, or a ROS version contradicting ``path``.
    """

    def __init__(
        self,
        path: Path | str,
        *,
        ros_version: int | None = None,
        storage: Literal["mcap", "sqlite3"] | str = "mcap",
        overwrite: bool = False,
        typestore: Typestore | None = None,
        finalize_on_interrupt: bool = True,
    ) -> None:
        self.path = Path(path)
        implied = ros_version_for_path(self.path)
        if ros_version is None:
            ros_version = implied
        if ros_version not in (1, 2):
            raise ValueError(f"ros_version must be 1 or 2, not {ros_version!r}")
        if ros_version != implied:
            want = "a .bag name" if ros_version == 1 else "a name not ending in .bag"
            raise ValueError(f"{self.path}: a ROS {ros_version} bag needs {want}")
        self.single_file_storage = _SINGLE_FILE_SUFFIXES.get(self.path.suffix)
        if self.single_file_storage is not None and ros_version == 2:
            storage = self.single_file_storage
        if storage not in STORAGES:
            raise ValueError(f"unknown storage {storage!r}; choose mcap or sqlite3")
        self.ros_version = ros_version
        self.storage = storage
        self.overwrite = overwrite
        self.finalize_on_interrupt = finalize_on_interrupt
        if typestore is None:
            from gridmap.io.typestore import get_typestore

            typestore = get_typestore(ros_version)
        header_fields = [name for name, _ in typestore.fielddefs["std_msgs/msg/Header"][1]]
        if ("seq" in header_fields) != (ros_version == 1):
            raise ValueError(
                f"{self.path}: the typestore holds ROS {3 - ros_version} types, "
                f"the bag is ROS {ros_version}"
            )
        self.typestore = typestore
        self._topics: dict[str, _Topic] = {}
        self._writer: Rosbag1Writer | Rosbag2Writer | None = None
        self._folder: Path | None = None
        self._tmp: Path | None = None
        self._closed = False
        self.start_ns: int | None = None
        self.end_ns: int | None = None

    # -- lifecycle ------------------------------------------------------------------------

    def open(self) -> BagWriter:
        """Create the temporary output and open the rosbags writer (done by ``with``)."""
        if self._writer is not None or self._closed:
            raise RuntimeError(f"{self.path}: BagWriter can be opened only once")
        check_output(self.path, self.overwrite)
        self._folder = _temporary_folder(self.path)
        if self.ros_version == 1:
            self._tmp = self._folder / self.path.name
            writer: Rosbag1Writer | Rosbag2Writer = Rosbag1Writer(self._tmp)
        else:
            name = self.path.stem if self.single_file_storage else self.path.name
            self._tmp = self._folder / name
            writer = Rosbag2Writer(
                self._tmp,
                version=Rosbag2Writer.VERSION_LATEST,
                storage_plugin=STORAGES[self.storage],
            )
        try:
            writer.open()
        except (OSError, Rosbag1WriterError, Rosbag2WriterError) as error:
            self._discard()
            raise OutputError(f"{self.path}: cannot create the bag ({error})") from None
        self._writer = writer
        return self

    def close(self) -> None:
        """Finish the bag (index, metadata) and move it into place."""
        if self._writer is None:
            return
        writer, self._writer = self._writer, None
        try:
            writer.close()
            produced = self._produced_path()
            _commit(produced, self.path, self.overwrite)
        except (OSError, Rosbag1WriterError, Rosbag2WriterError) as error:
            raise OutputError(f"{self.path}: cannot finish the bag ({error})") from None
        finally:
            self._closed = True
            self._discard()
        logger.info(
            "wrote %s (%d messages)", self.path, sum(t.count for t in self._topics.values())
        )

    def abort(self) -> None:
        """Drop everything written so far; the target is left untouched."""
        writer, self._writer = self._writer, None
        if writer is not None:
            with contextlib.suppress(Exception):
                writer.abort()
        self._closed = True
        self._discard()

    def __enter__(self) -> BagWriter:
        return self.open()

    def __exit__(
        self,
        exc_type: type[BaseException] | None,
        exc: BaseException | None,
        traceback: TracebackType | None,
    ) -> None:
        if exc_type is None or (
            self.finalize_on_interrupt and issubclass(exc_type, KeyboardInterrupt)
        ):
            self.close()
        else:
            self.abort()

    def _produced_path(self) -> Path:
        assert self._tmp is not None
        if self.ros_version == 2 and self.single_file_storage:
            suffix = ".mcap" if self.storage == "mcap" else ".db3"
            return self._tmp / f"{self._tmp.name}{suffix}"
        return self._tmp

    def _discard(self) -> None:
        if self._folder is not None:
            shutil.rmtree(self._folder, ignore_errors=True)
            self._folder = None

    # -- writing --------------------------------------------------------------------------

    @property
    def topics(self) -> dict[str, str]:
        """Topic → message type of the topics added so far."""
        return {name: topic.msgtype for name, topic in self._topics.items()}

    @property
    def counts(self) -> dict[str, int]:
        """Topic → number of messages written so far."""
        return {name: topic.count for name, topic in self._topics.items()}

    def add_topic(self, topic: str, msgtype: str, latched: bool = False) -> None:
        """Declare ``topic`` with ``msgtype`` (e.g. ``grid_map_msgs/msg/GridMap``).

        Declaring the same topic again with the same type is a no-op.

        Raises:
            ValueError: the topic exists with another type, or the type is unknown to the
                writer's typestore.
        """
        if self._writer is None:
            raise RuntimeError(f"{self.path}: BagWriter is not open (use it in a with-block)")
        known = self._topics.get(topic)
        if known is not None:
            if known.msgtype != msgtype:
                raise ValueError(f"topic {topic} already holds {known.msgtype}, not {msgtype}")
            return
        if msgtype not in self.typestore.fielddefs:
            raise ValueError(f"message type {msgtype} is not in the typestore")
        if isinstance(self._writer, Rosbag1Writer):
            connection = self._writer.add_connection(
                topic,
                msgtype,
                typestore=self.typestore,
                callerid="/gridmap",
                latching=1 if latched else 0,
            )
        else:
            connection = self._writer.add_connection(
                topic,
                msgtype,
                typestore=self.typestore,
                offered_qos_profiles=[recorder_qos(latched=latched)],
            )
        self._topics[topic] = _Topic(msgtype, connection)

    def write(self, topic: str, stamp_ns: int, msg: object) -> None:
        """Serialize ``msg`` (a message object of the writer's typestore) onto ``topic``.

        ``stamp_ns`` is the log (receive) time in nanoseconds. A topic that was not declared is
        added on first use, with the type the message object carries.
        """
        if topic not in self._topics:
            msgtype = getattr(msg, "__msgtype__", None)
            if msgtype is None:
                raise ValueError(f"cannot tell the message type of {type(msg).__name__}")
            self.add_topic(topic, msgtype)
        entry = self._topics[topic]
        if self.ros_version == 1:
            data = self.typestore.serialize_ros1(msg, entry.msgtype)
        else:
            data = self.typestore.serialize_cdr(msg, entry.msgtype)
        self.write_raw(topic, stamp_ns, data)

    def write_grid_map(
        self,
        topic: str,
        grid_map: Any,
        stamp_ns: int | None = None,
        layers: Any = None,
        latched: bool = False,
    ) -> None:
        """Convert ``grid_map`` to this bag's GridMap layout and write it on ``topic``.

        ``stamp_ns`` defaults to the map's timestamp; ``layers`` selects layers (default all).
        """
        from gridmap.io.grid_map_msg import GRID_MAP_MSGTYPE, grid_map_to_message

        self.add_topic(topic, GRID_MAP_MSGTYPE, latched=latched)
        msg = grid_map_to_message(grid_map, self.typestore, self.ros_version, layers=layers)
        self.write(topic, grid_map.timestamp if stamp_ns is None else stamp_ns, msg)

    def write_raw(self, topic: str, stamp_ns: int, data: bytes | memoryview) -> None:
        """Write already serialized bytes (in the bag's ROS version encoding) onto ``topic``."""
        if self._writer is None:
            raise RuntimeError(f"{self.path}: BagWriter is not open (use it in a with-block)")
        if topic not in self._topics:
            raise ValueError(f"topic {topic} was not added")
        stamp_ns = int(stamp_ns)
        if stamp_ns < 0:
            raise ValueError(f"negative time stamp {stamp_ns} for topic {topic}")
        entry = self._topics[topic]
        try:
            self._writer.write(entry.connection, stamp_ns, data)
        except OSError as error:
            raise OutputError(f"{self.path}: write failed ({error.strerror or error})") from None
        entry.count += 1
        self.start_ns = stamp_ns if self.start_ns is None else min(self.start_ns, stamp_ns)
        self.end_ns = stamp_ns if self.end_ns is None else max(self.end_ns, stamp_ns)
