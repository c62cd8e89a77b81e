"""Conformance with grid_map_core's EigenPluginsTest.cpp.

grid_map adds NaN-ignoring reductions to Eigen matrices (numberOfFinites, sumOfFinites,
meanOfFinites, minCoeffOfFinites, maxCoeffOfFinites) and a NaN-keeping Clamp functor. Our
counterparts live in the filter expression language (EigenLab's names, gridmap.filters.
expression); the matrices and expected values are those of the C++ test.
"""

from __future__ import annotations

import numpy as np

from gridmap.filters.expression import evaluate

RNG = np.random.default_rng(3)


def _value(text, matrix):
    return float(np.asarray(evaluate(text, {"m": matrix})).reshape(-1)[0])


def test_number_of_finites():
    m = np.ones((3, 3), dtype=np.float32)
    m[0, 0] = m[1, 0] = np.nan
    assert _value("numberOfFinites(m)", m) == 7
    assert _value("numberOfFinites(m)", np.ones((13, 10))) == 130
    m3 = np.full((13, 10), np.nan)
    m3[:, 3] = 0.0
    assert _value("numberOfFinites(m)", m3) == 13


def test_sum_of_finites():
    m = RNG.uniform(-1.0, 1.0, size=(7, 18))
    assert abs(_value("sumOfFinites(m)", m) - m.sum()) <= 1e-10
    finite_sum = m.sum() - m[0, 0] - m[1, 2] - m[3, 6] - m[6, 12]
    m[0, 0] = m[1, 2] = m[3, 6] = m[6, 12] = np.nan
    assert abs(_value("sumOfFinites(m)", m) - finite_sum) <= 1e-10
    m[:] = np.nan
    m[5, 7] = 1.0
    assert abs(_value("sumOfFinites(m)", m) - 1.0) <= 1e-10


def test_sum_of_finites_all_nan_is_nan():
    m = np.full((7, 18), np.nan)
    assert np.isnan(_value("sumOfFinites(m)", m))


def test_number_of_finites_does_not_count_infinities():
    # grid_map's DenseBasePlugin counts (a == a), i.e. also +-inf (3 here); we count finite
    # values only, so meanOfFinites stays a mean of finite values (docs/divergences.md).
    m = np.array([[1.0, np.inf], [-np.inf, np.nan]])
    assert _value("numberOfFinites(m)", m) == 1
    assert _value("meanOfFinites(m)", m) == 1.0


def test_mean_of_finites():
    m = np.ones((3, 3), dtype=np.float32)
    m[0, 0] = m[1, 1] = np.nan
    assert _value("meanOfFinites(m)", m) == 1.0
    m2 = RNG.uniform(-1.0, 1.0, size=(13, 10))
    assert abs(_value("meanOfFinites(m)", m2) - m2.mean()) <= 1e-10


def test_min_of_finites():
    m = RNG.uniform(-1.0, 1.0, size=(7, 18))
    smallest = m.min()
    assert abs(_value("minOfFinites(m)", m) - smallest) <= 1e-10
    i, j = np.unravel_index(m.argmax(), m.shape)
    m[i, j] = np.nan
    assert abs(_value("minOfFinites(m)", m) - smallest) <= 1e-10
    m[:] = np.nan
    assert np.isnan(_value("minOfFinites(m)", m))
    m[i, j] = -1.0
    assert _value("minOfFinites(m)", m) == -1.0


def test_max_of_finites():
    m = RNG.uniform(-1.0, 1.0, size=(7, 18))
    largest = m.max()
    assert abs(_value("maxOfFinites(m)", m) - largest) <= 1e-10
    i, j = np.unravel_index(m.argmin(), m.shape)
    m[i, j] = np.nan
    assert abs(_value("maxOfFinites(m)", m) - largest) <= 1e-10
    m[:] = np.nan
    assert np.isnan(_value("maxOfFinites(m)", m))
    m[i, j] = -1.0
    assert _value("maxOfFinites(m)", m) == -1.0


def test_clamp_keeps_nan():
    # grid_map::Clamp<float>(2.1, 7.0) applied to [1..9] laid out column by column; the
    # expression language spells it cwiseMax(cwiseMin(m, upper), lower).
    m = np.arange(1.0, 10.0, dtype=np.float32).reshape(3, 3, order="F")
    m[1, 1] = np.nan
    out = np.asarray(evaluate("cwiseMax(cwiseMin(m, 7.0), 2.1)", {"m": m}))
    assert abs(out[0, 0] - 2.1) <= 1e-6
    assert abs(out[1, 0] - 2.1) <= 1e-6
    assert abs(out[2, 0] - 3.0) <= 1e-7
    assert np.isnan(out[1, 1])
    assert abs(out[2, 2] - 7.0) <= 1e-7
