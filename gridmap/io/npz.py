"""Grid maps as NumPy ``.npz`` archives (layers + geometry), for analysis outside ROS.

One archive holds a sequence of ``n`` maps of the same size (one map is ``n = 1``)::

    layers/<name>   float32 (n, size_x, size_y)  each layer in UNWRAPPED order (row i is the
                                                 i-th cell from the +x edge, column j from +y),
                                                 so it reads like the PNG images
    position        float64 (n, 2)               map centre [m]
    timestamp       int64 (n,)                   [ns]
    length          float64 (2,)                 [m]
    resolution      float64 ()                   [m/cell]
    frame_id        str ()
    layer_names     str (k,)                     layer order
    basic_layers    str (b,)

``np.load(path)["layers/elevation"][-1]`` is the last map's elevation.
"""

from __future__ import annotations

from collections.abc import Sequence
from pathlib import Path
from typing import TYPE_CHECKING

import numpy as np

from gridmap.errors import LogReadError, OutputError
from gridmap.io.writer import atomic_output

if TYPE_CHECKING:
    from gridmap.grid_map import GridMap

_LAYER_PREFIX = "layers/"


def save_npz(maps: GridMap | Sequence[GridMap], path: Path | str, overwrite: bool = False) -> Path:
    """Write one map or a sequence of same-size maps with the same layers to ``path``.

    Raises:
        OutputError: no maps, maps of different size / resolution / layers, or the file
            exists without ``overwrite``.
    """
    maps = [maps] if not isinstance(maps, Sequence) else list(maps)
    if not maps:
        raise OutputError(f"{path}: no grid maps to write")
    first = maps[0]
    for m in maps[1:]:
        if (
            tuple(m.size) != tuple(first.size)
            or m.resolution != first.resolution
            or m.layers != first.layers
        ):
            raise OutputError(
                f"{path}: the maps differ in size, resolution or layers; "
                "export them one at a time (--index)"
            )
    arrays: dict[str, np.ndarray] = {
        _LAYER_PREFIX + name: np.stack([m.get_unwrapped(name) for m in maps]).astype(np.float32)
        for name in first.layers
    }
    arrays["position"] = np.array([m.position for m in maps], dtype=np.float64)
    arrays["timestamp"] = np.array([m.timestamp for m in maps], dtype=np.int64)
    arrays["length"] = np.asarray(first.length, dtype=np.float64)
    arrays["resolution"] = np.array(first.resolution, dtype=np.float64)
    arrays["frame_id"] = np.array(first.frame_id)
    arrays["layer_names"] = np.array(first.layers, dtype=str)
    arrays["basic_layers"] = np.array(first.basic_layers, dtype=str)
    with atomic_output(path, overwrite) as tmp, tmp.open("wb") as stream:
        np.savez_compressed(stream, **arrays)
    return Path(path)


def load_npz(path: Path | str) -> list[GridMap]:
    """Read the maps of an archive written by :func:`save_npz`.

    Raises:
        LogReadError: the file is missing or not such an archive.
    """
    from gridmap.grid_map import GridMap

    try:
        with Path(path).open("rb") as stream:
            if stream.read(4) != b"PK\x03\x04":  # .npz files are zip archives
                raise LogReadError(f"{path}: not a gridmap .npz archive (not a zip file)")
        with np.load(path, allow_pickle=False) as archive:
            names = [str(n) for n in archive["layer_names"]]
            layers = {n: archive[_LAYER_PREFIX + n] for n in names}
            positions = archive["position"]
            stamps = archive["timestamp"]
            length = archive["length"]
            resolution = float(archive["resolution"])
            frame_id = str(archive["frame_id"])
            basic = [str(n) for n in archive["basic_layers"]]
    except FileNotFoundError:
        raise LogReadError(f"{path}: no such file") from None
    except (OSError, KeyError, ValueError) as error:
        reason = str(error).strip("'")
        raise LogReadError(f"{path}: not a gridmap .npz archive ({reason})") from None
    maps = []
    for k in range(len(positions)):
        m = GridMap()
        m.set_geometry(length, resolution, positions[k])
        m.frame_id = frame_id
        m.timestamp = int(stamps[k])
        for name in names:
            m.add(name)
            m.set_unwrapped(name, layers[name][k])
        m.set_basic_layers(basic)
        maps.append(m)
    return maps
