"""Rerun blueprints: the layout the viewer opens on for replays, demos and `gridmap view`."""

from __future__ import annotations

from collections.abc import Sequence

import rerun.blueprint as rrb

from gridmap.viz.rerun_logging import layer_entity

_BACKGROUND = (26, 28, 33)


def map_3d_view(
    origin: str = "world",
    name: str = "3-D",
    eye: tuple[Sequence[float], Sequence[float]] | None = None,
    exclude: Sequence[str] = (),
) -> rrb.Spatial3DView:
    """A 3-D view of ``origin`` with a z-up orbit camera, leaving out the ``exclude`` subtrees
    (e.g. the maps' 2-D layer images, ``world/map/layers``).

    ``eye`` = (camera position, look target) in the origin's frame; default: Rerun's auto view.
    """
    contents = ["+ $origin/**", *(f"- {path}/**" for path in exclude)]
    eye_controls = None
    if eye is not None:
        eye_controls = rrb.EyeControls3D(
            kind=rrb.Eye3DKind.Orbital, position=eye[0], look_target=eye[1], eye_up=(0, 0, 1)
        )
    return rrb.Spatial3DView(
        origin=origin,
        contents=contents,
        name=name,
        background=_BACKGROUND,
        eye_controls=eye_controls,
    )


def layer_views(map_path: str, layers: Sequence[str]) -> list[rrb.Spatial2DView]:
    """One top-down 2-D view per layer image under ``{map_path}/layers``."""
    return [
        rrb.Spatial2DView(
            origin=layer_entity(map_path, layer),
            name=layer,
            background=_BACKGROUND,
        )
        for layer in layers
    ]


#: replay's per-frame scalars split into two plots (counts and milliseconds differ by 10³):
#: view name -> entity filter lines. Anything else under the stats root goes to the timings.
REPLAY_STATS_VIEWS: dict[str, list[str]] = {
    "point counts": ["+ {stats}/points_in", "+ {stats}/points_kept", "+ {stats}/points/**"],
    "timings (ms)": [
        "+ {stats}/**",
        "- {stats}/points_in",
        "- {stats}/points_kept",
        "- {stats}/points/**",
    ],
}


def replay_blueprint(
    map_paths: Sequence[str] = ("world/elevation_map", "world/elevation_map_raw"),
    layers: Sequence[str] = ("elevation", "upper_bound", "lower_bound", "color"),
    stats_path: str | None = "stats",
    timeline: str = "log_time",
    eye: tuple[Sequence[float], Sequence[float]] | None = None,
) -> rrb.Blueprint:
    """Layout for `gridmap replay`: a 3-D view per map in tabs (the first map with cloud, robot
    and trajectory; each map hides the others so they do not overlap), the first map's layer
    images in tabs, the per-frame point counts and timings under ``stats_path`` (None: no
    plots) as two time series; panels collapsed; the time panel on ``timeline``.
    """
    views_3d = [
        map_3d_view(
            "world",
            "3-D: " + path.rsplit("/", 1)[-1],
            eye,
            [f"{path}/layers", *(other for other in map_paths if other != path)],
        )
        for path in map_paths
    ] or [map_3d_view("world", "3-D", eye)]
    view_3d: rrb.Container | rrb.View = views_3d[0] if len(views_3d) == 1 else rrb.Tabs(*views_3d)
    tabs = layer_views(map_paths[0], layers) if map_paths else []
    right: list[rrb.Container | rrb.View] = []
    shares: list[float] = []
    if tabs:
        right.append(rrb.Tabs(*tabs, name="layers"))
        shares.append(3.0)
    if stats_path is not None:
        for name, lines in REPLAY_STATS_VIEWS.items():
            right.append(
                rrb.TimeSeriesView(
                    origin=stats_path,
                    contents=[line.format(stats=stats_path) for line in lines],
                    name=name,
                )
            )
            shares.append(1.5)
    layout: rrb.Container | rrb.View = view_3d
    if right:
        layout = rrb.Horizontal(
            view_3d, rrb.Vertical(*right, row_shares=shares), column_shares=[3, 2]
        )
    return rrb.Blueprint(
        layout,
        rrb.TimePanel(timeline=timeline, state="collapsed", play_state="following"),
        collapse_panels=True,
    )


def demo_blueprint(
    map_path: str = "world/map",
    *,
    layers: Sequence[str] = ("elevation",),
    stats_path: str | None = None,
    timeline: str = "sim_time",
    eye: tuple[Sequence[float], Sequence[float]] | None = None,
    text_path: str | None = "description",
    extra_2d: Sequence[str] = (),
) -> rrb.Blueprint:
    """Layout for the demos: 3-D view left; layer images (and ``extra_2d`` 2-D views, stats,
    description) right.
    """
    views: list[rrb.View] = [*layer_views(map_path, layers)]
    views += [rrb.Spatial2DView(origin=o, name=o, background=_BACKGROUND) for o in extra_2d]
    right: list[rrb.Container | rrb.View] = []
    shares: list[float] = []
    if len(views) == 1:
        right, shares = views, [3.0]
    elif views:
        right, shares = [rrb.Grid(*views, grid_columns=2 if len(views) > 2 else 1)], [4.0]
    if stats_path is not None:
        right.append(rrb.TimeSeriesView(origin=stats_path, name=stats_path))
        shares.append(2.0)
    if text_path is not None:
        right.append(rrb.TextDocumentView(origin=text_path, name="about"))
        shares.append(1.5)
    return rrb.Blueprint(
        rrb.Horizontal(
            map_3d_view("world", "3-D", eye, [f"{map_path}/layers"]),
            rrb.Vertical(*right, row_shares=shares),
            column_shares=[3, 2],
        ),
        rrb.TimePanel(timeline=timeline, state="collapsed", play_state="following"),
        collapse_panels=True,
    )
