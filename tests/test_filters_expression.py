"""The EigenLab expression language: hand-computed values, EigenLab's precedence rules, batched
evaluation equal to one-by-one evaluation, errors, and that nothing reaches Python's eval."""

from __future__ import annotations

import math
import re

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from gridmap.filters.expression import Expression, ExpressionError, evaluate

A = np.array([[1.0, 2.0], [3.0, 4.0]])
H = np.array([[1.0, math.nan], [3.0, 5.0]])


@pytest.mark.parametrize(
    ("text", "expected"),
    [
        ("1 + 2 * 3", [[7]]),
        ("(1 + 2) * 3", [[9]]),
        ("2 ^ 3 ^ 2", [[64]]),  # left to right, as EigenLab
        ("-2 ^ 2", [[4]]),  # EigenLab negates before powers
        ("2 ^ -1", [[0.5]]),
        ("8 / 2 / 2", [[2]]),
        ("a + 1", [[2, 3], [4, 5]]),
        ("1 - a", [[0, -1], [-2, -3]]),
        ("a .* a", [[1, 4], [9, 16]]),
        ("a * a", [[7, 10], [15, 22]]),
        ("a ^ 2", [[7, 10], [15, 22]]),
        ("a .^ 2", [[1, 4], [9, 16]]),
        ("a ./ [2, 4; 6, 8]", [[0.5, 0.5], [0.5, 0.5]]),
        ("[1, 2; 3, 4] * [1; 1]", [[3], [7]]),
        ("[a, a]", [[1, 2, 1, 2], [3, 4, 3, 4]]),
        ("transpose(a)", [[1, 3], [2, 4]]),
        ("sum(a)", [[10]]),
        ("mean(a)", [[2.5]]),
        ("prod(a)", [[24]]),
        ("min(a)", [[1]]),
        ("max(a)", [[4]]),
        ("min(a, 0)", [[1, 2]]),
        ("max(a, 1)", [[2], [4]]),
        ("sum(a, 0)", [[4, 6]]),
        ("mean(a, 1)", [[1.5], [3.5]]),
        ("absmax([-5, 3])", [[-5]]),
        ("trace(a)", [[5]]),
        ("norm([3, 4])", [[5]]),
        ("size(a, 0) + size(a, 1)", [[4]]),
        ("cwiseMin(a, 2.5)", [[1, 2], [2.5, 2.5]]),
        ("cwiseMax(a, [4, 3; 2, 1])", [[4, 3], [3, 4]]),
        ("meanOfFinites(h)", [[3]]),
        ("sumOfFinites(h)", [[9]]),
        ("minOfFinites(h) + maxOfFinites(h)", [[6]]),
        ("numberOfFinites(h)", [[3]]),
        ("square(3) + sqrt(16) + abs(-1)", [[14]]),
        ("log(exp(2)) + log10(100)", [[4]]),
        ("round(2.5) + round(-2.5) + floor(1.7) + ceil(1.2)", [[3]]),
        ("sin(0) + cos(0) + tan(0) + asin(0) + acos(1) + atan(0)", [[1]]),
        ("a > 2", [[0, 0], [1, 1]]),
        ("(a <= 2) + (a == 3) * 10 + (a != 4) * 100", [[101, 101], [110, 0]]),
        ("eye(2) + ones(2) + zeros(2, 2)", [[2, 1], [1, 2]]),
        (".5 + 1e-1 + 2.", [[2.6]]),
        ("2.*a", [[2, 4], [6, 8]]),
        ("pi", [[math.pi]]),
    ],
)
def test_values(text, expected):
    np.testing.assert_allclose(evaluate(text, {"a": A, "h": H}), expected, rtol=1e-12)


def test_cwise_max_keeps_nan_of_first_argument_like_std_max():
    out = evaluate("cwiseMax(h, 2.0)", {"h": H})
    assert math.isnan(out[0, 1])
    np.testing.assert_array_equal(out[[0, 1, 1], [0, 0, 1]], [2.0, 3.0, 5.0])


def test_min_propagates_nan_but_min_of_finites_does_not():
    assert math.isnan(evaluate("min(h)", {"h": H})[0, 0])
    assert evaluate("minOfFinites(h)", {"h": H})[0, 0] == 1.0
    assert math.isnan(evaluate("meanOfFinites(h)", {"h": np.full((2, 2), np.nan)})[0, 0])


@settings(max_examples=40, deadline=None)
@given(
    st.integers(1, 6),
    st.lists(st.floats(-10, 10) | st.just(math.nan), min_size=9, max_size=9),
)
def test_batched_evaluation_equals_one_by_one(batch, values):
    windows = (
        np.array(values, dtype=np.float64).reshape(1, 3, 3) * np.arange(1, batch + 1)[:, None, None]
    )
    expression = Expression(
        "sqrt(sumOfFinites(square(w - meanOfFinites(w))) ./ numberOfFinites(w))"
        " + sumOfFinites([0,1,0;1,-4,1;0,1,0] .* w) + sum(transpose(w) * [1;1;1])"
    )
    together = expression.evaluate({"w": windows})
    for k in range(batch):
        alone = expression.evaluate({"w": windows[k]})
        np.testing.assert_allclose(together[k], alone, rtol=1e-12, equal_nan=True)


@pytest.mark.parametrize(
    ("text", "message"),
    [
        ("", "empty expression"),
        ("1 +", "end of expression"),
        ("(1", "expected ')'"),
        ("foo(1)", "unknown function 'foo'; did you mean floor"),
        ("meanOfFinite(a)", "did you mean meanOfFinites"),
        ("a(1)", "indexing a layer"),
        ("[1, 2; 3]", "inconsistent sizes"),
        ("a * [1, 2, 3]", "inner sizes differ"),
        ("a + [1, 2, 3]", "same size"),
        ("a / a", "use ./"),
        ("min(a, 2)", "must be 0 or 1"),
        ("sum(a, 1, 2)", "takes 1 or 2 argument"),
        ("b + 1", "unknown variable 'b'"),
        ("__import__('os')", "unexpected character"),
        ("a.__class__", "unexpected"),
        ("1; 2", "unexpected ';'"),
    ],
)
def test_errors(text, message):
    with pytest.raises(ExpressionError, match=re.escape(message)):
        evaluate(text, {"a": A})


def test_variables_are_reported_without_functions_and_constants():
    e = Expression("acos(normal_vectors_z) / pi + cwiseMax(slope, nan)")
    assert e.variables == frozenset({"normal_vectors_z", "slope"})


def test_python_eval_is_never_used(monkeypatch):
    import builtins

    def forbidden(*args, **kwargs):
        raise AssertionError("eval called")

    monkeypatch.setattr(builtins, "eval", forbidden)
    monkeypatch.setattr(builtins, "exec", forbidden)
    assert evaluate("1 + 2", {})[0, 0] == 3
