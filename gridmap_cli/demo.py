"""``gridmap demo [NAME]``: run one of grid_map's demos and record it for the Rerun viewer."""

from __future__ import annotations

import inspect
from pathlib import Path
from typing import Any

import click

from gridmap.demos import DEMOS, demo_module


def _demo_list() -> str:
    width = max(len(name) for name in DEMOS)
    return "\n".join(f"  {name:<{width}}  {text}" for name, text in DEMOS.items())


@click.command(
    short_help="Run a grid_map demo into a Rerun recording.",
    epilog="Demos:\n\n\b\n" + _demo_list() + "\n\nExample: gridmap demo simple --rrd simple.rrd",
)
@click.argument("name", required=False)
@click.option(
    "--rrd",
    type=click.Path(dir_okay=False, path_type=Path),
    default=None,
    help="Recording to write (default: NAME.rrd in the current folder).",
)
@click.option("--overwrite", is_flag=True, help="Replace an existing recording.")
@click.option(
    "--duration",
    type=click.FloatRange(0.0, min_open=True),
    default=None,
    help="simple, move: simulated seconds.",
)
@click.option(
    "--rate",
    type=click.FloatRange(0.0, min_open=True),
    default=None,
    help="simple, tutorial, move: updates per second.",
)
@click.option("--steps", type=click.IntRange(1), default=None, help="tutorial: number of steps.")
@click.option("--seed", type=int, default=None, help="tutorial: random seed.")
@click.option(
    "--smoother",
    type=click.Choice(["tutorial", "mean_in_radius"]),
    default=None,
    help="tutorial: the demo's weighted mean, or the MeanInRadiusFilter plugin.",
)
@click.option(
    "--image",
    type=click.Path(path_type=Path),
    default=None,
    help="image: the image file (default: grid_map's terrain.png).",
)
@click.option("--resolution", type=float, default=None, help="image: metres per pixel.")
@click.option("--min-height", type=float, default=None, help="image: height of black.")
@click.option("--max-height", type=float, default=None, help="image: height of white.")
@click.option(
    "--iterator", "iterators", multiple=True, help="iterators: run only this iterator (repeatable)."
)
@click.option(
    "--cells-per-frame", type=click.IntRange(1), default=None, help="iterators: cells per frame."
)
@click.option(
    "--method",
    "methods",
    multiple=True,
    type=click.Choice(["move", "set_position"]),
    help="move: which method(s) to show (repeatable; default both).",
)
@click.option(
    "--config",
    type=click.Path(path_type=Path),
    default=None,
    help="simple, tutorial, image, move: a grid_map_visualization YAML applied to each map.",
)
def demo(name: str | None, rrd: Path | None, overwrite: bool, **options: Any) -> None:
    """Run grid_map demo NAME and write a Rerun recording; with no NAME, list the demos."""
    if name is None:
        click.echo("Demos (gridmap demo NAME --rrd out.rrd):")
        click.echo(_demo_list())
        return
    module = demo_module(name)
    accepted = set(inspect.signature(module.run).parameters)
    given = {key: value for key, value in options.items() if value not in (None, ())}
    # the options are named as the demos' run() keywords; a demo takes only some of them
    wrong = sorted(key for key in given if key not in accepted)
    if wrong:
        flags = ", ".join(
            "--" + key.replace("_", "-").rstrip("s")
            if key in ("iterators", "methods")
            else "--" + key.replace("_", "-")
            for key in wrong
        )
        raise click.UsageError(f"demo {name!r} does not take {flags}")
    low, high = options.get("min_height"), options.get("max_height")
    if low is not None and high is not None and not low < high:
        raise click.BadParameter(
            f"--min-height {low:g} must be below --max-height {high:g}", param_hint="--min-height"
        )
    rrd = rrd if rrd is not None else Path(f"{name}.rrd")
    from gridmap.demos._common import run_demo

    result = run_demo(module.run, rrd, overwrite, **given)
    for line in result.lines:
        click.echo(line)
    click.echo(f"recording written to {result.rrd} (open it with: rerun {result.rrd})")
