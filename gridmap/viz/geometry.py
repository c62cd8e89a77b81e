"""Pure-numpy geometry for visualizing grid maps: cell centres, height-field meshes, borders.

Nothing here imports rerun, so tests and other tools can check the geometry directly.
All arrays are in *unwrapped* order (row i = i-th cell from the +x edge, column j = j-th cell
from the +y edge), so neighbours in the array are neighbours in space even on a moved map.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any

import numpy as np

from gridmap.errors import ConfigError


def check_layer(grid_map: Any, layer: str, what: str = "layer") -> None:
    """Raise ConfigError naming ``layer`` and the map's layers when the map lacks it."""
    if layer not in grid_map.layers:
        raise ConfigError(
            f"{what} {layer!r} is not in the map; its layers are: "
            f"{', '.join(grid_map.layers) or '(none)'}"
        )


def unwrapped_cell_centres(grid_map: Any) -> tuple[np.ndarray, np.ndarray]:
    """(x, y) of every cell centre, arrays of shape ``size`` in unwrapped order."""
    nx, ny = (int(v) for v in grid_map.size)
    resolution = float(grid_map.resolution)
    px, py = (float(v) for v in grid_map.position)
    lx, ly = (float(v) for v in grid_map.length)
    xs = px + 0.5 * lx - 0.5 * resolution - resolution * np.arange(nx)
    ys = py + 0.5 * ly - 0.5 * resolution - resolution * np.arange(ny)
    return np.broadcast_to(xs[:, None], (nx, ny)), np.broadcast_to(ys[None, :], (nx, ny))


def unwrapped_layer(grid_map: Any, layer: str) -> np.ndarray:
    """The layer as float32 in unwrapped order (a copy when the buffer is wrapped)."""
    check_layer(grid_map, layer)
    if hasattr(grid_map, "get_unwrapped"):
        return np.asarray(grid_map.get_unwrapped(layer))
    data = np.asarray(grid_map[layer])
    start = np.asarray(grid_map.start_index, dtype=int)
    return np.roll(data, shift=(-start[0], -start[1]), axis=(0, 1))


@dataclass
class HeightFieldMesh:
    """A triangle mesh over the valid cells of a height layer.

    ``vertices`` (N, 3) float32 cell centres with z = height, ``triangles`` (M, 3) uint32 indices
    (counter-clockwise seen from +z), ``normals`` (N, 3), ``cells`` (N, 2) the unwrapped index of
    each vertex's cell.
    """

    vertices: np.ndarray
    triangles: np.ndarray
    normals: np.ndarray
    cells: np.ndarray


def height_field_mesh(
    heights: np.ndarray, x: np.ndarray, y: np.ndarray, resolution: float
) -> HeightFieldMesh:
    """Mesh of cell centres joined into two triangles per 2×2 block, NaN cells left out.

    A triangle is kept when its three cells are finite, so the mesh covers holes' edges but never
    bridges a missing cell. Fully vectorized.
    """
    heights = np.asarray(heights, dtype=np.float32)
    nx, ny = heights.shape
    valid = np.isfinite(heights)
    # Index of each valid cell among the valid cells (row-major); read only where valid.
    vertex_index = (np.cumsum(valid.ravel(), dtype=np.int64) - 1).reshape(nx, ny)

    head, tail = slice(None, -1), slice(1, None)
    a_cells, b_cells = (head, head), (tail, head)  # (i, j) and (i+1, j), one cell along −x
    c_cells, d_cells = (head, tail), (tail, tail)  # (i, j+1) along −y, and (i+1, j+1)
    va, vb, vc, vd = (valid[s] for s in (a_cells, b_cells, c_cells, d_cells))
    first, second = va & vb & vc, vb & vd & vc
    n_first = int(first.sum())
    triangles = np.empty((n_first + int(second.sum()), 3), dtype=np.uint32)
    for column, cells in enumerate((a_cells, b_cells, c_cells)):
        triangles[:n_first, column] = vertex_index[cells][first]
    for column, cells in enumerate((b_cells, d_cells, c_cells)):
        triangles[n_first:, column] = vertex_index[cells][second]

    cells = np.argwhere(valid)
    vertices = np.empty((len(cells), 3), dtype=np.float32)
    vertices[:, 0] = x[valid]
    vertices[:, 1] = y[valid]
    vertices[:, 2] = heights[valid]
    return HeightFieldMesh(vertices, triangles, _normals(heights, resolution)[valid], cells)


def _normals(heights: np.ndarray, resolution: float) -> np.ndarray:
    """Unit surface normals from central differences; (0, 0, 1) where undefined."""
    nx, ny = heights.shape
    heights = np.where(np.isfinite(heights), heights, np.float32(np.nan)).astype(np.float32)
    with np.errstate(invalid="ignore"):
        dz_di = np.gradient(heights, axis=0) if nx > 1 else np.zeros_like(heights)
        dz_dj = np.gradient(heights, axis=1) if ny > 1 else np.zeros_like(heights)
    # i and j run along −x and −y, so dz/dx = −dz/di / r.
    normals = np.empty((nx, ny, 3), dtype=np.float32)
    normals[..., 0] = dz_di / resolution
    normals[..., 1] = dz_dj / resolution
    normals[..., 2] = 1.0
    normals[~(np.isfinite(dz_di) & np.isfinite(dz_dj))] = (0.0, 0.0, 1.0)
    normals /= np.sqrt(np.einsum("...k,...k->...", normals, normals))[..., None]
    return normals


def map_border(grid_map: Any, z: float = 0.0) -> np.ndarray:
    """The map's rectangular border as a closed strip of 5 points (as grid_map's map_region)."""
    px, py = (float(v) for v in grid_map.position)
    hx, hy = (0.5 * float(v) for v in grid_map.length)
    return np.array(
        [
            [px + hx, py + hy, z],
            [px + hx, py - hy, z],
            [px - hx, py - hy, z],
            [px - hx, py + hy, z],
            [px + hx, py + hy, z],
        ]
    )


def to_occupancy(values: np.ndarray, data_min: float, data_max: float) -> np.ndarray:
    """grid_map's toOccupancyGrid scaling: [data_min, data_max] → 0…100 (clamped), NaN → −1.

    Input and output are in unwrapped order; the caller reorders for the ROS row-major layout.
    """
    values = np.asarray(values, dtype=np.float64)
    span = data_max - data_min
    with np.errstate(invalid="ignore", divide="ignore"):
        scaled = (np.clip(values, min(data_min, data_max), max(data_min, data_max)) - data_min) / (
            span if span != 0 else 1.0
        )
    occupancy = np.trunc(scaled * 100.0)  # C++ float → int8 conversion truncates
    return np.where(np.isfinite(values), occupancy, -1).astype(np.int8)


def to_row_major_from_lower_left(unwrapped: np.ndarray) -> np.ndarray:
    """Unwrapped (i along −x, j along −y) → rows along +y, columns along +x (OccupancyGrid)."""
    return np.ascontiguousarray(np.asarray(unwrapped)[::-1, ::-1].T)
