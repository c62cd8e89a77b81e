"""Declared filter parameters: name, type, default and doc, checked before any data is seen.

A filter declares its parameters as a tuple of :class:`Parameter`. :func:`resolve_parameters`
turns the ``params`` mapping of a chain entry into a plain dict of checked values, reporting an
unknown key (with the closest valid names), a missing required key or a value of the wrong
type as a :class:`~gridmap.errors.FilterError` that names the filter and the key.
"""

from __future__ import annotations

import difflib
import math
from collections.abc import Mapping
from dataclasses import dataclass
from typing import Any

from gridmap.errors import FilterError


class _Required:
    """Sentinel default of a parameter that must be given."""

    _instance: _Required | None = None

    def __new__(cls) -> _Required:
        if cls._instance is None:
            cls._instance = super().__new__(cls)
        return cls._instance

    def __repr__(self) -> str:
        return "REQUIRED"


REQUIRED: Any = _Required()
"""Default of a parameter that has no default and must appear in the chain file."""

#: The parameter types a filter can declare, as written in ``gridmap filters``.
TYPES = ("float", "int", "bool", "str", "list[float]", "list[str]")

#: Roles tell the chain which layers a string parameter names, so missing input layers are
#: reported before any filter runs.
ROLES = (None, "input", "output", "input_prefix", "output_prefix")


@dataclass(frozen=True)
class Parameter:
    """One declared parameter of a filter.

    Args:
        name: the key in the chain file (grid_map's name, ``min/value`` for nested keys).
        type: one of :data:`TYPES`.
        default: the value used when the key is absent; :data:`REQUIRED` when it must be given.
            ``None`` means "optional, absent" (the filter decides what absence means).
        doc: one line shown by ``gridmap filters``.
        choices: the allowed values of a ``str`` parameter.
        role: which layer(s) a ``str`` / ``list[str]`` parameter names (see :data:`ROLES`).
    """

    name: str
    type: str
    default: Any = REQUIRED
    doc: str = ""
    choices: tuple[Any, ...] | None = None
    role: str | None = None

    def __post_init__(self) -> None:
        if self.type not in TYPES:
            raise ValueError(f"parameter {self.name!r}: unknown type {self.type!r}")
        if self.role not in ROLES:
            raise ValueError(f"parameter {self.name!r}: unknown role {self.role!r}")

    @property
    def required(self) -> bool:
        """Whether the parameter must be given."""
        return self.default is REQUIRED

    def describe_default(self) -> str:
        """The default as shown to users."""
        if self.required:
            return "required"
        if self.default is None:
            return "optional"
        if isinstance(self.default, float) and math.isnan(self.default):
            return ".nan"
        return repr(self.default)


def close_matches(word: str, candidates: list[str] | tuple[str, ...], n: int = 3) -> list[str]:
    """The candidates closest to ``word`` (case-insensitive), best first."""
    lowered = {c.lower(): c for c in candidates}
    found = difflib.get_close_matches(word.lower(), list(lowered), n=n, cutoff=0.5)
    return [lowered[f] for f in found]


def flatten_params(params: Mapping[str, Any], prefix: str = "") -> dict[str, Any]:
    """Nested mappings become ``a/b`` keys, as ROS parameter names (``min: {value: 0}``)."""
    flat: dict[str, Any] = {}
    for key, value in params.items():
        name = f"{prefix}{key}"
        if isinstance(value, Mapping):
            flat.update(flatten_params(value, prefix=f"{name}/"))
        else:
            flat[name] = value
    return flat


def _is_number(value: Any) -> bool:
    return isinstance(value, (int, float)) and not isinstance(value, bool)


def _coerce(parameter: Parameter, value: Any) -> Any:
    """The checked value, or raise TypeError/ValueError with a short reason."""
    kind = parameter.type
    if kind == "float":
        if isinstance(value, str) and value.strip().lower() in (".nan", "nan", ".inf", "-.inf"):
            # YAML 1.1 spells these with a dot; quoted forms and plain "nan" are accepted too.
            text = value.strip().lower().lstrip(".")
            return float(text.replace("-.", "-"))
        if not _is_number(value):
            raise TypeError("expected a number")
        return float(value)
    if kind == "int":
        if not isinstance(value, int) or isinstance(value, bool):
            raise TypeError("expected an integer")
        return int(value)
    if kind == "bool":
        if not isinstance(value, bool):
            raise TypeError("expected true or false")
        return value
    if kind == "str":
        if not isinstance(value, str):
            raise TypeError("expected a string")
        if parameter.choices is not None and value not in parameter.choices:
            raise ValueError(f"expected one of {', '.join(map(str, parameter.choices))}")
        return value
    if kind == "list[float]":
        if not isinstance(value, (list, tuple)) or not all(_is_number(v) for v in value):
            raise TypeError("expected a list of numbers")
        return [float(v) for v in value]
    # list[str]
    if not isinstance(value, (list, tuple)) or not all(isinstance(v, str) for v in value):
        raise TypeError("expected a list of strings")
    return list(value)


def resolve_parameters(
    declared: tuple[Parameter, ...], given: Mapping[str, Any] | None, where: str
) -> dict[str, Any]:
    """Check ``given`` against ``declared``; return every declared name with its value.

    ``where`` names the filter in messages, e.g. ``"filter 'smooth' (MeanInRadiusFilter)"``.
    """
    given = flatten_params(given or {})
    by_name = {p.name: p for p in declared}
    valid = ", ".join(by_name) if by_name else "(none)"
    for key in given:
        if key not in by_name:
            hint = close_matches(key, list(by_name))
            did_you_mean = f"; did you mean {' or '.join(repr(h) for h in hint)}?" if hint else ""
            raise FilterError(
                f"{where}: unknown parameter {key!r}{did_you_mean} (valid parameters: {valid})"
            )
    values: dict[str, Any] = {}
    for parameter in declared:
        if parameter.name not in given:
            if parameter.required:
                raise FilterError(
                    f"{where}: missing parameter {parameter.name!r} ({parameter.type}: "
                    f"{parameter.doc or 'no description'}; valid parameters: {valid})"
                )
            values[parameter.name] = parameter.default
            continue
        try:
            values[parameter.name] = _coerce(parameter, given[parameter.name])
        except (TypeError, ValueError) as error:
            raise FilterError(
                f"{where}: parameter {parameter.name!r} = {given[parameter.name]!r}: {error} "
                f"(type {parameter.type})"
            ) from None
    return values
