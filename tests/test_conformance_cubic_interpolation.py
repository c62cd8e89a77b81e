"""Conformance with grid_map_core's CubicConvolutionInterpolationTest.cpp and
CubicInterpolationTest.cpp (and their helpers in test_helpers.cpp).

Each C++ test samples an analytic surface f(x, y) at the cell centres of a map, draws random
query points that stay three cells away from the edges, and requires the interpolated value to
be within 1e-3 of f. The surfaces, map geometries, point counts and tolerance are grid_map's;
the random parameters come from numpy with fixed seeds (the C++ test seeds from rand()).
"""

from __future__ import annotations

import numpy as np
import pytest

from gridmap import GridMap

TOLERANCE = 1e-3  # grid_map_test::maxAbsErrorValue
SEEDS = (0, 1, 2)


def _flat(rng):
    return lambda x, y: np.zeros_like(x)


def _rational(rng):
    x0, y0 = rng.uniform(-3.0, 3.0, size=2)
    s = rng.uniform(1.0, 20.0)
    return lambda x, y: s / (1.0 + (x - x0) ** 2 + (y - y0) ** 2)


def _saddle(rng):
    return lambda x, y: x * x - y * y


def _second_order_poly(rng):
    return lambda x, y: -x * x - y * y + 2.0 * x * y + x * x * y * y


def _sine(rng):
    w1, w2, w3, w4 = rng.uniform(0.1, 4.0, size=4)
    return lambda x, y: np.cos(w1 * x) + np.sin(w2 * y) + np.cos(w3 * x) + np.sin(w4 * y)


def _tanh(rng):
    s = rng.uniform(0.1, 2.0)

    def f(x, y):
        e = np.exp(2.0 * s * x)
        return (e - 1.0) / (e + 1.0)

    return f


def _gaussian(rng):
    params = [
        (*rng.uniform(-4.0, 4.0, size=2), *rng.uniform(0.1, 3.0, size=2), rng.uniform(-3.0, 3.0))
        for _ in range(3)
    ]

    def f(x, y):
        total = np.zeros_like(x)
        for x0, y0, var_x, var_y, s in params:
            total += s * np.exp(-((x - x0) ** 2) / (2.0 * var_x) - (y - y0) ** 2 / (2.0 * var_y))
        return total

    return f


# (world, map length, resolution, number of query points), as in the C++ tests
WORLDS = {
    "flat": (_flat, 2.0, 0.1, 100),
    "rational": (_rational, 3.0, 0.01, 1000),
    "saddle": (_saddle, 3.0, 0.1, 1000),
    "second_order_poly": (_second_order_poly, 3.0, 0.1, 1000),
    "sine": (_sine, 3.0, 0.01, 1000),
    "tanh": (_tanh, 2.5, 0.02, 1000),
    "gaussian": (_gaussian, 3.0, 0.02, 1000),
}


def _world_map(make, length, resolution, seed):
    rng = np.random.default_rng(seed)
    f = make(rng)
    m = GridMap()
    m.set_geometry((length, length), resolution, (0.0, 0.0))
    m.add("test", 0.0)
    m.frame_id = "map"
    x, y = m.cell_positions()
    m["test"][:] = f(x, y)
    return m, f, rng


def _query_points(m, rng, count):
    half = m.length / 2.0 - 3.0 * m.resolution  # stay away from the edges
    return np.column_stack(
        [rng.uniform(-half[0], half[0], size=count), rng.uniform(-half[1], half[1], size=count)]
    )


@pytest.mark.parametrize("method", ["cubic_convolution", "cubic"])
@pytest.mark.parametrize("world", list(WORLDS))
@pytest.mark.parametrize("seed", SEEDS)
def test_interpolates_analytic_world(world, method, seed):
    make, length, resolution, count = WORLDS[world]
    m, f, rng = _world_map(make, length, resolution, seed)
    points = _query_points(m, rng, count)
    truth = f(points[:, 0], points[:, 1])
    got = m.at_positions("test", points, method=method)
    error = np.abs(got - truth)
    assert np.all(error <= TOLERANCE), f"max error {error.max():.2e} at {points[error.argmax()]}"


@pytest.mark.parametrize("method", ["cubic_convolution", "cubic"])
def test_scalar_form_matches_on_a_sample(method):
    # The C++ tests call atPosition one point at a time; check that form too on a few points.
    make, length, resolution, _ = WORLDS["sine"]
    m, f, rng = _world_map(make, length, resolution, 11)
    for point in _query_points(m, rng, 25):
        value = m.at_position("test", point, method=method)
        assert abs(value - f(point[0], point[1])) <= TOLERANCE
