"""Type stores with the message definitions gridmap needs registered.

rosbags ships the standard ROS message types; grid_map_msgs and foxglove_msgs are not among them,
nor is tf2_msgs/TFMessage in its ROS 1 Noetic store. Their definitions ship with this package in
``gridmap/io/msg/ros1`` and ``gridmap/io/msg/ros2`` (grid_map_msgs/GridMap differs between the
two: ROS 1 keeps the header in GridMapInfo, ROS 2 in GridMap). Users add more definitions
(``--msg-path``) as ``.msg`` or ``.idl`` files or folders.
"""

from __future__ import annotations

import logging
from collections.abc import Iterable, Sequence
from pathlib import Path
from typing import Any

from rosbags.typesys import Stores, TypesysError, get_types_from_idl, get_types_from_msg
from rosbags.typesys import get_typestore as _rosbags_typestore
from rosbags.typesys.store import Typestore

from gridmap.errors import ConfigError

logger = logging.getLogger(__name__)

MSG_DIR = Path(__file__).resolve().parent / "msg"

#: The rosbags store used as the base for each ROS version. ROS 2 uses Jazzy (the current LTS);
#: the common message types (std_msgs, geometry_msgs, sensor_msgs, nav_msgs, tf2_msgs) are the
#: same as in Humble, and Jazzy's store knows the RIHS01 type hashes newer ROS 2 tools expect.
BASE_STORES: dict[int, Stores] = {1: Stores.ROS1_NOETIC, 2: Stores.ROS2_JAZZY}

_INTERFACE_DIRS = {"msg", "srv", "action"}


def get_typestore(ros_version: int = 2, msg_paths: Sequence[Path | str] = ()) -> Typestore:
    """Return a fresh rosbags type store for ``ros_version`` with gridmap's types registered.

    The store holds rosbags' standard types for that ROS version, grid_map_msgs (in that
    version's layout), foxglove_msgs/Grid with PackedElementField and Vector2, tf2_msgs/TFMessage
    (ROS 1; rosbags' ROS 2 store has it), and every ``.msg``
    / ``.idl`` file given in ``msg_paths`` (files or folders searched recursively).

    Raises:
        ValueError: ``ros_version`` is neither 1 nor 2.
        ConfigError: a path in ``msg_paths`` is missing, unparsable, or redefines a known type
            differently.
    """
    if ros_version not in BASE_STORES:
        raise ValueError(f"ros_version must be 1 or 2, not {ros_version!r}")
    store = _rosbags_typestore(BASE_STORES[ros_version])
    shipped = MSG_DIR / f"ros{ros_version}"
    register_definitions(store, sorted(shipped.rglob("*.msg")))
    if msg_paths:
        register_definitions(store, _definition_files(msg_paths))
    return store


def register_definitions(store: Typestore, files: Iterable[Path]) -> list[str]:
    """Parse ``.msg`` / ``.idl`` files and register their types in ``store`` (all at once).

    A ``.msg`` file's type name comes from its path: ``<package>/msg/<Name>.msg`` (or
    ``<package>/<Name>.msg``) gives ``<package>/msg/<Name>``. Types already present with the same
    definition are accepted. Returns the names of the types parsed.

    Raises:
        ConfigError: a file cannot be read or parsed, or conflicts with a registered type.
    """
    types: dict[str, Any] = {}
    origin: dict[str, Path] = {}
    for path in files:
        try:
            text = path.read_text(encoding="utf-8")
        except (OSError, UnicodeDecodeError) as error:
            raise ConfigError(f"{path}: cannot read message definition ({error})") from None
        try:
            if path.suffix == ".idl":
                parsed = get_types_from_idl(text)
            else:
                parsed = get_types_from_msg(text, msg_type_name(path))
        except (TypesysError, ValueError, IndexError, KeyError) as error:
            detail = str(error).splitlines()[0] if str(error) else type(error).__name__
            raise ConfigError(f"{path}: cannot parse message definition ({detail})") from None
        types.update(parsed)
        origin.update(dict.fromkeys(parsed, path))
    if not types:
        return []
    try:
        store.register(types)
    except TypesysError as error:
        paths = ", ".join(sorted({str(p) for p in origin.values()}))
        raise ConfigError(f"{paths}: {error}") from None
    except Exception as error:  # rosbags' code generator fails on unresolved references
        paths = ", ".join(sorted({str(p) for p in origin.values()}))
        raise ConfigError(f"{paths}: cannot register message definitions ({error})") from None
    logger.debug("registered %d message types", len(types))
    return sorted(types)


def msg_type_name(path: Path) -> str:
    """The ROS type name of a ``.msg`` file from its location (``pkg/msg/Name``)."""
    parent = path.parent
    package = parent.parent.name if parent.name in _INTERFACE_DIRS else parent.name
    if not package:
        raise ConfigError(f"{path}: cannot tell the package of this message file from its path")
    return f"{package}/msg/{path.stem}"


def _definition_files(msg_paths: Sequence[Path | str]) -> list[Path]:
    files: list[Path] = []
    for entry in msg_paths:
        path = Path(entry)
        if path.is_dir():
            found = sorted([*path.rglob("*.msg"), *path.rglob("*.idl")])
            if not found:
                raise ConfigError(f"{path}: no .msg or .idl files in this folder")
            files.extend(found)
        elif path.is_file():
            if path.suffix not in {".msg", ".idl"}:
                raise ConfigError(f"{path}: not a .msg or .idl file")
            files.append(path)
        else:
            raise ConfigError(f"{path}: message definition path does not exist")
    return files


def time_to_ns(stamp: Any) -> int:
    """Nanoseconds of a builtin_interfaces/Time (or ROS 1 time) message object."""
    return int(stamp.sec) * 1_000_000_000 + int(stamp.nanosec)


def ns_to_time(store: Typestore, stamp_ns: int) -> Any:
    """A builtin_interfaces/msg/Time object of ``store`` for ``stamp_ns`` nanoseconds."""
    sec, nanosec = divmod(int(stamp_ns), 1_000_000_000)
    return store.types["builtin_interfaces/msg/Time"](sec=sec, nanosec=nanosec)


def make_header(store: Typestore, stamp_ns: int = 0, frame_id: str = "", seq: int = 0) -> Any:
    """A std_msgs/msg/Header of ``store`` (``seq`` is used only where the type has it: ROS 1)."""
    header_type = store.types["std_msgs/msg/Header"]
    stamp = ns_to_time(store, stamp_ns)
    field_names = [name for name, _ in store.fielddefs["std_msgs/msg/Header"][1]]
    if "seq" in field_names:
        return header_type(seq=seq, stamp=stamp, frame_id=frame_id)
    return header_type(stamp=stamp, frame_id=frame_id)
