"""``gridmap simulate OUT``: write a synthetic walk (depth camera, TF, poses, truth) as a log."""

from __future__ import annotations

import sys
from pathlib import Path

import click


@click.command()
@click.argument("out", type=click.Path(path_type=Path))
@click.option(
    "--format",
    "fmt",
    type=click.Choice(["bag", "mcap", "sqlite3"]),
    default=None,
    help="Log format: ROS 1 .bag, ROS 2 MCAP or ROS 2 sqlite3 (default: from OUT's suffix).",
)
@click.option(
    "--width",
    type=click.IntRange(2, 4096),
    default=80,
    show_default=True,
    help="Depth image width [px].",
)
@click.option(
    "--height",
    type=click.IntRange(2, 4096),
    default=60,
    show_default=True,
    help="Depth image height [px].",
)
@click.option(
    "--rate",
    type=click.FloatRange(0.1, 200.0),
    default=4.0,
    show_default=True,
    help="Depth frames per second.",
)
@click.option(
    "--duration",
    type=click.FloatRange(0.1, 3600.0),
    default=10.0,
    show_default=True,
    help="Length of the walk [s].",
)
@click.option(
    "--pose-rate",
    type=click.FloatRange(1.0, 1000.0),
    default=20.0,
    show_default=True,
    help="State estimator output rate (pose topic and /tf) [Hz].",
)
@click.option("--seed", type=int, default=0, show_default=True, help="Random seed (drift, noise).")
@click.option(
    "--march-step",
    type=click.FloatRange(0.001, 0.2),
    default=0.01,
    show_default=True,
    help="Ray-march step [m]; larger is faster, coarser at edges.",
)
@click.option("--no-noise", is_flag=True, help="Exact depth (no structured-light noise).")
@click.option("--color", is_flag=True, help="RGB-D: clouds carry the terrain's colour (rgb field).")
@click.option("--overwrite", is_flag=True, help="Replace OUT if it exists.")
def simulate(  # noqa: PLR0917 - one parameter per CLI option
    out: Path,
    fmt: str | None,
    width: int,
    height: int,
    rate: float,
    duration: float,
    pose_rate: float,
    seed: int,
    march_step: float,
    no_noise: bool,
    color: bool,
    overwrite: bool,
) -> None:
    """Simulate a legged robot walking over steps, a gap, a ramp and rocks, and write OUT.

    The log holds /camera/depth/points (PointCloud2), /tf and /tf_static, the drifting pose
    estimate /state_estimator/pose_in_odom with covariance, and the true terrain /ground_truth.
    """
    from gridmap.simulation.log import SimulationConfig, output_format, write_simulated_log

    fmt = output_format(out, fmt)
    if fmt == "bag" and out.suffix != ".bag":
        raise click.BadParameter("a ROS 1 bag needs a name ending in .bag", param_hint="OUT")
    if fmt != "bag" and out.suffix == ".bag":
        raise click.BadParameter(f"a ROS 2 {fmt} bag must not end in .bag", param_hint="OUT")
    implied = {".mcap": "mcap", ".db3": "sqlite3"}.get(out.suffix.lower())
    if fmt != "bag" and implied is not None and implied != fmt:
        raise click.BadParameter(
            f"--format {fmt} contradicts the name {out.name} (a {implied} file)", param_hint="OUT"
        )
    kwargs = {} if not no_noise else {"noise": None}
    config = SimulationConfig(
        width=width,
        height=height,
        rate=rate,
        duration=duration,
        pose_rate=pose_rate,
        seed=seed,
        march_step=march_step,
        color=color,
        **kwargs,
    )
    interactive = sys.stderr.isatty()
    state = {"last": 0}

    def progress(done: int, total: int) -> None:
        if interactive:
            click.echo(f"\r  frame {done}/{total}", nl=False, err=True)
        elif done == total or done - state["last"] >= max(1, total // 10):
            state["last"] = done
            click.echo(f"  frame {done}/{total}", err=True)

    result = write_simulated_log(out, config, fmt=fmt, overwrite=overwrite, progress=progress)
    if interactive:
        click.echo("", err=True)
    counts = ", ".join(f"{topic} {count}" for topic, count in result.counts.items())
    click.echo(f"wrote {out} ({fmt}): {counts}")
