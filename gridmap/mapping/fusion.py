"""Map fusion: each cell's elevation as a weighted mean over its horizontal-uncertainty ellipse.

Follows ``ElevationMap::fuse``: the horizontal covariance [[σx², σxy], [σxy, σy²]] of a cell gives
a 95.45 % ellipse (2.486 σ for 2 degrees of freedom, plus √2·resolution so that cells are
included conservatively). Every valid cell whose centre lies inside contributes with weight

    w = [Φ((|u| + r/2)/σ₁) − Φ((|u| − r/2)/σ₁)] · [Φ((|v| + r/2)/σ₂) − Φ((|v| − r/2)/σ₂)],

the probability mass of the cell under the centre cell's horizontal distribution (u, v the offset
in the ellipse's axes, σ₁ ≥ σ₂ the axes' standard deviations, w ≥ 2·ε_float). The fused elevation
is the weighted mean; the lower/upper bounds are the 1 % / 99 % quantiles of the weighted
empirical distribution of ``μ − 2σ`` / ``μ + 2σ`` (linear interpolation, smallest observation at
probability 0, largest at 1). Optionally the fused variance Σw(σ² + μ²)/Σw − μ̄².

Vectorized: cells are grouped by the half-size of their ellipse's bounding box; each group is
processed as (offsets × cells) stacks in chunks. When every cell has the same ellipse (the common
case: all at the minimum horizontal variance, a 3×3 kernel) the stacks are shifted windows of the
padded layers, taken in blocks of rows, instead of gathers.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any

import numpy as np
from scipy.special import ndtr

UNCERTAINTY_FACTOR = 2.486  # sqrt(6.18): 95.45 % for a 2-D normal distribution
MINIMAL_WEIGHT = float(np.finfo(np.float32).eps) * 2.0
CHUNK_ELEMENTS = 1_000_000
# elements per stack in the shifted-window path: small enough to stay in cache and to be
# recycled by the allocator between blocks (multi-MB temporaries are page-faulted in each time)
BLOCK_ELEMENTS = 65_536


@dataclass
class FusedLayers:
    """Fused layers in unwrapped order (NaN where not fused)."""

    elevation: np.ndarray
    upper_bound: np.ndarray
    lower_bound: np.ndarray
    color: np.ndarray
    variance: np.ndarray | None = None
    cells: int = 0


def weighted_quantile_rows(
    values: np.ndarray, weights: np.ndarray, mask: np.ndarray, probability: float
) -> np.ndarray:
    """Quantile of each row's weighted empirical distribution (elevation_mapping's definition).

    Equal values are merged (their weights add); the smallest value has probability 0 and the
    largest 1, the cumulative probability of value k is (W_k − w_0)/(W − w_0) with W_k the
    cumulative weight up to and including k; linear interpolation in between.
    """
    m, s = values.shape
    v = np.where(mask, values, np.inf)
    w = np.where(mask, weights, 0.0)
    order = np.argsort(v, axis=1, kind="stable")
    vs = np.take_along_axis(v, order, axis=1)
    ws = np.take_along_axis(w, order, axis=1)
    cum = np.cumsum(ws, axis=1)
    end_of_tie = np.ones((m, s), dtype=bool)
    end_of_tie[:, :-1] = vs[:, 1:] != vs[:, :-1]
    cols = np.arange(s)
    end = np.where(end_of_tie, cols, s - 1)
    end = np.minimum.accumulate(end[:, ::-1], axis=1)[:, ::-1]
    cum_tie = np.take_along_axis(cum, end, axis=1)
    w0 = cum_tie[:, :1]
    total = cum[:, -1:]
    denom = total - w0
    finite = np.isfinite(vs)
    with np.errstate(divide="ignore", invalid="ignore"):
        p = (cum_tie - w0) / denom
    p = np.where(finite, p, 2.0)
    single = ~(denom[:, 0] > 0)
    first = vs[:, 0]
    if probability <= 0.0:
        return first
    n_valid = finite.sum(axis=1)
    last = np.take_along_axis(vs, np.maximum(n_valid - 1, 0)[:, None], axis=1)[:, 0]
    if probability >= 1.0:
        return last
    up = np.argmax(p >= probability, axis=1)
    up = np.maximum(up, 1)
    low = up - 1
    rows = np.arange(m)
    v_up, v_low = vs[rows, up], vs[rows, low]
    p_up, p_low = p[rows, up], p[rows, low]
    with np.errstate(divide="ignore", invalid="ignore"):
        out = v_low + (probability - p_low) * (v_up - v_low) / (p_up - p_low)
    return np.where(single, first, out)


_Ellipses = tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray, np.ndarray, np.ndarray]
_Weights = tuple[np.ndarray, np.ndarray]  # (weight, inside) per offset (and cell)


def _ellipses(sx: np.ndarray, sy: np.ndarray, sxy: np.ndarray, resolution: float) -> _Ellipses:
    """Semi-axes, cos/sin of the rotation and standard deviations of the cells' ellipses."""
    if not sxy.any():  # axis-aligned (no xy covariance): skip the trigonometry
        x_major = sx >= sy
        lam_max = np.where(x_major, sx, sy)
        lam_min = np.where(x_major, sy, sx)
        cos_t = x_major.astype(np.float64)
        sin_t = 1.0 - cos_t
    else:
        half_trace = 0.5 * (sx + sy)
        root = np.sqrt((0.5 * (sx - sy)) ** 2 + sxy**2)
        lam_max = np.abs(half_trace + root)
        lam_min = np.abs(half_trace - root)
        theta = 0.5 * np.arctan2(2.0 * sxy, sx - sy)  # direction of the major axis
        cos_t, sin_t = np.cos(theta), np.sin(theta)
    extension = np.sqrt(2.0) * resolution
    sd1, sd2 = np.sqrt(lam_max), np.sqrt(lam_min)
    semi_a = UNCERTAINTY_FACTOR * sd1 + 0.5 * extension
    semi_b = UNCERTAINTY_FACTOR * sd2 + 0.5 * extension
    return semi_a, semi_b, cos_t, sin_t, sd1, sd2


def fuse_layers(
    elevation: np.ndarray,
    variance: np.ndarray,
    hvx: np.ndarray,
    hvy: np.ndarray,
    hvxy: np.ndarray,
    *,
    color: np.ndarray,
    resolution: float,
    target: np.ndarray | None = None,
    compute_variance: bool = False,
) -> FusedLayers:
    """Fuse unwrapped raw layers (shape (n0, n1)); ``target`` limits the cells to fuse."""
    n0, n1 = elevation.shape
    r = float(resolution)
    valid = np.isfinite(elevation) & np.isfinite(variance) & np.isfinite(hvx) & np.isfinite(hvy)
    centres = valid if target is None else valid & target
    out_e = np.full((n0, n1), np.nan, dtype=np.float32)
    out_u = out_e.copy()
    out_l = out_e.copy()
    out_c = np.full((n0, n1), np.nan, dtype=np.float32)
    out_v = out_e.copy() if compute_variance else None
    n_centres = int(np.count_nonzero(centres))
    result = FusedLayers(out_e, out_u, out_l, out_c, out_v, cells=n_centres)
    if n_centres == 0:
        return result
    np.copyto(out_c, color, where=centres)
    # boolean masks select in row-major order, the order of np.nonzero
    sx, sy, sxy = hvx[centres], hvy[centres], hvxy[centres]
    sxy[~np.isfinite(sxy)] = 0.0
    uniform = bool(sx.min() == sx.max() and sy.min() == sy.max() and sxy.min() == 0.0 == sxy.max())
    if uniform:  # the common case (e.g. every cell at the minimum): one ellipse for all
        sx, sy, sxy = sx[:1], sy[:1], sxy[:1]
    sx, sy, sxy = (a.astype(np.float64) for a in (sx, sy, sxy))
    semi_a, semi_b, cos_t, sin_t, sd1, sd2 = _ellipses(sx, sy, sxy, r)
    half_x = np.sqrt((semi_a * cos_t) ** 2 + (semi_b * sin_t) ** 2)
    half_y = np.sqrt((semi_a * sin_t) ** 2 + (semi_b * cos_t) ** 2)
    kx = np.minimum(np.floor(half_x / r + 1e-9).astype(np.int64), n0)
    ky = np.minimum(np.floor(half_y / r + 1e-9).astype(np.int64), n1)

    # padded copies so that neighbour lookups need no bounds checks (NaN = not valid)
    pad = int(max(kx.max(), ky.max()))
    width = n1 + 2 * pad
    sd = variance.astype(np.float64)
    np.maximum(sd, 0.0, out=sd)
    np.sqrt(sd, out=sd)
    sd *= 2.0
    elev = elevation.astype(np.float64)
    elev[~valid] = np.nan
    # float32 stacks (the storage precision, half the memory traffic of float64), written
    # straight into the padded grids: mean (0: not valid), μ − 2σ and μ + 2σ (NaN: not valid)
    shape = (n0 + 2 * pad, n1 + 2 * pad)
    inner = (slice(pad, pad + n0), slice(pad, pad + n1))
    grids = {
        "valid": np.pad(valid, pad, constant_values=False),
        "mean": np.zeros(shape, dtype=np.float32),
        "low": np.full(shape, np.nan, dtype=np.float32),
        "up": np.full(shape, np.nan, dtype=np.float32),
    }
    np.copyto(grids["mean"][inner], elev, where=valid, casting="same_kind")
    np.subtract(elev, sd, out=grids["low"][inner], casting="same_kind")
    np.add(elev, sd, out=grids["up"][inner], casting="same_kind")
    if compute_variance:
        grids["var"] = np.pad(np.where(valid, variance, np.nan), pad, constant_values=np.nan)
        grids["var"] = grids["var"].astype(np.float64)
    cell = _CellEllipses(semi_a, semi_b, cos_t, sin_t, sd1, sd2, sx, sy, sxy)
    if uniform:
        _fuse_uniform(int(kx[0]), int(ky[0]), centres, pad, cell, grids, r, result)
        return result
    ci, cj = np.nonzero(centres)
    padded = {name: g.ravel() for name, g in grids.items()}
    base = (ci + pad) * width + (cj + pad)
    group_key = kx * (n1 + 1) + ky
    if (group_key == group_key[0]).all():  # one ellipse size everywhere
        groups = [(int(group_key[0]), np.arange(len(group_key)))]
    else:
        keys, inverse = np.unique(group_key, return_inverse=True)
        groups = [(int(k), np.flatnonzero(inverse == g)) for g, k in enumerate(keys)]
    for key, members in groups:
        gx, gy = int(key // (n1 + 1)), int(key % (n1 + 1))
        di, dj = _offset_grid(gx, gy)
        offsets = di * width + dj
        chunk = max(1, CHUNK_ELEMENTS // len(di))
        for start in range(0, len(members), chunk):
            sel = members[start : start + chunk]
            weight, inside = _offset_weights(sel, -di * r, -dj * r, cell, r)
            offs = offsets
            if weight.shape[1] == 1 and not inside.all():  # drop offsets outside every ellipse
                keep = inside[:, 0]
                weight, offs = weight[keep], offs[keep]
            flat = offs[:, None] + base[None, sel]
            stacks = {name: padded[name][flat] for name in padded}
            _fuse_stacks(weight, stacks, (ci[sel], cj[sel]), result)
    return result


def _offset_grid(gx: int, gy: int) -> tuple[np.ndarray, np.ndarray]:
    """Row and column offsets of a (2gx + 1) × (2gy + 1) box, row-major."""
    di, dj = np.meshgrid(np.arange(-gx, gx + 1), np.arange(-gy, gy + 1), indexing="ij")
    return di.ravel(), dj.ravel()


def _fuse_uniform(  # noqa: PLR0917
    gx: int,
    gy: int,
    centres: np.ndarray,
    pad: int,
    cell: _CellEllipses,
    grids: dict[str, np.ndarray],
    r: float,
    result: FusedLayers,
) -> None:
    """Every centre has the same ellipse: stacks of shifted windows instead of gathers.

    Processed in blocks of whole rows; the centres of a block are its cells in row-major order
    (the order of np.nonzero), so the stacks equal those of the gathering path.
    """
    n0, n1 = centres.shape
    width = n1 + 2 * pad
    di, dj = _offset_grid(gx, gy)
    weight, inside = _offset_weights(np.zeros(1, dtype=np.int64), -di * r, -dj * r, cell, r)
    if not inside.all():  # drop offsets outside the ellipse
        keep = inside[:, 0]
        weight, di, dj = weight[keep], di[keep], dj[keep]
    rows = max(1, BLOCK_ELEMENTS // (len(di) * n1))
    for i0 in range(0, n0, rows):
        i1 = min(n0, i0 + rows)
        mask = centres[i0:i1]
        full = bool(mask.all())
        m = (i1 - i0) * n1 if full else int(np.count_nonzero(mask))
        if m == 0:
            continue
        stacks = {name: np.empty((len(di), m), dtype=g.dtype) for name, g in grids.items()}
        if full:
            for k in range(len(di)):
                a, b = pad + i0 + int(di[k]), pad + int(dj[k])
                for name, g in grids.items():
                    stacks[name][k] = g[a : a + i1 - i0, b : b + n1].ravel()
        else:
            ii, jj = np.nonzero(mask)
            base = (ii + (pad + i0)) * width + (jj + pad)
            for k in range(len(di)):
                idx = base + int(di[k] * width + dj[k])
                for name, g in grids.items():
                    np.take(g.ravel(), idx, out=stacks[name][k])
        if full:
            where = (slice(i0, i1), slice(None))
            _fuse_stacks(weight, stacks, where, result, shape=(i1 - i0, n1))
        else:
            _fuse_stacks(weight, stacks, (ii + i0, jj), result)


@dataclass
class _CellEllipses:
    """Per fused cell (or one for all): ellipse semi-axes, rotation, axis standard deviations
    and the horizontal covariance it came from."""

    semi_a: np.ndarray
    semi_b: np.ndarray
    cos_t: np.ndarray
    sin_t: np.ndarray
    sd1: np.ndarray
    sd2: np.ndarray
    sx: np.ndarray
    sy: np.ndarray
    sxy: np.ndarray


def _mass(lo: np.ndarray, hi: np.ndarray) -> np.ndarray:
    """Φ(hi) − Φ(lo) for lo ≤ hi."""
    return ndtr(hi) - ndtr(lo)


def _offset_weights(
    sel: np.ndarray, dx: np.ndarray, dy: np.ndarray, e: _CellEllipses, r: float
) -> _Weights:
    """Weights (0 outside the ellipse) of the offsets: (S, 1) when shared by all cells, else
    (S, M)."""
    shared = (
        np.all(e.sx[sel] == e.sx[sel[0]])
        and np.all(e.sy[sel] == e.sy[sel[0]])
        and np.all(e.sxy[sel] == e.sxy[sel[0]])
    )
    half = 0.5 * r
    if shared:
        cells = sel[:1]
        c = e.cos_t[None, cells]
        s = e.sin_t[None, cells]
        u = c * dx[:, None] + s * dy[:, None]
        v = -s * dx[:, None] + c * dy[:, None]
        inside = (u / e.semi_a[None, cells]) ** 2 + (v / e.semi_b[None, cells]) ** 2 <= 1.0
        au, av = np.abs(u), np.abs(v)
        s1 = e.sd1[None, cells]
        s2 = e.sd2[None, cells]
        p1 = _mass((au - half) / s1, (au + half) / s1)
        p2 = _mass((av - half) / s2, (av + half) / s2)
        weight = np.maximum(MINIMAL_WEIGHT, p1 * p2)
        return np.where(inside, weight, 0.0), inside
    if not e.sxy[sel].any():
        return _separable_weights(sel, dx, dy, e, r)
    # per-cell rotated ellipses; opposite offsets (±d) have the same |u|, |v| and weight
    half_idx, mirror = _half_offsets(dx, dy)
    c = e.cos_t[None, sel]
    s = e.sin_t[None, sel]
    hx, hy = dx[half_idx, None], dy[half_idx, None]
    u = np.abs(c * hx + s * hy)
    v = np.abs(hy * c - s * hx)
    inside = (u / e.semi_a[None, sel]) ** 2 + (v / e.semi_b[None, sel]) ** 2 <= 1.0
    # the normal CDF only where it is needed: inside the cell's ellipse (0 elsewhere)
    flat = np.flatnonzero(inside)
    cols = flat % inside.shape[1]
    au, av = np.take(u, flat), np.take(v, flat)
    s1 = np.take(e.sd1[sel], cols)
    s2 = np.take(e.sd2[sel], cols)
    w_in = _mass((au - half) / s1, (au + half) / s1)
    w_in *= _mass((av - half) / s2, (av + half) / s2)
    np.maximum(w_in, MINIMAL_WEIGHT, out=w_in)
    weight = np.zeros(inside.shape)
    np.put(weight, flat, w_in)
    return weight[mirror], inside[mirror]


def _half_offsets(dx: np.ndarray, dy: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Indices of one offset of each ± pair, and for every offset the index of its pair's."""
    key = np.round(np.stack([dx, dy], axis=1) / (np.abs(dx).max() + np.abs(dy).max() + 1.0), 12)
    canon = np.where((key[:, :1] > 0) | ((key[:, :1] == 0) & (key[:, 1:] >= 0)), key, -key)
    _, first, mirror = np.unique(canon, axis=0, return_index=True, return_inverse=True)
    return first, mirror.ravel()


def _separable_weights(
    sel: np.ndarray, dx: np.ndarray, dy: np.ndarray, e: _CellEllipses, r: float
) -> _Weights:
    """Axis-aligned ellipses: weight = p_x(|dx|)·p_y(|dy|), Φ evaluated once per distance."""
    half = 0.5 * r
    sdx = np.sqrt(e.sx[sel])[None, :]
    sdy = np.sqrt(e.sy[sel])[None, :]
    ext = 0.5 * np.sqrt(2.0) * r
    ux, ix = np.unique(np.abs(dx), return_inverse=True)
    uy, iy = np.unique(np.abs(dy), return_inverse=True)
    px = _mass((ux[:, None] - half) / sdx, (ux[:, None] + half) / sdx)
    py = _mass((uy[:, None] - half) / sdy, (uy[:, None] + half) / sdy)
    ax = UNCERTAINTY_FACTOR * sdx + ext
    ay = UNCERTAINTY_FACTOR * sdy + ext
    inside = (ux[ix][:, None] / ax) ** 2 + (uy[iy][:, None] / ay) ** 2 <= 1.0
    weight = np.maximum(MINIMAL_WEIGHT, px[ix] * py[iy])
    return np.where(inside, weight, 0.0), inside


def _fuse_stacks(
    weight: np.ndarray,
    stacks: dict[str, np.ndarray],
    where: tuple[Any, Any],
    result: FusedLayers,
    shape: tuple[int, int] | None = None,
) -> None:
    """Fuse cells from their (offsets S, cells M) stacks; write them to ``result[where]``.

    ``weight``: (S, 1) shared by all cells or (S, M) (0 outside a cell's ellipse); ``stacks``:
    the neighbours' ``valid`` flags, ``mean`` (0 where not valid), ``low``/``up`` (μ ∓ 2σ, NaN
    where not valid) and optionally ``var``. ``shape``: reshape of the outputs for a block write.
    """
    means = stacks["mean"]  # 0 where not valid
    valid = stacks["valid"]
    if weight.shape[1] > 1:
        # per-cell ellipses: a neighbour outside the cell's ellipse (weight 0) is no sample of
        # its distribution — it must not enter the bounds' ECDF (e.g. as its smallest value)
        outside = weight == 0.0
        if outside.any():
            valid = valid & ~outside
            for name in ("low", "up"):
                np.copyto(stacks[name], np.float32(np.nan), where=outside)
    w = np.multiply(valid, weight.astype(np.float32), dtype=np.float32)  # weight or 0
    total = w.sum(axis=0, dtype=np.float64)
    mean = (w * means).sum(axis=0, dtype=np.float64) / total
    lower = _tail_quantile(stacks["low"], w, valid, total, 0.01)
    upper = _tail_quantile(stacks["up"], w, valid, total, 0.99)
    outputs = [(result.elevation, mean), (result.lower_bound, lower), (result.upper_bound, upper)]
    if result.variance is not None:
        var = np.where(valid, stacks["var"], 0.0)
        second = (w * (var + means**2)).sum(axis=0) / total
        outputs.append((result.variance, np.maximum(second - mean**2, 0.0)))
    for layer, values in outputs:
        layer[where] = values if shape is None else values.reshape(shape)


_TAIL_STEPS = 3  # distinct values walked before the remaining columns are sorted


def _tail_quantile(
    values: np.ndarray,
    w: np.ndarray,
    valid: np.ndarray,
    total: np.ndarray,
    prob: float,
) -> np.ndarray:
    """Weighted-ECDF quantile of (S, M) columns for a probability in a tail (1 %, 99 %).

    Walks the distinct values from the near end (smallest for the lower tail, largest for the
    upper) with their merged weights until the cumulative probability crosses ``prob``, then
    interpolates linearly — the same result as sorting (elevation_mapping's definition), in a few
    masked min/max passes. Invalid entries are NaN in ``values`` and 0 in ``w``: ``fmin``/``fmax``
    and the comparisons leave them out, so no cleaned copy of the stack is made.
    """
    lower = prob < 0.5
    smallest = np.fmin.reduce(values, axis=0)  # NaN-ignoring; the centre is always valid
    w_min = (w * (values == smallest)).sum(axis=0)  # weight of the smallest value (probability 0)
    denom = total - w_min
    m = values.shape[1]
    out = np.empty(m)
    cols = np.arange(m)
    v = values
    if lower:
        prev, p_prev, cum = smallest, np.zeros(m), np.zeros(m)
    else:
        prev = np.fmax.reduce(values, axis=0)
        p_prev = np.ones(m)
        cum = (w * (values == prev)).sum(axis=0)  # weight at and above ``prev``
    with np.errstate(divide="ignore", invalid="ignore"):
        for _ in range(_TAIL_STEPS):
            nxt = _next_value(v, prev, lower)
            single = ~np.isfinite(nxt)  # no further value: the quantile is ``prev``
            w_next = (w * (v == nxt)).sum(axis=0)
            if lower:
                p_next = (cum + w_next) / denom
                hit = p_next >= prob
                q = prev + (prob - p_prev) * (nxt - prev) / (p_next - p_prev)
            else:
                p_next = 1.0 - cum / denom  # probability of ``nxt``
                hit = p_next < prob
                q = nxt + (prob - p_next) * (prev - nxt) / (p_prev - p_next)
            q = np.where(single, prev, q)
            done = hit | single
            if done.all():
                out[cols] = q
                break
            out[cols[done]] = q[done]
            keep = ~done
            cols, v, w = cols[keep], v[:, keep], w[:, keep]
            denom = denom[keep]
            cum = cum[keep] + w_next[keep]
            prev, p_prev = nxt[keep], p_next[keep]
        else:
            # many small weights near the tail: sort what is left
            out[cols] = _packed_quantile(values[:, cols], w, valid[:, cols], prob)
    return out


_NAN_BITS = np.uint32(0x7FC00000)  # OR-ed into any float32: a NaN


def _next_value(v: np.ndarray, prev: np.ndarray, lower: bool) -> np.ndarray:
    """Per column the smallest value above ``prev`` (largest below it for the upper tail).

    NaN entries (invalid) are ignored; NaN when there is none. The entries at or beyond
    ``prev`` are turned into NaN bit patterns (no select pass) and ``fmin``/``fmax`` skip them.
    """
    if v.dtype != np.float32:
        return (
            np.where(v > prev, v, np.inf).min(axis=0)
            if lower
            else np.where(v < prev, v, -np.inf).max(axis=0)
        )
    passed = v <= prev if lower else v >= prev
    bits = passed.astype(np.uint32)
    bits *= _NAN_BITS
    bits |= v.view(np.uint32)
    return (np.fmin if lower else np.fmax).reduce(bits.view(np.float32), axis=0)


_VALUE_BITS = 42


def _packed_quantile(
    values: np.ndarray,
    w: np.ndarray,
    valid: np.ndarray,
    prob: float,
) -> np.ndarray:
    """weighted_quantile_rows for (S, M) columns, sorting integer keys with the row packed in.

    Values are quantized to (max − min)/2^42 (~1e-13 of the range), which only matters for
    ties.
    """
    s, m = values.shape
    bits = max(1, int(s - 1).bit_length())
    vmin = float(np.nanmin(values))
    span = float(np.nanmax(values)) - vmin
    if span == 0.0:
        return np.full(m, vmin)
    scale = float(2**_VALUE_BITS - 1) / span
    rows = np.arange(s, dtype=np.int64)
    vq = values.T.astype(np.float64) - vmin  # (M, S): numpy sorts contiguous rows fastest
    vq *= scale
    np.copyto(vq, 0.0, where=~valid.T)  # NaN (invalid neighbours) cannot be cast to integers
    key = vq.astype(np.int64)
    # invalid entries sort last, each with its own value so that they never tie
    np.copyto(key, (2**_VALUE_BITS + rows)[None, :], where=~valid.T)
    key <<= bits
    key |= rows[None, :]
    key.sort(axis=1)
    key = np.ascontiguousarray(key.T)  # back to (S, M)
    src = key & (2**bits - 1)
    key >>= bits
    ws = np.take_along_axis(w, src, axis=0)
    cum = np.cumsum(ws, axis=0)
    ties = key[1:] == key[:-1]
    if ties.any():  # equal values merge: each takes the cumulative weight of the last
        end_of_tie = np.ones((s, m), dtype=bool)
        end_of_tie[:-1] = ~ties
        end = np.where(end_of_tie, np.arange(s)[:, None], s - 1)
        end = np.minimum.accumulate(end[::-1], axis=0)[::-1]
        cum = np.take_along_axis(cum, end, axis=0)
    w0 = cum[0].copy()
    denom = cum[-1] - w0
    cum -= w0
    target = prob * denom
    up = np.zeros(m, dtype=np.int64)
    for k in range(s):  # first k with cum ≥ target = how many are below (cum is sorted)
        up += cum[k] < target
    np.clip(up, 1, s - 1, out=up)
    cols = np.arange(m)
    with np.errstate(divide="ignore", invalid="ignore"):
        p_up = cum[up, cols] / denom
        p_low = cum[up - 1, cols] / denom
        v_up = vmin + key[up, cols] / scale
        v_low = vmin + key[up - 1, cols] / scale
        out = v_low + (prob - p_low) * (v_up - v_low) / (p_up - p_low)
    single = ~(denom > 0)
    return np.where(single, vmin + key[0] / scale, out)
