"""A small, safe parser and evaluator for grid_map's math expression language (EigenLab).

Expressions are parsed once into a tree and evaluated with numpy; nothing is ever passed to
Python's ``eval``. Layers are variables; every value is a matrix (numpy array whose last two
axes are rows and columns; leading axes, if any, are a batch of independent matrices, which is
how the sliding-window filter evaluates all windows at once).

Grammar (lowest precedence first)::

    comparison  :=  sum  (('<' | '<=' | '>' | '>=' | '==' | '!=' | '~=') sum)*
    sum         :=  product (('+' | '-' | '.+' | '.-') product)*
    product     :=  power (('*' | '/' | '.*' | './') power)*
    power       :=  signed (('^' | '.^') signed)*
    signed      :=  ('-' | '+') signed  |  primary
    primary     :=  number | name | name '(' args ')' | '(' comparison ')' | '[' rows ']'
    rows        :=  comparison (',' comparison)* (';' comparison (',' comparison)*)*

As in EigenLab, negation binds tighter than powers (``-a^2`` is ``(-a)^2``); ``*`` is the
matrix product unless one side is a scalar, ``.*`` ``./`` ``.^`` work element-wise, and a
scalar combines with a matrix element by element. Comparisons (1.0 true, 0.0 false; NaN
compares false) and the constants ``nan``, ``inf``, ``pi`` (unless a layer has that name) are
additions.

Functions: element-wise ``abs sqrt square exp log log10 sin cos tan asin acos atan ceil
floor round``; reductions to a scalar ``min max absmax sum prod mean trace norm`` and their
NaN-ignoring forms ``minOfFinites maxOfFinites sumOfFinites meanOfFinites numberOfFinites``;
``min max absmax mean sum prod`` with a second argument 0 (per column) or 1 (per row);
``cwiseMin cwiseMax`` (element-wise with a matrix or a scalar); ``size(a, dim)``;
``transpose adjoint conjugate``; ``zeros ones eye`` (``n`` or ``rows, cols``).
"""

from __future__ import annotations

import math
import re
from collections.abc import Callable, Mapping
from dataclasses import dataclass
from typing import Any

import numpy as np

from gridmap.filters.parameters import close_matches


class ExpressionError(ValueError):
    """An expression cannot be parsed or evaluated (unknown name, shape mismatch, ...)."""


_TOKEN = re.compile(
    r"""
    (?P<space>\s+)
  | (?P<number>(?:\d+(?:\.(?![*/^+\-])\d*)?|\.\d+)(?:[eE][+-]?\d+)?)
  | (?P<name>[A-Za-z_][A-Za-z0-9_]*)
  | (?P<op>\.\*|\./|\.\^|\.\+|\.-|<=|>=|==|!=|~=|[-+*/^()\[\],;<>])
    """,
    re.VERBOSE,
)

_COMPARISONS = ("<", "<=", ">", ">=", "==", "!=", "~=")
_SUMS = ("+", "-", ".+", ".-")
_PRODUCTS = ("*", "/", ".*", "./")
_POWERS = ("^", ".^")
CONSTANTS = {"nan": math.nan, "inf": math.inf, "pi": math.pi}


@dataclass(frozen=True)
class _Token:
    kind: str
    text: str
    pos: int


def _tokenize(text: str) -> list[_Token]:
    tokens: list[_Token] = []
    pos = 0
    while pos < len(text):
        match = _TOKEN.match(text, pos)
        if match is None:
            raise ExpressionError(f"unexpected character {text[pos]!r} at position {pos}")
        kind = match.lastgroup or ""
        if kind != "space":
            tokens.append(_Token(kind, match.group(), pos))
        pos = match.end()
    tokens.append(_Token("end", "", len(text)))
    return tokens


# -----------------------------------------------------------------------------------------
# values


def _scalar(value: float) -> np.ndarray:
    return np.full((1, 1), value, dtype=np.float64)


def _is_scalar(v: np.ndarray) -> bool:
    return v.shape[-2:] == (1, 1)


def _shape(v: np.ndarray) -> str:
    return "x".join(str(n) for n in v.shape[-2:])


def _constant(v: np.ndarray, what: str) -> float:
    """The single number of a scalar argument that must not vary between matrices."""
    if not _is_scalar(v):
        raise ExpressionError(f"{what} must be a scalar, got a {_shape(v)} matrix")
    flat = np.unique(v.reshape(-1))
    if flat.size != 1:
        raise ExpressionError(f"{what} must be a constant")
    return float(flat[0])


def _same_size(a: np.ndarray, b: np.ndarray, op: str) -> None:
    if not (_is_scalar(a) or _is_scalar(b)) and a.shape[-2:] != b.shape[-2:]:
        raise ExpressionError(
            f"'{op}' needs matrices of the same size, got {_shape(a)} and {_shape(b)}"
        )


#: Element-wise operators (a scalar side combines with every element).
_ELEMENTWISE: dict[str, Callable[[np.ndarray, np.ndarray], np.ndarray]] = {
    "+": np.add,
    ".+": np.add,
    "-": np.subtract,
    ".-": np.subtract,
    ".*": np.multiply,
    "./": np.divide,
    ".^": np.power,
}
_COMPARE: dict[str, Callable[[np.ndarray, np.ndarray], np.ndarray]] = {
    "<": np.less,
    "<=": np.less_equal,
    ">": np.greater,
    ">=": np.greater_equal,
    "==": np.equal,
    "!=": np.not_equal,
    "~=": np.not_equal,
}


def _binary(op: str, a: np.ndarray, b: np.ndarray) -> np.ndarray:
    if op in _ELEMENTWISE:
        _same_size(a, b, op)
        return _ELEMENTWISE[op](a, b)
    if op == "*":
        if _is_scalar(a) or _is_scalar(b):
            return a * b
        if a.shape[-1] != b.shape[-2]:
            raise ExpressionError(
                f"matrix product of {_shape(a)} and {_shape(b)}: inner sizes differ "
                "(use .* for the element-wise product)"
            )
        return np.matmul(a, b)
    if op == "/":
        if _is_scalar(a) or _is_scalar(b):
            return a / b
        raise ExpressionError("'/' of two matrices is not defined; use ./ element-wise")
    if op == "^":
        if _is_scalar(a) and _is_scalar(b):
            return np.power(a, b)
        if _is_scalar(b) and a.shape[-1] == a.shape[-2]:
            exponent = _constant(b, "the exponent of a matrix power")
            if exponent != int(exponent) or exponent < 0:
                raise ExpressionError("a matrix power needs a non-negative integer exponent")
            return np.linalg.matrix_power(a, int(exponent))
        raise ExpressionError(f"'^' of a {_shape(a)} matrix is not defined; use .^ element-wise")
    _same_size(a, b, op)
    return _COMPARE[op](a, b).astype(np.result_type(a, b))


# -----------------------------------------------------------------------------------------
# functions

_AXES = (-2, -1)


def _finite_parts(v: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    finite = np.isfinite(v)
    return finite, np.count_nonzero(finite, axis=_AXES, keepdims=True).astype(v.dtype)


def _sum_of_finites(v: np.ndarray) -> np.ndarray:
    # As grid_map's scalar_sum_of_finites_op: NaN when there is no finite value at all.
    finite, count = _finite_parts(v)
    total = np.where(finite, v, 0.0).sum(axis=_AXES, keepdims=True)
    return np.where(count > 0, total, np.nan)


def _mean_of_finites(v: np.ndarray) -> np.ndarray:
    finite, count = _finite_parts(v)
    total = np.where(finite, v, 0.0).sum(axis=_AXES, keepdims=True)
    return total / count


def _extreme_of_finites(v: np.ndarray, largest: bool) -> np.ndarray:
    finite, count = _finite_parts(v)
    fill = -np.inf if largest else np.inf
    reduce = np.max if largest else np.min
    out = reduce(np.where(finite, v, fill), axis=_AXES, keepdims=True)
    return np.where(count > 0, out, np.nan)


def _absmax(v: np.ndarray, axis: Any) -> np.ndarray:
    high = np.max(v, axis=axis, keepdims=True)
    low = np.min(v, axis=axis, keepdims=True)
    return np.where(np.abs(high) < np.abs(low), low, high)


def _dim_axis(dim: np.ndarray, name: str) -> int:
    value = _constant(dim, f"the dimension argument of {name}()")
    if value not in (0.0, 1.0):
        raise ExpressionError(f"the dimension argument of {name}() must be 0 or 1")
    # dim 0 reduces each column (over rows), dim 1 each row (over columns), as Eigen's
    # colwise()/rowwise().
    return -2 if value == 0.0 else -1


def _reducer(name: str, fn: Callable[..., np.ndarray]) -> Callable[..., np.ndarray]:
    def call(v: np.ndarray, dim: np.ndarray | None = None) -> np.ndarray:
        axis: Any = _AXES if dim is None else _dim_axis(dim, name)
        return fn(v, axis=axis, keepdims=True)

    return call


def _absmax_call(v: np.ndarray, dim: np.ndarray | None = None) -> np.ndarray:
    return _absmax(v, _AXES if dim is None else _dim_axis(dim, "absmax"))


def _cwise(largest: bool) -> Callable[[np.ndarray, np.ndarray], np.ndarray]:
    def call(a: np.ndarray, b: np.ndarray) -> np.ndarray:
        _same_size(a, b, "cwiseMax" if largest else "cwiseMin")
        if not _is_scalar(b) and _is_scalar(a):
            raise ExpressionError("the scalar of cwiseMin/cwiseMax must be the second argument")
        # std::max(a, b) = (a < b) ? b : a, so a NaN in the first argument is kept.
        a, b = np.broadcast_arrays(a, b)
        return np.where(a < b, b, a) if largest else np.where(b < a, b, a)

    return call


def _size(v: np.ndarray, dim: np.ndarray | None = None) -> np.ndarray:
    rows, cols = v.shape[-2:]
    if dim is None:
        return np.array([[rows, cols]], dtype=np.float64)
    return _scalar(rows if _dim_axis(dim, "size") == -2 else cols)


def _initializer(kind: str) -> Callable[..., np.ndarray]:
    def call(rows: np.ndarray, cols: np.ndarray | None = None) -> np.ndarray:
        n_rows = _constant(rows, f"the size argument of {kind}()")
        n_cols = n_rows if cols is None else _constant(cols, f"the size argument of {kind}()")
        if n_rows != int(n_rows) or n_cols != int(n_cols) or n_rows <= 0 or n_cols <= 0:
            raise ExpressionError(f"{kind}() needs positive integer sizes")
        shape = (int(n_rows), int(n_cols))
        if kind == "zeros":
            return np.zeros(shape)
        if kind == "ones":
            return np.ones(shape)
        return np.eye(*shape)

    return call


def _round_half_away(v: np.ndarray) -> np.ndarray:
    return np.sign(v) * np.floor(np.abs(v) + 0.5)


FUNCTIONS: dict[str, tuple[int, int, Callable[..., np.ndarray]]] = {
    # name: (min args, max args, implementation)
    "abs": (1, 1, np.abs),
    "sqrt": (1, 1, np.sqrt),
    "square": (1, 1, np.square),
    "exp": (1, 1, np.exp),
    "log": (1, 1, np.log),
    "log10": (1, 1, np.log10),
    "sin": (1, 1, np.sin),
    "cos": (1, 1, np.cos),
    "tan": (1, 1, np.tan),
    "asin": (1, 1, np.arcsin),
    "acos": (1, 1, np.arccos),
    "atan": (1, 1, np.arctan),
    "ceil": (1, 1, np.ceil),
    "floor": (1, 1, np.floor),
    "round": (1, 1, _round_half_away),
    "min": (1, 2, _reducer("min", np.min)),
    "max": (1, 2, _reducer("max", np.max)),
    "absmax": (1, 2, _absmax_call),
    "sum": (1, 2, _reducer("sum", np.sum)),
    "prod": (1, 2, _reducer("prod", np.prod)),
    "mean": (1, 2, _reducer("mean", np.mean)),
    "minOfFinites": (1, 1, lambda v: _extreme_of_finites(v, largest=False)),
    "maxOfFinites": (1, 1, lambda v: _extreme_of_finites(v, largest=True)),
    "sumOfFinites": (1, 1, _sum_of_finites),
    "meanOfFinites": (1, 1, _mean_of_finites),
    "numberOfFinites": (1, 1, lambda v: _finite_parts(v)[1]),
    "trace": (1, 1, lambda v: np.trace(v, axis1=-2, axis2=-1)[..., None, None]),
    "norm": (1, 1, lambda v: np.sqrt(np.sum(np.square(v), axis=_AXES, keepdims=True))),
    "cwiseMin": (2, 2, _cwise(largest=False)),
    "cwiseMax": (2, 2, _cwise(largest=True)),
    "size": (1, 2, _size),
    "transpose": (1, 1, lambda v: np.swapaxes(v, -1, -2)),
    "adjoint": (1, 1, lambda v: np.swapaxes(v, -1, -2)),
    "conjugate": (1, 1, lambda v: v),
    "zeros": (1, 2, _initializer("zeros")),
    "ones": (1, 2, _initializer("ones")),
    "eye": (1, 2, _initializer("eye")),
}


# -----------------------------------------------------------------------------------------
# parser


class _Parser:
    def __init__(self, text: str) -> None:
        self.text = text
        self.tokens = _tokenize(text)
        self.i = 0
        self.names: set[str] = set()

    @property
    def token(self) -> _Token:
        return self.tokens[self.i]

    def _take(self) -> _Token:
        token = self.tokens[self.i]
        self.i += 1
        return token

    def _expect(self, text: str) -> None:
        if self.token.text != text:
            found = repr(self.token.text) if self.token.text else "end of expression"
            raise ExpressionError(f"expected {text!r} at position {self.token.pos}, found {found}")
        self.i += 1

    def parse(self) -> tuple:
        if self.token.kind == "end":
            raise ExpressionError("empty expression")
        node = self.comparison()
        if self.token.kind != "end":
            raise ExpressionError(f"unexpected {self.token.text!r} at position {self.token.pos}")
        return node

    def _left_assoc(self, ops: tuple[str, ...], operand: Callable[[], tuple]) -> tuple:
        node = operand()
        while self.token.kind == "op" and self.token.text in ops:
            op = self._take().text
            node = ("bin", op, node, operand())
        return node

    def comparison(self) -> tuple:
        return self._left_assoc(_COMPARISONS, self.sum)

    def sum(self) -> tuple:
        return self._left_assoc(_SUMS, self.product)

    def product(self) -> tuple:
        return self._left_assoc(_PRODUCTS, self.power)

    def power(self) -> tuple:
        return self._left_assoc(_POWERS, self.signed)

    def signed(self) -> tuple:
        if self.token.kind == "op" and self.token.text in ("-", "+"):
            sign = self._take().text
            operand = self.signed()
            return ("neg", operand) if sign == "-" else operand
        return self.primary()

    def primary(self) -> tuple:
        token = self._take()
        if token.kind == "number":
            return ("num", float(token.text))
        if token.kind == "name":
            if self.token.text == "(":
                return self._call(token)
            self.names.add(token.text)
            return ("var", token.text)
        if token.text == "(":
            node = self.comparison()
            self._expect(")")
            return node
        if token.text == "[":
            return self._matrix(token)
        found = repr(token.text) if token.text else "end of expression"
        raise ExpressionError(f"unexpected {found} at position {token.pos}")

    def _call(self, name_token: _Token) -> tuple:
        name = name_token.text
        if name not in FUNCTIONS:
            hint = close_matches(name, list(FUNCTIONS))
            did_you_mean = f"; did you mean {' or '.join(hint)}?" if hint else ""
            raise ExpressionError(
                f"unknown function {name!r}{did_you_mean} (indexing a layer with () is not "
                "supported)"
            )
        self._expect("(")
        args: list[tuple] = []
        if self.token.text != ")":
            args.append(self.comparison())
            while self.token.text == ",":
                self._take()
                args.append(self.comparison())
        self._expect(")")
        low, high, _ = FUNCTIONS[name]
        if not low <= len(args) <= high:
            count = str(low) if low == high else f"{low} or {high}"
            raise ExpressionError(f"{name}() takes {count} argument(s), got {len(args)}")
        return ("call", name, tuple(args))

    def _matrix(self, open_token: _Token) -> tuple:
        rows: list[list[tuple]] = [[]]
        if self.token.text == "]":
            raise ExpressionError(f"empty matrix at position {open_token.pos}")
        rows[-1].append(self.comparison())
        while self.token.text in (",", ";"):
            separator = self._take().text
            if separator == ";":
                rows.append([])
            rows[-1].append(self.comparison())
        self._expect("]")
        return ("mat", tuple(tuple(row) for row in rows))


# -----------------------------------------------------------------------------------------
# evaluation


class Expression:
    """A parsed expression; :meth:`evaluate` computes it for given variables."""

    def __init__(self, text: str) -> None:
        if not isinstance(text, str):
            raise ExpressionError(f"an expression must be a string, got {text!r}")
        self.text = text
        parser = _Parser(text)
        self._tree = parser.parse()
        #: Names used as variables (layers), without the constants nan, inf and pi.
        self.names: frozenset[str] = frozenset(parser.names)

    @property
    def variables(self) -> frozenset[str]:
        """The variable names that are not built-in constants."""
        return frozenset(n for n in self.names if n not in CONSTANTS)

    def __repr__(self) -> str:
        return f"Expression({self.text!r})"

    def evaluate(self, variables: Mapping[str, Any], dtype: Any = np.float64) -> np.ndarray:
        """The value (at least 2-D) with ``variables`` bound to arrays.

        A variable is a matrix (2-D) or a batch of matrices (last two axes rows, columns).
        ``dtype`` is the arithmetic precision; the filters use float32 like grid_map (EigenLab
        on ``Eigen::MatrixXf``).
        """
        with np.errstate(all="ignore"):
            return self._eval(self._tree, variables, np.dtype(dtype))

    def _eval(self, node: tuple, variables: Mapping[str, Any], dtype: np.dtype) -> np.ndarray:
        kind = node[0]
        if kind == "num":
            return _scalar(node[1]).astype(dtype)
        if kind == "var":
            name = node[1]
            if name in variables:
                value = np.asarray(variables[name], dtype=dtype)
                return (
                    value
                    if value.ndim >= 2
                    else value.reshape(value.shape + (1,) * (2 - value.ndim))
                )
            if name in CONSTANTS:
                return _scalar(CONSTANTS[name]).astype(dtype)
            hint = close_matches(name, list(variables))
            did_you_mean = f"; did you mean {hint[0]!r}?" if hint else ""
            raise ExpressionError(
                f"unknown variable {name!r}{did_you_mean} (layers: {', '.join(variables)})"
            )
        if kind == "neg":
            return -self._eval(node[1], variables, dtype)
        if kind == "bin":
            return _binary(
                node[1],
                self._eval(node[2], variables, dtype),
                self._eval(node[3], variables, dtype),
            )
        if kind == "call":
            args = [self._eval(arg, variables, dtype) for arg in node[2]]
            return FUNCTIONS[node[1]][2](*args)
        # matrix literal: each row concatenates its blocks horizontally, rows stack vertically
        rows = []
        for row in node[1]:
            blocks = [self._eval(element, variables, dtype) for element in row]
            rows.append(_concatenate(blocks, axis=-1))
        return _concatenate(rows, axis=-2)


def _concatenate(blocks: list[np.ndarray], axis: int) -> np.ndarray:
    if len(blocks) == 1:
        return blocks[0]
    other = -1 if axis == -2 else -2
    if len({b.shape[other] for b in blocks}) != 1:
        raise ExpressionError("the blocks of a matrix literal have inconsistent sizes")
    batch = np.broadcast_shapes(*(b.shape[:-2] for b in blocks))
    blocks = [np.broadcast_to(b, batch + b.shape[-2:]) for b in blocks]
    return np.concatenate(blocks, axis=axis)


def evaluate(text: str, variables: Mapping[str, Any]) -> np.ndarray:
    """Parse and evaluate ``text`` once (see :class:`Expression`)."""
    return Expression(text).evaluate(variables)
