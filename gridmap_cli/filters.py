"""``gridmap filters``: the installed filters with their parameters, types and defaults."""

from __future__ import annotations

import click

from gridmap.errors import FilterError


@click.command("filters")
@click.argument("names", nargs=-1)
@click.option(
    "--check",
    "chain_file",
    type=click.Path(dir_okay=False),
    help="Build the filter chain in this YAML file and report problems.",
)
def filters(names: tuple[str, ...], chain_file: str | None) -> None:
    """List the installed filters (or only NAMES) with their parameters, types and defaults."""
    from gridmap.filters import FilterChain, available_filters, load_filter_class

    if chain_file is not None:
        chain = FilterChain.from_yaml(chain_file)
        click.echo(f"{chain_file}: {len(chain)} filters")
        for f in chain:
            click.echo(f"  {f.name}: {f.type_name}")
        return
    entries = available_filters()
    wanted = list(names) or sorted(entries)
    if not wanted:
        raise FilterError("no filters are installed (entry-point group gridmap.filters)")
    broken = []
    for name in wanted:
        try:
            cls = load_filter_class(name)
        except FilterError as error:
            if names:
                raise
            broken.append(str(error))
            click.echo(f"{name}  (cannot be loaded)")
            continue
        _describe(cls, entries)
    if broken:
        raise FilterError(f"{len(broken)} filter plugin(s) cannot be loaded: {'; '.join(broken)}")


def _describe(cls: type, entries: dict) -> None:
    entry = entries.get(cls.type_name)
    dist = getattr(entry, "dist", None) if entry is not None else None
    origin = f" [{dist.name}]" if dist is not None else ""
    aliases = f" ({', '.join(cls.plugin_names)})" if cls.plugin_names else ""
    click.echo(f"{cls.type_name}{aliases}{origin}")
    if cls.summary():
        click.echo(f"    {cls.summary()}")
    if not cls.parameters:
        click.echo("    (no parameters)")
    for p in cls.parameters:
        choices = f" one of {'/'.join(map(str, p.choices))};" if p.choices else ""
        click.echo(f"    {p.name}: {p.type} = {p.describe_default()} --{choices} {p.doc}")
