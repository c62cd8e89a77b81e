"""Read a saved .rrd recording back through Rerun's own reader (``rerun.chunk.RrdReader``).

Used by the tests and by anyone who wants to check what a recording holds without the viewer:
``RecordingContents(path).values("/world/map/mesh", "Mesh3D:vertex_positions")`` gives every
logged value of that component in time order.
"""

from __future__ import annotations

from collections import defaultdict
from pathlib import Path
from typing import Any

import numpy as np


class RecordingContents:
    """All chunks of the first recording in an .rrd file, indexed by entity and component.

    ``views`` lists the first blueprint's views (class, origin, name, contents queries).
    """

    def __init__(self, path: str | Path) -> None:
        from rerun.chunk import RrdReader

        self.path = Path(path)
        reader = RrdReader(self.path)
        blueprints = reader.blueprints()
        self.blueprint_count = len(blueprints)
        self.views = _views(reader, blueprints[0]) if blueprints else []
        # entity -> component -> list of (time per timeline, value)
        self._rows: dict[str, dict[str, list[tuple[dict[str, Any], Any]]]] = defaultdict(
            lambda: defaultdict(list)
        )
        for chunk in reader.stream():
            batch = chunk.to_record_batch()
            timelines = [name for name in chunk.timeline_names if name in batch.schema.names]
            times = {name: _as_int(batch.column(name)) for name in timelines}
            for name in batch.schema.names:
                if name in timelines or name.startswith("rerun.controls"):
                    continue
                column = batch.column(name).to_pylist()
                for row, value in enumerate(column):
                    if value is None:
                        continue
                    stamp = {timeline: times[timeline][row] for timeline in timelines}
                    self._rows[chunk.entity_path][name].append((stamp, value))
        for components in self._rows.values():
            for rows in components.values():
                rows.sort(key=_time_key)

    @property
    def entities(self) -> list[str]:
        """Every entity path that holds data (leading '/')."""
        return sorted(self._rows)

    def components(self, entity: str) -> list[str]:
        """The component columns logged on ``entity`` (e.g. ``Mesh3D:vertex_positions``)."""
        return sorted(self._rows[_normalize(entity)])

    def rows(self, entity: str, component: str) -> list[tuple[dict[str, Any], Any]]:
        """(times, value) for every logged row, in time order; value as Python lists."""
        return list(self._rows[_normalize(entity)][component])

    def values(self, entity: str, component: str) -> list[list[Any]]:
        """The logged batches of one component (a list of instances per row), in time order."""
        return [value for _, value in self.rows(entity, component)]

    def times(self, entity: str, component: str, timeline: str) -> list[int]:
        """The ``timeline`` value of every row of one component, in time order."""
        return [stamp[timeline] for stamp, _ in self.rows(entity, component)]

    def array(self, entity: str, component: str, index: int = -1) -> np.ndarray:
        """One logged batch (default: the last) as a numpy array (instances along axis 0)."""
        return np.asarray(self.values(entity, component)[index])

    def scalar(self, entity: str, component: str, index: int = -1) -> Any:
        """The single instance of a one-instance component (e.g. ``Scalars:scalars``)."""
        return self.values(entity, component)[index][0]

    def series(self, entity: str, component: str = "Scalars:scalars") -> np.ndarray:
        """Every logged value of a one-instance component, in time order."""
        return np.asarray([batch[0] for batch in self.values(entity, component)])

    def image(self, entity: str, index: int = -1) -> np.ndarray:
        """An rr.Image as (height, width, channels) uint8, decoded from buffer + format."""
        fmt = self.scalar(entity, "Image:format", index)
        buffer = np.asarray(self.scalar(entity, "Image:buffer", index), dtype=np.uint8)
        height, width = int(fmt["height"]), int(fmt["width"])
        return buffer.reshape(height, width, -1)


def _views(reader: Any, store: Any) -> list[dict[str, Any]]:
    """The blueprint's views: ``{"class": "3D", "origin": ..., "contents": [...], "name": ...}``."""
    views: dict[str, dict[str, Any]] = defaultdict(dict)
    fields = {
        "ViewBlueprint:class_identifier": "class",
        "ViewBlueprint:space_origin": "origin",
        "ViewBlueprint:display_name": "name",
        "ViewContents:query": "contents",
    }
    for chunk in reader.stream(store=store):
        path = chunk.entity_path
        if not path.startswith("/view/"):
            continue
        key = path.removeprefix("/view/").split("/")[0]
        batch = chunk.to_record_batch()
        for column, name in fields.items():
            if column in batch.schema.names:
                values = [v for v in batch.column(column).to_pylist() if v is not None]
                if values:
                    value = values[-1]
                    views[key][name] = value if name == "contents" else value[0]
    return list(views.values())


def _time_key(item: tuple[dict[str, Any], Any]) -> tuple[int, ...]:
    """Sort rows by their timelines (in name order); static rows (no time) first."""
    stamp = item[0]
    return tuple(-(2**63) if stamp[name] is None else stamp[name] for name in sorted(stamp))


def _as_int(column: Any) -> list[int]:
    """Timeline values as int (ns for timestamps/durations, the number for sequences)."""
    import pyarrow as pa

    return column.cast(pa.int64()).to_pylist()


def _normalize(entity: str) -> str:
    return entity if entity.startswith("/") else "/" + entity
