"""MathExpression and SlidingWindowMathExpression filters (grid_map's EigenLab language)."""

from __future__ import annotations

from typing import TYPE_CHECKING

import numpy as np

from gridmap.errors import FilterError
from gridmap.filters import Expression, ExpressionError, Filter, Parameter
from gridmap.filters.ops import sliding_windows

if TYPE_CHECKING:
    from gridmap.grid_map import GridMap

#: Window elements evaluated at once: small enough for the temporaries to stay in cache.
_CHUNK_ELEMENTS = 1 << 16


def _parse(f: Filter) -> Expression:
    try:
        return Expression(f.params["expression"])
    except ExpressionError as error:
        raise f.config_error("expression", str(error)) from None


def _evaluate(expression: Expression, variables: dict[str, np.ndarray], where: str) -> np.ndarray:
    try:
        return expression.evaluate(variables, dtype=np.float32)
    except ExpressionError as error:
        raise FilterError(f"{where}: expression: {error}") from None


class MathExpressionFilter(Filter):
    """Evaluate an expression over whole layers (layers are the variables)."""

    plugin_names = ("gridMapFilters/MathExpressionFilter",)
    parameters = (
        Parameter("expression", "str", doc="e.g. acos(normal_vectors_z) / 0.4"),
        Parameter("output_layer", "str", doc="result layer", role="output"),
    )

    def configure(self) -> None:
        self.expression = _parse(self)

    def input_layers(self) -> list[str]:
        return sorted(self.expression.variables)

    def apply(self, grid_map: GridMap) -> None:
        variables = {n: grid_map.get_unwrapped(n) for n in self.expression.names if n in grid_map}
        result = _evaluate(self.expression, variables, self.where)
        size = tuple(int(n) for n in grid_map.size)
        if result.shape == (1, 1):
            result = np.full(size, result[0, 0])
        if result.shape != size:
            raise FilterError(
                f"{self.where}: the expression gives a {result.shape[0]}x{result.shape[1]} "
                f"matrix, the map is {size[0]}x{size[1]}"
            )
        grid_map.set_unwrapped(self.params["output_layer"], result.astype(np.float32))


class SlidingWindowMathExpressionFilter(Filter):
    """Evaluate an expression on the window around every cell (the input layer's name is the
    window's variable); the result must be a scalar."""

    plugin_names = ("gridMapFilters/SlidingWindowMathExpressionFilter",)
    parameters = (
        Parameter("input_layer", "str", doc="layer seen through the window", role="input"),
        Parameter("output_layer", "str", doc="result layer", role="output"),
        Parameter("expression", "str", doc="e.g. meanOfFinites(elevation)"),
        Parameter("window_size", "int", None, "odd window size in cells (default 3)"),
        Parameter("window_length", "float", None, "window size in metres (if no window_size)"),
        Parameter("compute_empty_cells", "bool", True, "also compute cells whose value is NaN"),
        Parameter(
            "edge_handling",
            "str",
            "inside",
            "windows at the map edge",
            choices=("inside", "crop", "empty", "mean"),
        ),
    )

    def configure(self) -> None:
        p = self.params
        self.expression = _parse(self)
        others = sorted(self.expression.variables - {p["input_layer"]})
        if others:
            raise self.config_error(
                "expression",
                f"only the input layer {p['input_layer']!r} is a variable, "
                f"not {', '.join(map(repr, others))}",
            )
        size = p["window_size"]
        if size is not None and (size < 1 or size % 2 == 0):
            raise self.config_error("window_size", f"must be odd and positive, got {size}")
        if size is None and p["window_length"] is not None and not p["window_length"] > 0:
            raise self.config_error("window_length", "must be > 0")

    def window_size(self, resolution: float) -> int:
        """The window size in cells (grid_map: round(length / resolution), made odd)."""
        p = self.params
        if p["window_size"] is not None:
            return p["window_size"]
        if p["window_length"] is None:
            return 3
        ratio = p["window_length"] / resolution
        size = int(np.floor(ratio + 0.5))  # std::round, the ratio is positive
        return size + 1 if size % 2 == 0 else size

    def apply(self, grid_map: GridMap) -> None:
        p = self.params
        name = p["input_layer"]
        data = grid_map.get_unwrapped(name)
        k = self.window_size(grid_map.resolution)
        out = np.full(data.shape, np.nan, dtype=np.float32)
        for rows, cols, windows in sliding_windows(data, k, p["edge_handling"]):
            per_row = max(1, windows.shape[1] * windows.shape[2] * windows.shape[3])
            step = max(1, _CHUNK_ELEMENTS // per_row)
            for start in range(0, windows.shape[0], step):
                chunk = np.ascontiguousarray(windows[start : start + step])
                out[rows.start + start : rows.start + start + chunk.shape[0], cols] = (
                    self._scalar_per_window(chunk, name)
                )
        if not p["compute_empty_cells"]:
            out[~np.isfinite(data)] = np.nan
        grid_map.set_unwrapped(p["output_layer"], out)

    def _scalar_per_window(self, windows: np.ndarray, name: str) -> np.ndarray:
        variables = {name: windows}
        result = _evaluate(self.expression, variables, self.where)
        if result.shape[-2:] != (1, 1):
            raise FilterError(
                f"{self.where}: the expression must give a scalar per window, got a "
                f"{result.shape[-2]}x{result.shape[-1]} matrix"
            )
        return np.broadcast_to(result[..., 0, 0], windows.shape[:2])
