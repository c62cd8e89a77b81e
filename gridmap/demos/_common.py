"""What every demo shares: its result, opening its recording, a command-line entry point."""

from __future__ import annotations

import argparse
import inspect
import logging
import sys
from collections.abc import Callable, Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

from gridmap.errors import GridMapError, OutputError

logger = logging.getLogger(__name__)

SIM_TIMELINE = "sim_time"


@dataclass
class DemoResult:
    """What a demo did: the lines it reports, its final map, figures per step, the .rrd."""

    name: str
    lines: list[str] = field(default_factory=list)
    grid_map: Any = None
    figures: dict[str, list[float]] = field(default_factory=dict)
    rrd: Path | None = None

    def report(self, line: str) -> None:
        """Add a line to the report (also logged at INFO)."""
        logger.info("%s: %s", self.name, line)
        self.lines.append(line)


def check_output(path: str | Path | None, overwrite: bool) -> Path | None:
    """The output path; OutputError if it exists without ``overwrite`` or its folder is missing."""
    if path is None:
        return None
    path = Path(path)
    if path.exists() and not overwrite:
        raise OutputError(f"{path}: exists; pass --overwrite to replace it")
    if not path.parent.is_dir():
        raise OutputError(f"{path}: folder {path.parent} does not exist")
    return path


def load_config(config: str | Path | None, layers: Sequence[str]) -> Any:
    """The grid_map_visualization config at ``config`` (None: none), checked against the layers
    the demo's map will have, so a wrong layer fails before anything is written."""
    if config is None:
        return None
    from types import SimpleNamespace

    from gridmap.errors import ConfigError
    from gridmap.viz.visualizations import load_visualization_config

    loaded = load_visualization_config(config)
    try:
        loaded.check(SimpleNamespace(layers=list(layers)))
    except ConfigError as error:
        raise ConfigError(f"{config}: {error}") from None
    return loaded


def open_recording(name: str, rrd: Path | None, description: str, **layout: Any) -> Any:
    """The recording of demo ``name`` at ``rrd`` (None: no recording, returns None).

    Its default blueprint is :func:`gridmap.viz.demo_blueprint` of ``world/map`` with
    ``layout`` (layers, eye, …); ``description`` (Markdown) is logged at ``description``.
    """
    if rrd is None:
        return None
    from gridmap.viz import demo_blueprint, log_text, new_recording

    rec = new_recording(f"gridmap_demo_{name}", rrd, demo_blueprint("world/map", **layout))
    log_text(rec, "description", description)
    return rec


def close_recording(rec: Any) -> None:
    """Finish the demo's recording (nothing when there is none)."""
    if rec is not None:
        from gridmap.viz import close_recording as close

        close(rec)


def visualize_config(rec: Any, config: Any, entity_path: str, grid_map: Any) -> None:
    """Log the config's visualizations of ``grid_map`` below ``entity_path`` (None: nothing)."""
    if rec is not None and config is not None:
        config.visualize(rec, entity_path, grid_map)


def run_demo(
    run: Callable[..., DemoResult], rrd: Path | str | None, overwrite: bool, **options: Any
) -> DemoResult:
    """Run a demo with its recording written under a temporary name and moved to ``rrd`` only
    when complete, so a demo that fails half-way leaves no partial file (and an old one intact)."""
    if rrd is None:
        return run(rrd=None, overwrite=overwrite, **options)
    from gridmap.io.writer import atomic_output

    with atomic_output(rrd, overwrite) as tmp:
        result = run(rrd=tmp, overwrite=True, **options)
    result.rrd = Path(rrd)
    return result


def main_for(
    run: Callable[..., DemoResult],
    description: str,
    add_arguments: Callable[[argparse.ArgumentParser], None] | None = None,
    argv: Sequence[str] | None = None,
) -> int:
    """Run a demo from the command line (``python -m gridmap.demos.NAME --rrd out.rrd``)."""
    parser = argparse.ArgumentParser(description=description)
    parser.add_argument("--rrd", default=None, help="write the Rerun recording here")
    parser.add_argument("--overwrite", action="store_true", help="replace an existing --rrd")
    if "config" in inspect.signature(run).parameters:
        parser.add_argument(
            "--config", default=None, help="grid_map_visualization YAML applied to each map"
        )
    if add_arguments is not None:
        add_arguments(parser)
    options = vars(parser.parse_args(argv))
    try:
        result = run_demo(run, **options)
    except GridMapError as error:
        parser.exit(1, f"error: {error}\n")
    for line in result.lines:
        sys.stdout.write(line + "\n")
    if result.rrd is not None:
        sys.stdout.write(f"recording written to {result.rrd}\n")
    return 0
