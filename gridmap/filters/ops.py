"""Vectorized array operations shared by the filters (all on unwrapped-order arrays).

NaN marks missing data everywhere: neighbourhood sums, means and extremes use the finite cells
only, as grid_map's filters skip invalid cells.
"""

from __future__ import annotations

from collections.abc import Iterator

import numpy as np

#: Relative slack when deciding whether a cell centre lies on a circle's boundary. grid_map
#: compares squared distances of positions computed in floating point; cells exactly on the
#: circle (e.g. radius 0.1 at resolution 0.05) are counted as inside.
_BOUNDARY_SLACK = 1e-9


def disk_offsets(radius: float, resolution: float) -> np.ndarray:
    """Boolean footprint (2m+1, 2m+1) of the cells whose centre lies within ``radius`` of the
    centre cell (grid_map's CircleIterator around a cell centre)."""
    if radius < 0 or not np.isfinite(radius):
        raise ValueError(f"radius must be finite and >= 0, got {radius}")
    ratio = radius / resolution
    margin = int(np.floor(ratio * (1 + _BOUNDARY_SLACK)))
    d = np.arange(-margin, margin + 1)
    d2 = d[:, None] ** 2 + d[None, :] ** 2
    return d2 <= ratio * ratio * (1 + _BOUNDARY_SLACK)


def _row_runs(footprint: np.ndarray) -> list[tuple[int, int, int]] | None:
    """(row offset, first column offset, last column offset) of each footprint row, or None
    when a row is not one contiguous run."""
    m0, m1 = footprint.shape[0] // 2, footprint.shape[1] // 2
    runs = []
    for r in range(footprint.shape[0]):
        columns = np.flatnonzero(footprint[r])
        if columns.size == 0:
            continue
        if columns[-1] - columns[0] + 1 != columns.size:
            return None
        runs.append((r - m0, int(columns[0]) - m1, int(columns[-1]) - m1))
    return runs


def correlate(data: np.ndarray, footprint: np.ndarray) -> np.ndarray:
    """Sum of ``data`` (float64) over ``footprint`` (odd-sized, centred) around each cell;
    cells outside the map count as 0.

    Footprints made of one run per row (disks, boxes) use running sums along the rows: a
    handful of whole-array operations per footprint row, exact to rounding.
    """
    data = np.asarray(data, dtype=np.float64)
    runs = _row_runs(np.asarray(footprint, dtype=bool))
    if runs is None:
        import cv2

        kernel = np.ascontiguousarray(footprint, dtype=np.float64)
        return cv2.filter2D(
            np.ascontiguousarray(data), cv2.CV_64F, kernel, borderType=cv2.BORDER_CONSTANT
        )
    n0, n1 = data.shape
    m1 = footprint.shape[1] // 2
    prefix = np.zeros((n0, n1 + 2 * m1 + 1))
    np.cumsum(np.pad(data, ((0, 0), (m1, m1))), axis=1, out=prefix[:, 1:])
    out = np.zeros((n0, n1))
    row_sums: dict[tuple[int, int], np.ndarray] = {}
    for di, lo, hi in runs:
        if abs(di) >= n0:
            continue
        key = (lo, hi)
        if key not in row_sums:
            row_sums[key] = (
                prefix[:, hi + m1 + 1 : hi + m1 + 1 + n1] - prefix[:, lo + m1 : lo + m1 + n1]
            )
        rows = row_sums[key]
        if di >= 0:
            out[: n0 - di] += rows[di:]
        else:
            out[-di:] += rows[: n0 + di]
    return out


def finite_sum_and_count(data: np.ndarray, footprint: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Sum of the finite values and their number over ``footprint`` around every cell."""
    finite = np.isfinite(data)
    values = np.where(finite, data, 0.0)
    total = correlate(values, footprint)
    count = np.rint(correlate(finite.astype(np.float64), footprint))
    return total, count


def finite_mean(data: np.ndarray, footprint: np.ndarray) -> np.ndarray:
    """Mean of the finite values over ``footprint``; NaN where there is none."""
    total, count = finite_sum_and_count(data, footprint)
    with np.errstate(invalid="ignore", divide="ignore"):
        return np.where(count > 0, total / np.maximum(count, 1), np.nan)


def finite_extreme(data: np.ndarray, footprint: np.ndarray, largest: bool) -> np.ndarray:
    """Minimum (or maximum) of the finite values over ``footprint``; NaN where there is none."""
    import cv2

    values = np.asarray(data, dtype=np.float32)
    fill = -np.inf if largest else np.inf
    prepared = np.where(np.isfinite(values), values, fill).astype(np.float32)
    kernel = np.ascontiguousarray(footprint, dtype=np.uint8)
    morph = cv2.dilate if largest else cv2.erode
    out = morph(prepared, kernel, borderType=cv2.BORDER_CONSTANT, borderValue=float(fill))
    return np.where(np.isfinite(out), out, np.nan)


# -----------------------------------------------------------------------------------------
# sliding windows (grid_map's SlidingWindowIterator, all windows at once)


def _axis_classes(n: int, margin: int) -> list[tuple[int, int, int, int]]:
    """Runs of cells along one axis whose cropped window has the same shape.

    Returns (first cell, end cell, window offset from the cell, window length) tuples.
    """
    runs: list[tuple[int, int, int, int]] = []
    for i in range(n):
        low = max(0, i - margin)
        high = min(n - 1, i + margin)
        key = (low - i, high - low + 1)
        if runs and (runs[-1][2], runs[-1][3]) == key and runs[-1][1] == i:
            runs[-1] = (runs[-1][0], i + 1, *key)
        else:
            runs.append((i, i + 1, *key))
    return runs


def sliding_windows(
    data: np.ndarray, window_size: int, edge_handling: str
) -> Iterator[tuple[slice, slice, np.ndarray]]:
    """Blocks of cells with their windows: ``(rows, cols, windows)`` where ``windows`` has shape
    (len(rows), len(cols), k_rows, k_cols).

    ``edge_handling`` as grid_map's SlidingWindowIterator: ``inside`` only cells whose full
    window lies in the map, ``crop`` windows cut at the map edge, ``empty`` full windows with
    NaN outside the map, ``mean`` full windows with the outside filled with the mean of the
    finite values of the cropped window.
    """
    from numpy.lib.stride_tricks import sliding_window_view

    if window_size < 1 or window_size % 2 == 0:
        raise ValueError(f"window size must be odd and positive, got {window_size}")
    n0, n1 = data.shape
    m = (window_size - 1) // 2
    k = window_size
    if edge_handling == "inside":
        if n0 >= k and n1 >= k:
            windows = sliding_window_view(data, (k, k))
            yield slice(m, n0 - m), slice(m, n1 - m), windows
        return
    if edge_handling == "crop":
        for r0, r1, ro, rk in _axis_classes(n0, m):
            for c0, c1, co, ck in _axis_classes(n1, m):
                block = data[r0 + ro : r1 - 1 + ro + rk, c0 + co : c1 - 1 + co + ck]
                yield slice(r0, r1), slice(c0, c1), sliding_window_view(block, (rk, ck))
        return
    padded = np.full((n0 + 2 * m, n1 + 2 * m), np.nan, dtype=data.dtype)
    padded[m : m + n0, m : m + n1] = data
    windows = sliding_window_view(padded, (k, k))
    if edge_handling == "empty":
        yield slice(0, n0), slice(0, n1), windows
        return
    if edge_handling != "mean":
        raise ValueError(f"unknown edge handling {edge_handling!r}")
    # The fill value is the mean of the finite values inside the map part of the window.
    fill = finite_mean(data, np.ones((k, k), dtype=bool))
    outside = np.ones_like(padded, dtype=bool)
    outside[m : m + n0, m : m + n1] = False
    outside_windows = sliding_window_view(outside, (k, k))
    filled = np.where(outside_windows, fill[:, :, None, None].astype(data.dtype), windows)
    yield slice(0, n0), slice(0, n1), filled


# -----------------------------------------------------------------------------------------
# colours packed in a float's bit pattern (0xRRGGBB, PCL "rgb")


def pack_colors(red: np.ndarray, green: np.ndarray, blue: np.ndarray) -> np.ndarray:
    """Float32 layer values from colour components in [0, 1].

    As grid_map's colorVectorToValue, each component is scaled by 255 and truncated; values
    outside [0, 1] are clipped, NaN components give a NaN cell.
    """
    # The components are float (Eigen::Vector3f) scaled by 255 in single precision.
    r, g, b = (np.asarray(c, dtype=np.float32) for c in (red, green, blue))
    bad = ~(np.isfinite(r) & np.isfinite(g) & np.isfinite(b))
    with np.errstate(invalid="ignore"):
        channels = [
            np.clip(np.nan_to_num(c * np.float32(255.0), nan=0.0), 0, 255).astype(np.uint32)
            for c in (r, g, b)
        ]
    packed = (channels[0] << 16) | (channels[1] << 8) | channels[2]
    out = np.asarray(packed, dtype=np.uint32).view(np.float32).copy()
    out[bad] = np.nan
    return out


def unpack_colors(values: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Colour components in [0, 1] (float64) of packed float32 layer values."""
    bits = np.ascontiguousarray(values, dtype=np.float32).view(np.uint32)
    return (
        ((bits >> 16) & 0xFF) / 255.0,
        ((bits >> 8) & 0xFF) / 255.0,
        (bits & 0xFF) / 255.0,
    )


# -----------------------------------------------------------------------------------------
# local plane fits (grid_map's NormalVectorsFilter, area method)


def smallest_eigenpairs(cov: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Eigenvalues (N, 3) ascending and the eigenvector (N, 3) of the smallest one, for a stack
    of symmetric 3x3 matrices (N, 3, 3)."""
    return _smallest_eigenpairs(
        tuple(
            np.ascontiguousarray(cov[:, a, b])
            for a, b in ((0, 0), (0, 1), (0, 2), (1, 1), (1, 2), (2, 2))
        )
    )


def _smallest_eigenpairs(
    entries: tuple[np.ndarray, ...],
) -> tuple[np.ndarray, np.ndarray]:
    """:func:`smallest_eigenpairs` on the six distinct entries (a00, a01, a02, a11, a12, a22),
    each a contiguous (N,) array.

    Closed form (trigonometric eigenvalues, eigenvector as the largest cross product of two
    rows of A - λI), a few times faster than ``np.linalg.eigh`` on many small matrices;
    matrices where the closed form is ill-conditioned (repeated smallest eigenvalue) fall back
    to ``eigh``.
    """
    a00, a01, a02, a11, a12, a22 = entries
    q = (a00 + a11 + a22) / 3.0
    p1 = a01 * a01 + a02 * a02 + a12 * a12
    p2 = (a00 - q) ** 2 + (a11 - q) ** 2 + (a22 - q) ** 2 + 2.0 * p1
    p = np.sqrt(p2 / 6.0)
    with np.errstate(invalid="ignore", divide="ignore"):
        inv = np.where(p > 0, 1.0 / p, 0.0)
        b00, b11, b22 = (a00 - q) * inv, (a11 - q) * inv, (a22 - q) * inv
        b01, b02, b12 = a01 * inv, a02 * inv, a12 * inv
        det = (
            b00 * (b11 * b22 - b12 * b12)
            - b01 * (b01 * b22 - b12 * b02)
            + b02 * (b01 * b12 - b11 * b02)
        )
        phi = np.arccos(np.clip(det / 2.0, -1.0, 1.0)) / 3.0
        high = q + 2.0 * p * np.cos(phi)
        low = q + 2.0 * p * np.cos(phi + 2.0 * np.pi / 3.0)
        mid = 3.0 * q - high - low
    eigenvalues = np.stack([low, mid, high], axis=1)
    # Rows of M = A - λ_min I (symmetric, so rows = columns).
    m00, m11, m22 = a00 - low, a11 - low, a22 - low
    rows = ((m00, a01, a02), (a01, m11, a12), (a02, a12, m22))
    best = None
    best_length = None
    for first, second in ((0, 1), (0, 2), (1, 2)):
        (u0, u1, u2), (w0, w1, w2) = rows[first], rows[second]
        c = (u1 * w2 - u2 * w1, u2 * w0 - u0 * w2, u0 * w1 - u1 * w0)
        length = c[0] * c[0] + c[1] * c[1] + c[2] * c[2]
        if best is None:
            best, best_length = c, length
        else:
            take = length > best_length
            best = tuple(np.where(take, ci, bi) for ci, bi in zip(c, best, strict=True))
            best_length = np.where(take, length, best_length)
    scale = m00 * m00 + m11 * m11 + m22 * m22 + 2.0 * p1
    # A cross product that is tiny against the rows means the smallest eigenvalue is repeated
    # or the matrix is (nearly) a multiple of the identity: let LAPACK decide.
    shaky = ~(best_length > 1e-20 * np.maximum(scale * scale, 1e-300))
    with np.errstate(invalid="ignore", divide="ignore"):
        norm = np.sqrt(best_length)
        vector = np.stack([best[0] / norm, best[1] / norm, best[2] / norm], axis=1)
    if shaky.any():
        entries = [e[shaky] for e in (a00, a01, a02, a01, a11, a12, a02, a12, a22)]
        w, v = np.linalg.eigh(np.stack(entries, axis=1).reshape(-1, 3, 3))
        eigenvalues[shaky] = w
        vector[shaky] = v[:, :, 0]
    return eigenvalues, vector


def local_planes(
    height: np.ndarray, resolution: float, footprint: np.ndarray, cells: np.ndarray
) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Plane fits of the finite points (x, y, height) within ``footprint`` of each cell.

    ``height`` is in unwrapped order (x decreases with the row, y with the column), ``cells``
    a boolean mask of the cells to fit. Returns ``(count, eigenvalues, normal)`` for the masked
    cells only, in ``np.nonzero(cells)`` order: count (N,), eigenvalues (N, 3) ascending of the
    population covariance (divided by the number of points, as grid_map computes it) and the
    eigenvector (N, 3) of the smallest eigenvalue; NaN where fewer than 3 points.
    """
    n0, n1 = height.shape
    finite = np.isfinite(height)
    z = np.where(finite, height, 0.0)
    if finite.any():
        # Centring keeps the sums of squares well conditioned; covariance does not change.
        z = np.where(finite, z - z[finite].mean(), 0.0)
    x = np.broadcast_to(-resolution * np.arange(n0, dtype=np.float64)[:, None], (n0, n1))
    y = np.broadcast_to(-resolution * np.arange(n1, dtype=np.float64)[None, :], (n0, n1))
    w = finite.astype(np.float64)
    x = x - x.mean()
    y = y - y.mean()
    rows, cols = np.nonzero(cells)

    def moment(values: np.ndarray) -> np.ndarray:
        return correlate(values, footprint)[rows, cols]

    count = np.rint(moment(w))
    with np.errstate(invalid="ignore", divide="ignore"):
        n = np.maximum(count, 1.0)
        mx, my, mz = moment(w * x) / n, moment(w * y) / n, moment(z) / n
        cxx = moment(w * x * x) / n - mx * mx
        cxy = moment(w * x * y) / n - mx * my
        cxz = moment(x * z) / n - mx * mz
        cyy = moment(w * y * y) / n - my * my
        cyz = moment(y * z) / n - my * mz
        czz = moment(z * z) / n - mz * mz
    usable = count >= 3
    eigenvalues = np.full((rows.size, 3), np.nan)
    normal = np.full((rows.size, 3), np.nan)
    if usable.all():
        eigenvalues, normal = _smallest_eigenpairs((cxx, cxy, cxz, cyy, cyz, czz))
    elif usable.any():
        entries = tuple(c[usable] for c in (cxx, cxy, cxz, cyy, cyz, czz))
        eigenvalues[usable], normal[usable] = _smallest_eigenpairs(entries)
    return count, eigenvalues, normal
