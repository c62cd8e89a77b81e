"""grid_map's image_to_gridmap_demo: a height map and a colour layer from an image, in Rerun.

Run it::

    python -m gridmap.demos.image --rrd image.rrd                 # grid_map's terrain.png
    python -m gridmap.demos.image --image my.png --resolution 0.05 --rrd image.rrd

One cell per pixel (rows along x), centred at (0, 0), with the demo's parameters: resolution
0.03 m, black → −0.1 m, white → +0.1 m (``--min-height``/``--max-height``); transparent pixels
are empty cells. The ``elevation`` layer comes from the grey values (OpenCV's BGR→grey weights),
the ``color`` layer from the RGB, both through :mod:`gridmap.io.images`.
"""

from __future__ import annotations

import argparse
from collections.abc import Sequence
from pathlib import Path

import numpy as np

from gridmap.demos._common import (
    DemoResult,
    check_output,
    close_recording,
    load_config,
    main_for,
    open_recording,
    visualize_config,
)
from gridmap.errors import LogReadError

#: grid_map's demo image, in the shared data folder next to the repository.
DEFAULT_IMAGE = (
    Path(__file__).resolve().parents[3] / "shared" / "data" / "real" / "grid_map_terrain.png"
)
RESOLUTION = 0.03
MIN_HEIGHT = -0.1
MAX_HEIGHT = 0.1

DESCRIPTION = """\
### grid_map image_to_gridmap_demo

A grid map made from an image, one cell per pixel: the `elevation` layer from the grey values
(black → min height, white → max height), the `color` layer from the pixels' RGB; transparent
pixels are empty cells. 3-D: the elevation mesh in the image's colours (coloured by height
when the image is grey).
"""


def run(
    rrd: str | Path | None = None,
    image: str | Path | None = None,
    *,
    resolution: float = RESOLUTION,
    min_height: float = MIN_HEIGHT,
    max_height: float = MAX_HEIGHT,
    overwrite: bool = False,
    config: str | Path | None = None,
) -> DemoResult:
    """Load ``image`` (default: grid_map's terrain.png) as a map; record it to ``rrd``.

    ``config``: a grid_map_visualization YAML (e.g. grid_map's image_to_gridmap_demo.yaml)
    whose visualizations are logged too, at ``world/map/<name>``.
    """
    visualizations = load_config(config, ["elevation", "color"])
    from gridmap.io.images import grid_map_from_image

    rrd = check_output(rrd, overwrite)
    path = Path(image) if image is not None else DEFAULT_IMAGE
    if not path.is_file():
        hint = "" if image is not None else " (grid_map's terrain.png; give one with --image)"
        raise LogReadError(f"{path}: no such image{hint}")
    if not resolution > 0:
        raise LogReadError(f"{path}: resolution must be positive, got {resolution}")
    try:
        grid_map = grid_map_from_image(
            path, resolution, min_height, max_height, (0.0, 0.0), color_layer="color"
        )
    except ValueError as error:
        raise LogReadError(f"{path}: {error}") from None
    result = DemoResult("image", rrd=rrd, grid_map=grid_map)
    nx, ny = (int(v) for v in grid_map.size)
    lx, ly = (float(v) for v in grid_map.length)
    result.report(f"Created map with size {lx:f} x {ly:f} m ({nx} x {ny} cells) from {path.name}")
    span = max(lx, ly)
    rec = open_recording(
        "image",
        rrd,
        DESCRIPTION,
        layers=["elevation", "color"],
        eye=((0.9 * span, 0.7 * span, 0.6 * span), (0.0, 0.0, 0.0)),
    )
    if rec is not None:
        from gridmap.viz import log_grid_map

        # A grey image's colours say nothing the heights do not: colour those by height.
        color_layer = "color" if _is_coloured(grid_map) else "elevation"
        log_grid_map(
            rec,
            "world/map",
            grid_map,
            "elevation",
            color_layer,
            value_range=(min_height, max_height) if color_layer == "elevation" else None,
            layer_ranges={"elevation": (min_height, max_height)},
        )
        visualize_config(rec, visualizations, "world/map", grid_map)
        close_recording(rec)
    return result


def _is_coloured(grid_map: object) -> bool:
    """Whether the colour layer has real colour: some pixels' channels differ by more than a
    few levels (grey drawings carry ±4 levels of noise between channels)."""
    from gridmap.colors import unpack_rgb

    rgb = unpack_rgb(grid_map["color"]).astype(np.int16)  # type: ignore[index]
    spread = rgb.max(axis=-1) - rgb.min(axis=-1)
    return bool((spread > 16).mean() > 0.01)


def _arguments(parser: argparse.ArgumentParser) -> None:
    parser.add_argument("--image", default=None, help="image file (default: grid_map's terrain)")
    parser.add_argument("--resolution", type=float, default=RESOLUTION, help="m per pixel")
    parser.add_argument("--min-height", type=float, default=MIN_HEIGHT, help="height of black")
    parser.add_argument("--max-height", type=float, default=MAX_HEIGHT, help="height of white")


def main(argv: Sequence[str] | None = None) -> int:
    """Command-line entry point."""
    return main_for(run, "grid_map's image_to_gridmap_demo in Rerun", _arguments, argv)


if __name__ == "__main__":
    raise SystemExit(main())
