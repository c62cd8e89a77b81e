"""Properties: every neighbourhood filter gives the same unwrapped result whatever the circular
buffer's start index (the buffer seam is never an edge), and leaves its input untouched."""

from __future__ import annotations

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from gridmap import GridMap
from gridmap.filters import load_filter_class

FILTERS = {
    "mean": ("MeanInRadiusFilter", {"input_layer": "e", "output_layer": "o", "radius": 0.25}),
    "min": ("MinInRadiusFilter", {"input_layer": "e", "output_layer": "o", "radius": 0.2}),
    "median": (
        "MedianFillFilter",
        {
            "input_layer": "e",
            "output_layer": "o",
            "fill_hole_radius": 0.2,
            "fill_mask_layer": "mask",
            "num_erode_dilation_iterations": 1,
        },
    ),
    "area": (
        "NormalVectorsFilter",
        {
            "input_layer": "e",
            "output_layers_prefix": "o_",
            "radius": 0.25,
            "normal_vector_positive_axis": "z",
        },
    ),
    "raster": (
        "NormalVectorsFilter",
        {
            "input_layer": "e",
            "output_layers_prefix": "o_",
            "algorithm": "raster",
            "normal_vector_positive_axis": "z",
        },
    ),
    "curvature": ("CurvatureFilter", {"input_layer": "e", "output_layer": "o"}),
    "window": (
        "SlidingWindowMathExpressionFilter",
        {
            "input_layer": "e",
            "output_layer": "o",
            "expression": "meanOfFinites(e)",
            "edge_handling": "mean",
        },
    ),
    "inpaint": ("InpaintFilter", {"input_layer": "e", "output_layer": "o", "radius": 0.2}),
    "traversability": (
        "TraversabilityFilter",
        {"input_layer": "e", "output_layer": "o", "radius": 0.25},
    ),
    "sdf": ("SignedDistanceFieldFilter", {"input_layer": "e", "output_layer": "o", "height": 0.0}),
}


def build(values: np.ndarray, start: tuple[int, int]) -> GridMap:
    """A map whose unwrapped layer is ``values``, stored with buffer start index ``start``."""
    m = GridMap(["e"])
    m.set_geometry((values.shape[0] * 0.1, values.shape[1] * 0.1), 0.1)
    m.set_start_index(start)
    m.set_unwrapped("e", values)
    return m


@pytest.mark.parametrize("name", sorted(FILTERS))
@settings(max_examples=15, deadline=None)
@given(data=st.data())
def test_result_does_not_depend_on_the_start_index(name, data):
    n0 = data.draw(st.integers(3, 10), label="rows")
    n1 = data.draw(st.integers(3, 10), label="cols")
    seed = data.draw(st.integers(0, 2**16), label="seed")
    start = (data.draw(st.integers(0, n0 - 1)), data.draw(st.integers(0, n1 - 1)))
    rng = np.random.default_rng(seed)
    values = rng.normal(0, 0.3, (n0, n1)).astype(np.float32)
    values[rng.random((n0, n1)) < 0.25] = np.nan
    type_name, params = FILTERS[name]
    f = load_filter_class(type_name)(params=params)
    plain, moved = build(values, (0, 0)), build(values, start)
    before = moved["e"].copy()
    a, b = f.update(plain), f.update(moved)
    np.testing.assert_array_equal(moved["e"], before)
    assert tuple(b.start_index) == start
    assert a.layers == b.layers
    for layer in a.layers:
        np.testing.assert_allclose(
            a.get_unwrapped(layer), b.get_unwrapped(layer), rtol=1e-6, atol=1e-6, equal_nan=True
        )
