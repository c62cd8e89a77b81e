"""Vectorized array operations shared by the filters (all on unwrapped-order arrays).

NaN marks missing data everywhere: neighbourhood sums, means and extremes use the finite cells
only, as grid_map's filters skip invalid cells.
"""

from __future__ import annotations

from collections.abc import Iterator

import numpy as np

from gridmap.colors import pack_rgb, unpack_rgb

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


def _row_prefix(data: np.ndarray, margin: int) -> np.ndarray:
    """Running sums along the rows of ``data`` padded by ``margin`` zero columns on each side,
    with a leading 0: ``prefix[:, b] - prefix[:, a]`` sums padded columns a … b-1."""
    n0, n1 = data.shape
    prefix = np.empty((n0, n1 + 2 * margin + 1))
    prefix[:, : margin + 1] = 0.0
    np.cumsum(data, axis=1, out=prefix[:, margin + 1 : margin + 1 + n1])
    prefix[:, margin + 1 + n1 :] = prefix[:, margin + n1 : margin + n1 + 1]
    return prefix


def correlate(data: np.ndarray, footprint: np.ndarray) -> np.ndarray:
    """Sum of ``data`` (float64) over ``footprint`` (odd-sized, centred) around each cell;
    cells outside the map count as 0.

    Footprints made of one run per row (disks, boxes) use running sums along the rows: a
    handful of whole-array operations per footprint row, exact to rounding.
    """
    data = np.asarray(data, dtype=np.float64)
    runs = _row_runs(np.asarray(footprint, dtype=bool))
    if runs is None:
        return _weighted(data, footprint)
    n0, n1 = data.shape
    m1 = footprint.shape[1] // 2
    prefix = _row_prefix(data, m1)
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
    return _mean_or_nan(*finite_sum_and_count(data, footprint))


def _mean_or_nan(total: np.ndarray, count: np.ndarray) -> np.ndarray:
    """total / count, NaN where the count is 0."""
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
    if edge_handling not in ("empty", "mean"):
        raise ValueError(f"unknown edge handling {edge_handling!r}")
    padded = np.full((n0 + 2 * m, n1 + 2 * m), np.nan, dtype=data.dtype)
    padded[m : m + n0, m : m + n1] = data
    padded_windows = sliding_window_view(padded, (k, k))
    if n0 < k or n1 < k:
        blocks = [(slice(0, n0), slice(0, n1))]
    else:
        # Interior windows lie inside the map: plain views, nothing to fill.
        yield slice(m, n0 - m), slice(m, n1 - m), sliding_window_view(data, (k, k))
        blocks = [
            (slice(0, m), slice(0, n1)),
            (slice(n0 - m, n0), slice(0, n1)),
            (slice(m, n0 - m), slice(0, m)),
            (slice(m, n0 - m), slice(n1 - m, n1)),
        ]
    outside = np.ones(padded.shape, dtype=bool)
    outside[m : m + n0, m : m + n1] = False
    outside_windows = sliding_window_view(outside, (k, k))
    for rows, cols in blocks:
        if rows.stop <= rows.start or cols.stop <= cols.start:
            continue
        windows = padded_windows[rows, cols]
        if edge_handling == "empty":
            yield rows, cols, windows
            continue
        # The fill value is the mean of the finite values inside the map part of the window.
        finite = np.isfinite(windows)
        count = finite.sum(axis=(2, 3))
        total = np.where(finite, windows, 0.0).sum(axis=(2, 3), dtype=np.float64)
        fill = _mean_or_nan(total, count).astype(data.dtype)
        filled = np.where(outside_windows[rows, cols], fill[:, :, None, None], windows)
        yield rows, cols, filled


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
    out = pack_rgb(np.stack(channels, axis=-1))
    out[bad] = np.nan
    return out


def unpack_colors(values: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Colour components in [0, 1] (float64) of packed float32 layer values."""
    bits = np.ascontiguousarray(values, dtype=np.float32).view(np.uint32)
    rgb = unpack_rgb(bits) / 255.0  # the bits as they are: NaN cells are not blackened here
    return rgb[..., 0], rgb[..., 1], rgb[..., 2]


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
    with np.errstate(invalid="ignore", divide="ignore"):
        q = (a00 + a11 + a22) / 3.0
        d00, d11, d22 = a00 - q, a11 - q, a22 - q
        p1 = a01 * a01 + a02 * a02 + a12 * a12
        p = np.sqrt((d00 * d00 + d11 * d11 + d22 * d22 + 2.0 * p1) / 6.0)
        # det((A - qI) / p) / 2, clipped to the domain of arccos
        det = (
            d00 * (d11 * d22 - a12 * a12)
            - a01 * (a01 * d22 - a12 * a02)
            + a02 * (a01 * a12 - d11 * a02)
        )
        half_det = np.where(p > 0, det / (2.0 * p * p * p), 0.0)
        phi = np.arccos(np.clip(half_det, -1.0, 1.0)) / 3.0
        high = q + 2.0 * p * np.cos(phi)
        low = q + 2.0 * p * np.cos(phi + 2.0 * np.pi / 3.0)
        mid = 3.0 * q - high - low
    eigenvalues = np.stack([low, mid, high], axis=1)
    # Rows of M = A - λ_min I (symmetric, so rows = columns). The normal is the cross product
    # of two independent rows; rows 0 and 1 nearly always are, the others are tried only where
    # they are not.
    m00, m11, m22 = a00 - low, a11 - low, a22 - low
    rows = ((m00, a01, a02), (a01, m11, a12), (a02, a12, m22))
    scale = m00 * m00 + m11 * m11 + m22 * m22 + 2.0 * p1
    scale2 = np.maximum(scale * scale, 1e-300)

    def cross(first: int, second: int, keep: np.ndarray | slice) -> tuple[np.ndarray, ...]:
        (u0, u1, u2), (w0, w1, w2) = ([c[keep] for c in rows[k]] for k in (first, second))
        c = (u1 * w2 - u2 * w1, u2 * w0 - u0 * w2, u0 * w1 - u1 * w0)
        return (*c, c[0] * c[0] + c[1] * c[1] + c[2] * c[2])

    x, y, z, length = cross(0, 1, slice(None))
    weak = ~(length > 1e-6 * scale2)
    if weak.any():
        best = [v[weak] for v in (x, y, z, length)]
        for first, second in ((0, 2), (1, 2)):
            other = cross(first, second, weak)
            take = other[3] > best[3]
            best = [np.where(take, o, b) for o, b in zip(other, best, strict=True)]
        x[weak], y[weak], z[weak], length[weak] = best
    # A cross product that is tiny against the rows means the smallest eigenvalue is repeated
    # or the matrix is (nearly) a multiple of the identity: let LAPACK decide.
    shaky = ~(length > 1e-20 * scale2)
    with np.errstate(invalid="ignore", divide="ignore"):
        inverse = 1.0 / np.sqrt(length)
        vector = np.stack([x * inverse, y * inverse, z * inverse], axis=1)
    if shaky.any():
        full = [e[shaky] for e in (a00, a01, a02, a01, a11, a12, a02, a12, a22)]
        w, v = np.linalg.eigh(np.stack(full, axis=1).reshape(-1, 3, 3))
        eigenvalues[shaky] = w
        vector[shaky] = v[:, :, 0]
    return eigenvalues, vector


def _mask_moments(finite: np.ndarray, footprint: np.ndarray) -> list[np.ndarray] | None:
    """Σw, Σw·di, Σw·dj, Σw·di², Σw·di·dj, Σw·dj² over ``footprint`` (w the 0/1 mask, di, dj
    the neighbour's row and column offsets), or None when they could be inexact.

    The sums are integers well below 2^24, so OpenCV's fast single-precision correlation,
    rounded to the nearest integer, is exact.
    """
    import cv2

    m0, m1 = footprint.shape[0] // 2, footprint.shape[1] // 2
    di = np.arange(-m0, m0 + 1, dtype=np.float64)[:, None]
    dj = np.arange(-m1, m1 + 1, dtype=np.float64)[None, :]
    disk = footprint.astype(np.float64)
    kernels = [disk, disk * di, disk * dj, disk * di * di, disk * di * dj, disk * dj * dj]
    if max(np.abs(k).sum() for k in kernels) > 2**20:
        return None
    mask = finite.astype(np.float32)
    return [
        np.rint(
            cv2.filter2D(mask, cv2.CV_32F, k.astype(np.float32), borderType=cv2.BORDER_CONSTANT)
        ).astype(np.float64)
        for k in kernels
    ]


def _height_moments(z: np.ndarray, footprint: np.ndarray) -> list[np.ndarray]:
    """Σz, Σz·di, Σz·dj, Σz² over a row-convex ``footprint`` (float64, running sums)."""
    runs = _row_runs(np.asarray(footprint, dtype=bool))
    n0, n1 = z.shape
    if runs is None:
        m0, m1 = footprint.shape[0] // 2, footprint.shape[1] // 2
        di = np.arange(-m0, m0 + 1)[:, None] * footprint
        dj = np.arange(-m1, m1 + 1)[None, :] * footprint
        return [
            correlate(z, footprint),
            _weighted(z, di),
            _weighted(z, dj),
            correlate(z * z, footprint),
        ]
    m1 = footprint.shape[1] // 2
    cols = np.arange(n1, dtype=np.float64)
    prefixes = [_row_prefix(a, m1) for a in (z, z * cols, z * z)]
    sums = [np.zeros((n0, n1)) for _ in range(4)]
    cache: dict[tuple[int, int], tuple[np.ndarray, np.ndarray, np.ndarray]] = {}
    for di, lo, hi in runs:
        if abs(di) >= n0:
            continue
        if (lo, hi) not in cache:
            a, b = slice(lo + m1, lo + m1 + n1), slice(hi + m1 + 1, hi + m1 + 1 + n1)
            s0 = prefixes[0][:, b] - prefixes[0][:, a]
            s1 = prefixes[1][:, b] - prefixes[1][:, a] - cols * s0  # Σ z·(column - j)
            s2 = prefixes[2][:, b] - prefixes[2][:, a]
            cache[(lo, hi)] = (s0, s1, s2)
        s0, s1, s2 = cache[(lo, hi)]
        dst = slice(0, n0 - di) if di >= 0 else slice(-di, n0)
        src = slice(di, n0) if di >= 0 else slice(0, n0 + di)
        sums[0][dst] += s0[src]
        if di:
            sums[1][dst] += di * s0[src]
        sums[2][dst] += s1[src]
        sums[3][dst] += s2[src]
    return sums


def _weighted(data: np.ndarray, kernel: np.ndarray) -> np.ndarray:
    """Σ kernel · data around every cell (float64 correlation, zero outside the map)."""
    import cv2

    return cv2.filter2D(
        np.ascontiguousarray(data, dtype=np.float64),
        cv2.CV_64F,
        np.ascontiguousarray(kernel, dtype=np.float64),
        borderType=cv2.BORDER_CONSTANT,
    )


def local_planes(
    height: np.ndarray, resolution: float, footprint: np.ndarray, cells: np.ndarray
) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Plane fits of the finite points (x, y, height) within ``footprint`` of each cell.

    ``height`` is in unwrapped order (x decreases with the row, y with the column), ``cells``
    a boolean mask of the cells to fit. Returns ``(count, eigenvalues, normal)`` for the masked
    cells only, in ``np.nonzero(cells)`` order: count (N,), eigenvalues (N, 3) ascending of the
    population covariance (divided by the number of points, as grid_map computes it) and the
    eigenvector (N, 3) of the smallest eigenvalue; NaN where fewer than 3 points.

    Coordinates are taken relative to each cell (x = -resolution·di, y = -resolution·dj for a
    neighbour at row/column offset di, dj), which leaves the covariance unchanged and keeps the
    sums small; heights are centred on their mean for the same reason.
    """
    finite = np.isfinite(height)
    z = np.where(finite, height, 0.0)
    if finite.any():
        z = np.where(finite, z - z[finite].mean(), 0.0)
    mask = _mask_moments(finite, footprint)
    if mask is None:
        m0, m1 = footprint.shape[0] // 2, footprint.shape[1] // 2
        di = np.arange(-m0, m0 + 1)[:, None]
        dj = np.arange(-m1, m1 + 1)[None, :]
        w = finite.astype(np.float64)
        mask = [correlate(w, footprint)] + [
            _weighted(w, footprint * k) for k in (di, dj, di * di, di * dj, dj * dj)
        ]
    heights = _height_moments(z, footprint)
    if cells.all():
        pick = lambda m: m.reshape(-1)  # noqa: E731  (no gather: every cell is wanted)
    else:
        flat = np.flatnonzero(cells)
        pick = lambda m: np.take(m.reshape(-1), flat)  # noqa: E731
    sw, s_i, s_j, s_ii, s_ij, s_jj = (pick(m) for m in mask)
    sz, sz_i, sz_j, szz = (pick(h) for h in heights)
    count = sw
    r = resolution
    with np.errstate(invalid="ignore", divide="ignore"):
        n = np.maximum(count, 1.0)
        mi, mj, mz = s_i / n, s_j / n, sz / n
        cxx = r * r * (s_ii / n - mi * mi)
        cxy = r * r * (s_ij / n - mi * mj)
        cyy = r * r * (s_jj / n - mj * mj)
        cxz = -r * (sz_i / n - mi * mz)
        cyz = -r * (sz_j / n - mj * mz)
        czz = szz / n - mz * mz
    usable = count >= 3
    eigenvalues = np.full((count.size, 3), np.nan)
    normal = np.full((count.size, 3), np.nan)
    if usable.all():
        eigenvalues, normal = _smallest_eigenpairs((cxx, cxy, cxz, cyy, cyz, czz))
    elif usable.any():
        entries = tuple(c[usable] for c in (cxx, cxy, cxz, cyy, cyz, czz))
        eigenvalues[usable], normal[usable] = _smallest_eigenpairs(entries)
    return count, eigenvalues, normal
