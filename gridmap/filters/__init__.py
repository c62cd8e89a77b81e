"""The filter framework: filter base class, parameters, chains from YAML, plugin discovery.

::

    from gridmap.filters import FilterChain
    chain = FilterChain.from_yaml("chain.yaml")   # all configuration errors are raised here
    filtered = chain.update(grid_map)              # a filtered copy; FilterError on failure
"""

from __future__ import annotations

from gridmap.filters.base import Filter
from gridmap.filters.chain import FilterChain
from gridmap.filters.expression import Expression, ExpressionError
from gridmap.filters.parameters import REQUIRED, Parameter
from gridmap.filters.registry import GROUP, available_filters, load_filter_class

__all__ = [
    "GROUP",
    "REQUIRED",
    "Expression",
    "ExpressionError",
    "Filter",
    "FilterChain",
    "Parameter",
    "available_filters",
    "load_filter_class",
]
