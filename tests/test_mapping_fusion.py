"""Fusion: normal-CDF weights in the 2σ ellipse, weighted 1 %/99 % quantile bounds."""

from __future__ import annotations

import bisect
import math

import numpy as np
import pytest

from gridmap.mapping.fusion import fuse_layers, weighted_quantile_rows

R = 0.01
MIN_HV = (R / 2) ** 2


def _phi(x: float) -> float:
    return 0.5 * (1.0 + math.erf(x / math.sqrt(2.0)))


def _arrays(n0=7, n1=7, *, elevation=0.0, variance=1e-4, hv=MIN_HV, hvxy=0.0):
    shape = (n0, n1)
    return {
        "elevation": np.full(shape, elevation, dtype=np.float32),
        "variance": np.full(shape, variance, dtype=np.float32),
        "hvx": np.full(shape, hv, dtype=np.float32),
        "hvy": np.full(shape, hv, dtype=np.float32),
        "hvxy": np.full(shape, hvxy, dtype=np.float32),
        "color": np.zeros(shape, dtype=np.float32),
    }


def _fuse(a, target=None, compute_variance=False):
    return fuse_layers(
        a["elevation"],
        a["variance"],
        a["hvx"],
        a["hvy"],
        a["hvxy"],
        color=a["color"],
        resolution=R,
        target=target,
        compute_variance=compute_variance,
    )


def test_three_by_three_weights_at_minimum_horizontal_variance():
    # σ = r/2: a cell's mass along one axis is Φ(1) − Φ(−1) for the centre and Φ(3) − Φ(1)
    # for a neighbour; the ellipse (semi-axis 2.486·σ + r/√2 = 1.95 r) holds the 3×3 block.
    centre_1d = _phi(1) - _phi(-1)
    side_1d = _phi(3) - _phi(1)
    total = (centre_1d + 2 * side_1d) ** 2
    w_centre = centre_1d**2 / total
    w_edge = centre_1d * side_1d / total
    w_corner = side_1d**2 / total
    assert (round(w_centre, 4), round(w_edge, 4), round(w_corner, 4)) == (0.4686, 0.1080, 0.0249)
    for (di, dj), expected in (
        ((0, 0), w_centre),
        ((1, 0), w_edge),
        ((0, -1), w_edge),
        ((1, 1), w_corner),
    ):
        a = _arrays()
        a["elevation"][3 + di, 3 + dj] = 1.0  # indicator: the fused centre is that cell's weight
        fused = _fuse(a)
        assert fused.elevation[3, 3] == pytest.approx(expected, abs=1e-6)
    # a cell two away is outside the ellipse
    a = _arrays()
    a["elevation"][5, 3] = 1.0
    assert _fuse(a).elevation[3, 3] == pytest.approx(0.0, abs=1e-7)


class _ReferenceECDF:
    """elevation_mapping's WeightedEmpiricalCumulativeDistributionFunction, literally."""

    def __init__(self):
        self.data: dict[float, float] = {}

    def add(self, value, weight):
        self.data[value] = self.data.get(value, 0.0) + weight

    def quantile(self, p):
        keys = sorted(self.data)
        if len(keys) == 1:
            return keys[0]
        total = sum(self.data.values())
        cum = -self.data[keys[0]]
        adapted = total - self.data[keys[0]]
        probs = []
        for k in keys:
            cum += self.data[k]
            probs.append(cum / adapted)
        if p <= 0:
            return keys[0]
        if p >= 1:
            return keys[-1]
        up = bisect.bisect_left(probs, p)
        low = up - 1
        return keys[low] + (p - probs[low]) * (keys[up] - keys[low]) / (probs[up] - probs[low])


def test_weighted_quantile_matches_the_original_class():
    rng = np.random.default_rng(3)
    values = np.round(rng.normal(size=(200, 9)), 1)  # rounding creates ties
    weights = rng.uniform(0.01, 1.0, size=(200, 9))
    mask = rng.random((200, 9)) < 0.8
    mask[:, 0] = True
    for prob in (0.01, 0.5, 0.99):
        got = weighted_quantile_rows(values, weights, mask, prob)
        for k in range(200):
            ref = _ReferenceECDF()
            for v, w, m in zip(values[k], weights[k], mask[k], strict=True):
                if m:
                    ref.add(float(v), float(w))
            assert got[k] == pytest.approx(ref.quantile(prob), abs=1e-12), (k, prob)


def test_bounds_of_an_isolated_cell_are_two_sigma():
    a = _arrays(elevation=np.nan)
    a["elevation"][3, 3] = 0.5
    fused = _fuse(a)
    assert fused.elevation[3, 3] == pytest.approx(0.5)
    assert fused.lower_bound[3, 3] == pytest.approx(0.5 - 2 * 0.01)
    assert fused.upper_bound[3, 3] == pytest.approx(0.5 + 2 * 0.01)
    assert np.isnan(fused.elevation[0, 0])


def test_fused_variance_formula():
    a = _arrays()
    a["elevation"][3, 4] = 0.1
    fused = _fuse(a, compute_variance=True)
    # Σw(σ² + μ²)/Σw − μ̄² with the edge weight w_e and μ = 0.1 at one neighbour
    w_e = fused.elevation[3, 3] / 0.1
    expected = 1e-4 + w_e * 0.01 - (w_e * 0.1) ** 2
    assert fused.variance[3, 3] == pytest.approx(expected, rel=1e-5)


def _brute_force(a, r=R):
    """Per-cell loops over the whole map with the same definitions (vectorized = scalar)."""
    from scipy.special import ndtr

    e, var = a["elevation"], a["variance"]
    n0, n1 = e.shape
    out = np.full((n0, n1), np.nan)
    for i in range(n0):
        for j in range(n1):
            if not np.isfinite(e[i, j]):
                continue
            sx, sy, sxy = (float(a[k][i, j]) for k in ("hvx", "hvy", "hvxy"))
            w_, v_ = np.linalg.eigh(np.array([[sx, sxy], [sxy, sy]]))
            lam_min, lam_max = abs(w_[0]), abs(w_[1])
            th = math.atan2(v_[1, 1], v_[0, 1])
            sa = 2.486 * math.sqrt(lam_max) + r / math.sqrt(2)
            sb = 2.486 * math.sqrt(lam_min) + r / math.sqrt(2)
            num = den = 0.0
            for k in range(n0):
                for m in range(n1):
                    if not np.isfinite(e[k, m]):
                        continue
                    dx, dy = -(k - i) * r, -(m - j) * r
                    u = math.cos(th) * dx + math.sin(th) * dy
                    v = -math.sin(th) * dx + math.cos(th) * dy
                    if (u / sa) ** 2 + (v / sb) ** 2 > 1:
                        continue
                    s1, s2 = math.sqrt(lam_max), math.sqrt(lam_min)
                    p1 = ndtr((abs(u) + r / 2) / s1) - ndtr((abs(u) - r / 2) / s1)
                    p2 = ndtr((abs(v) + r / 2) / s2) - ndtr((abs(v) - r / 2) / s2)
                    w = max(2 * np.finfo(np.float32).eps, p1 * p2)
                    num += w * e[k, m]
                    den += w
            out[i, j] = num / den
    del var
    return out


def test_rotated_ellipses_vectorized_equals_per_cell_loops():
    rng = np.random.default_rng(8)
    a = _arrays(n0=9, n1=8)
    a["elevation"][:] = rng.normal(0, 0.01, (9, 8))
    a["elevation"][rng.random((9, 8)) < 0.15] = np.nan
    a["hvx"][:] = rng.uniform(MIN_HV, 4e-4, (9, 8))
    a["hvy"][:] = rng.uniform(MIN_HV, 4e-4, (9, 8))
    a["hvxy"][:] = rng.uniform(-0.8, 0.8, (9, 8)) * np.sqrt(a["hvx"] * a["hvy"])
    got = _fuse(a).elevation
    ref = _brute_force(a)
    assert np.allclose(got, ref, atol=1e-6, equal_nan=True)


def test_target_region_equals_the_whole_map_there():
    rng = np.random.default_rng(9)
    a = _arrays(n0=12, n1=10)
    a["elevation"][:] = rng.normal(0, 0.02, (12, 10))
    a["hvx"][:] = rng.uniform(MIN_HV, 1e-3, (12, 10))
    whole = _fuse(a)
    target = np.zeros((12, 10), dtype=bool)
    target[3:8, 2:6] = True
    part = _fuse(a, target=target)
    assert np.array_equal(part.elevation[target], whole.elevation[target])
    assert np.array_equal(part.upper_bound[target], whole.upper_bound[target])
    assert np.isnan(part.elevation[~target]).all()


@pytest.mark.filterwarnings("error::RuntimeWarning")  # no NaN cast to integer keys
@pytest.mark.parametrize("tail_steps", [0, 1, 3])
def test_bounds_match_the_original_ecdf_on_a_random_map(tail_steps, monkeypatch):
    """Lower/upper bounds of the vectorized fusion = per-cell ECDF quantiles (reference class).

    ``tail_steps`` 0 sends every cell through the sorting path, 1 and 3 mix both paths.
    """
    from scipy.special import ndtr

    from gridmap.mapping import fusion

    monkeypatch.setattr(fusion, "_TAIL_STEPS", tail_steps)

    rng = np.random.default_rng(12)
    a = _arrays(n0=8, n1=9)
    a["elevation"][:] = np.round(rng.normal(0, 0.01, (8, 9)), 3)  # rounding: some ties
    a["variance"][:] = rng.uniform(1e-5, 1e-4, (8, 9))
    a["elevation"][rng.random((8, 9)) < 0.1] = np.nan
    a["hvx"][:] = rng.choice([MIN_HV, 2e-4], (8, 9))
    fused = _fuse(a)
    e, sd = a["elevation"].astype(np.float64), np.sqrt(a["variance"].astype(np.float64))
    for i, j in zip(*np.nonzero(np.isfinite(e)), strict=True):
        s1, s2 = math.sqrt(a["hvx"][i, j]), math.sqrt(a["hvy"][i, j])
        if s1 < s2:
            s1, s2 = s2, s1  # major axis first (xy = 0: the axes are x and y)
        major_x = a["hvx"][i, j] >= a["hvy"][i, j]
        sa, sb = 2.486 * s1 + R / math.sqrt(2), 2.486 * s2 + R / math.sqrt(2)
        low, up = _ReferenceECDF(), _ReferenceECDF()
        for k in range(8):
            for m in range(9):
                if not np.isfinite(e[k, m]):
                    continue
                dx, dy = abs(k - i) * R, abs(m - j) * R
                u, v = (dx, dy) if major_x else (dy, dx)
                if (u / sa) ** 2 + (v / sb) ** 2 > 1:
                    continue
                w = (ndtr((u + R / 2) / s1) - ndtr((u - R / 2) / s1)) * (
                    ndtr((v + R / 2) / s2) - ndtr((v - R / 2) / s2)
                )
                w = max(w, 2 * float(np.finfo(np.float32).eps))
                low.add(e[k, m] - 2 * sd[k, m], w)
                up.add(e[k, m] + 2 * sd[k, m], w)
        assert fused.lower_bound[i, j] == pytest.approx(low.quantile(0.01), abs=1e-6)
        assert fused.upper_bound[i, j] == pytest.approx(up.quantile(0.99), abs=1e-6)


def _brute_force_bounds(a, r=R):
    """Per-cell ECDF bounds over the cells inside each cell's own (rotated) ellipse."""
    from scipy.special import ndtr

    e, var = a["elevation"].astype(np.float64), a["variance"].astype(np.float64)
    n0, n1 = e.shape
    lower, upper = np.full((n0, n1), np.nan), np.full((n0, n1), np.nan)
    for i, j in zip(*np.nonzero(np.isfinite(e)), strict=True):
        sx, sy, sxy = (float(a[k][i, j]) for k in ("hvx", "hvy", "hvxy"))
        w_, v_ = np.linalg.eigh(np.array([[sx, sxy], [sxy, sy]]))
        s1, s2 = math.sqrt(abs(w_[1])), math.sqrt(abs(w_[0]))
        th = math.atan2(v_[1, 1], v_[0, 1])
        sa, sb = 2.486 * s1 + r / math.sqrt(2), 2.486 * s2 + r / math.sqrt(2)
        low, up = _ReferenceECDF(), _ReferenceECDF()
        for k, m in zip(*np.nonzero(np.isfinite(e)), strict=True):
            dx, dy = -(k - i) * r, -(m - j) * r
            u = math.cos(th) * dx + math.sin(th) * dy
            v = -math.sin(th) * dx + math.cos(th) * dy
            if (u / sa) ** 2 + (v / sb) ** 2 > 1:
                continue  # outside the ellipse: not a sample of this cell's distribution
            p1 = ndtr((abs(u) + r / 2) / s1) - ndtr((abs(u) - r / 2) / s1)
            p2 = ndtr((abs(v) + r / 2) / s2) - ndtr((abs(v) - r / 2) / s2)
            w = max(2 * float(np.finfo(np.float32).eps), p1 * p2)
            low.add(e[k, m] - 2 * math.sqrt(var[k, m]), w)
            up.add(e[k, m] + 2 * math.sqrt(var[k, m]), w)
        lower[i, j], upper[i, j] = low.quantile(0.01), up.quantile(0.99)
    return lower, upper


def test_rotated_ellipse_bounds_match_the_original_ecdf():
    """Per-cell ellipses (as after motion updates): neighbours outside a cell's own ellipse but
    inside its group's bounding box must not enter that cell's bounds."""
    rng = np.random.default_rng(8)
    a = _arrays(n0=12, n1=11)
    a["elevation"][:] = rng.normal(0, 0.01, (12, 11))
    a["variance"][:] = rng.uniform(1e-5, 1e-4, (12, 11))
    a["elevation"][rng.random((12, 11)) < 0.15] = np.nan
    a["hvx"][:] = rng.uniform(MIN_HV, 4e-4, (12, 11))
    a["hvy"][:] = rng.uniform(MIN_HV, 4e-4, (12, 11))
    a["hvxy"][:] = rng.uniform(-0.8, 0.8, (12, 11)) * np.sqrt(a["hvx"] * a["hvy"])
    fused = _fuse(a)
    lower, upper = _brute_force_bounds(a)
    assert np.array_equal(np.isnan(fused.lower_bound), np.isnan(lower))
    assert np.allclose(fused.lower_bound, lower, atol=1e-7, equal_nan=True)
    assert np.allclose(fused.upper_bound, upper, atol=1e-7, equal_nan=True)
    # axis-aligned per-cell ellipses (the separable path) as well
    a["hvxy"][:] = 0.0
    fused = _fuse(a)
    lower, upper = _brute_force_bounds(a)
    assert np.allclose(fused.lower_bound, lower, atol=1e-7, equal_nan=True)
    assert np.allclose(fused.upper_bound, upper, atol=1e-7, equal_nan=True)
