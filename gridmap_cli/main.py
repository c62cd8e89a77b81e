"""The ``gridmap`` command group.

Sub-commands are imported only when they are run, so ``gridmap info`` does not pay for importing
rerun or OpenCV. Every :class:`~gridmap.errors.GridMapError` becomes one line on stderr and exit
status 1, never a traceback.
"""

from __future__ import annotations

import importlib
from typing import Any

import click

from gridmap import __version__
from gridmap.errors import GridMapError

# command name -> "module:attribute" of its click command
COMMANDS: dict[str, str] = {
    "info": "gridmap_cli.info:info",
    "replay": "gridmap_cli.replay:replay_command",
    "export": "gridmap_cli.export:export",
    "simulate": "gridmap_cli.simulate:simulate",
    "demo": "gridmap_cli.demo:demo",
    "view": "gridmap_cli.view:view",
    "filters": "gridmap_cli.filters:filters",
}


class LazyGroup(click.Group):
    """A click group whose sub-commands are imported on first use."""

    def list_commands(self, ctx: click.Context) -> list[str]:
        return sorted(COMMANDS)

    def get_command(self, ctx: click.Context, cmd_name: str) -> click.Command | None:
        target = COMMANDS.get(cmd_name)
        if target is None:
            return None
        module_name, attribute = target.split(":")
        return getattr(importlib.import_module(module_name), attribute)

    def invoke(self, ctx: click.Context) -> Any:
        try:
            return super().invoke(ctx)
        except GridMapError as error:
            raise click.ClickException(str(error)) from None
        except KeyboardInterrupt:
            raise click.ClickException("interrupted; outputs written so far are complete") from None


@click.group(cls=LazyGroup)
@click.version_option(__version__, prog_name="gridmap")
def cli() -> None:
    """Grid maps for mobile robotics: replay ROS logs into elevation maps, inspect and export."""
