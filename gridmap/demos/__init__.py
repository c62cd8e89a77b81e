"""The grid_map demos, recorded to Rerun: ``gridmap demo NAME --rrd out.rrd``.

Each demo is a module with ``run(rrd=None, ...) -> DemoResult`` and ``main()``, runnable as
``python -m gridmap.demos.NAME --rrd out.rrd``. :data:`DEMOS` lists them with a line each.
"""

from __future__ import annotations

import importlib
from types import ModuleType

from gridmap.errors import ConfigError

#: demo name -> one-line description (module ``gridmap.demos.<name>``)
DEMOS: dict[str, str] = {
    "simple": "simple_demo: a wavy elevation layer recomputed at 30 Hz",
    "tutorial": "tutorial_demo: noise and outliers added, a mean filter restores, RMSE per step",
    "iterators": "iterators_demo: the eight iterators stepping over a map, cell by cell",
    "image": "image_to_gridmap_demo: height and colour layers from an image",
    "move": "move_demo: the circular buffer following a moving point (move vs set_position)",
}


def demo_module(name: str) -> ModuleType:
    """The module of demo ``name``; ConfigError listing the demos when unknown."""
    if name not in DEMOS:
        raise ConfigError(f"unknown demo {name!r}; the demos are: {', '.join(DEMOS)}")
    return importlib.import_module(f"gridmap.demos.{name}")
