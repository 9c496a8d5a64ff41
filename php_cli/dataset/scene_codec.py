"""The raw frame columns that hold a ``SceneState`` (what the labeller needs), and their codec.

Layout: flat top-level columns named ``scene.<part>`` (``scene.ego_pose``,
``scene.lanes.centre``, ``scene.agents.xy``, ...), one per ``SceneState`` array, so each
has its own dtype/shape in ``meta/info.json`` and can be read alone. Per-frame sets are
Arrow lists with one entry per lane/agent/light/crosswalk; lane polylines are
``list<list<fixed_size_list<float32, 2>>>`` (frame -> lane -> point), so a whole
column's points are one ``(P, 2)`` buffer with lane offsets, ready for vectorised work.
The three polylines of a lane have the same number of points.

dtypes: what ``php_cli.world.scene`` declares; float64 for the ego's pose, speed and
size, which it leaves open (float64 holds a float32 value exactly). The round trip
``scene_from_row(scenes_to_columns([s]) row)`` is exact for scenes in these dtypes.
Columns are built from numpy with offsets; decoding turns each column into one numpy
array and slices it per frame (copies, so a scene does not pin the Arrow buffers).
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from typing import Any

import numpy as np
import pyarrow as pa

from php_cli.world.scene import AgentSet, CrosswalkSet, LaneSet, LightSet, SceneState

P = "scene."
XY = pa.list_(pa.float32(), 2)
POLYLINE = pa.list_(XY)


def _f(name: str, type_: pa.DataType, unit: str | None, description: str) -> pa.Field:
    meta = {"description": description}
    if unit is not None:
        meta["unit"] = unit
    return pa.field(P + name, type_, nullable=False, metadata=meta)


RAW_SCENE_FIELDS: list[pa.Field] = [
    _f("ego_pose", pa.list_(pa.float64(), 3), "m, m, rad", "ego x, y and heading in the world frame"),
    _f("ego_speed", pa.float64(), "m/s", "ego speed"),
    _f("ego_size", pa.list_(pa.float64(), 2), "m", "ego length and width"),
    _f("ego_lane", pa.int32(), None, "lane id under the ego on its route, -1 if none"),
    _f("signal", pa.int8(), None, "light governing the ego's route within 30 m: 0 none, 1 green, 2 yellow, 3 red"),
    _f("target_point", XY, "m", "next sparse route waypoint in the ego frame (x forward, y left)"),
    _f("route_lanes", pa.list_(pa.int32()), None, "lane ids of the route ahead, in order"),
    _f("plan_path", POLYLINE, "m", "path the expert drives next, from the ego on, 1 m apart (world frame)"),
    _f("lanes.id", pa.list_(pa.int32()), None, "stable lane ids of the lanes near the ego"),
    _f("lanes.centre", pa.list_(POLYLINE), "m", "per lane: centre line in driving direction, ~1 m apart"),
    _f("lanes.left", pa.list_(POLYLINE), "m", "per lane: left edge, point for point with the centre"),
    _f("lanes.right", pa.list_(POLYLINE), "m", "per lane: right edge, point for point with the centre"),
    _f("lanes.width", pa.list_(pa.float32()), "m", "per lane: width"),
    _f("lanes.junction", pa.list_(pa.bool_()), None, "per lane: lies in a junction (connector or roundabout ring)"),
    _f("lanes.speed_limit", pa.list_(pa.float32()), "m/s", "per lane: speed limit"),
    _f("lanes.line_left", pa.list_(pa.int8()), None, "per lane: highway-env LineType of the left edge"),
    _f("lanes.line_right", pa.list_(pa.int8()), None, "per lane: highway-env LineType of the right edge"),
    _f("agents.kind", pa.list_(pa.int8()), None, "per agent: 0 vehicle, 1 pedestrian, 2 obstacle"),
    _f("agents.xy", pa.list_(XY), "m", "per agent: box centre"),
    _f("agents.heading", pa.list_(pa.float32()), "rad", "per agent: heading, counter-clockwise from +x"),
    _f("agents.length", pa.list_(pa.float32()), "m", "per agent: box length"),
    _f("agents.width", pa.list_(pa.float32()), "m", "per agent: box width"),
    _f("agents.height", pa.list_(pa.float32()), "m", "per agent: box height"),
    _f("agents.speed", pa.list_(pa.float32()), "m/s", "per agent: speed"),
    _f("lights.xy", pa.list_(XY), "m", "per traffic light: stop-line centre"),
    _f("lights.heading", pa.list_(pa.float32()), "rad", "per traffic light: driving direction of the approach"),
    _f("lights.width", pa.list_(pa.float32()), "m", "per traffic light: stop-line length"),
    _f("lights.state", pa.list_(pa.int8()), None, "per traffic light: 0 none, 1 green, 2 yellow, 3 red"),
    _f("crosswalks.corners", pa.list_(pa.list_(XY, 4)), "m", "per crosswalk: the 4 ground corners"),
]
RAW_SCENE_SCHEMA = pa.schema(RAW_SCENE_FIELDS)
_TYPES = {f.name: f.type for f in RAW_SCENE_FIELDS}

# (column, attribute of the set, numpy dtype, per-item shape) of the per-item arrays
_AGENTS = [
    ("agents.kind", "kind", np.int8, ()),
    ("agents.xy", "xy", np.float32, (2,)),
    ("agents.heading", "heading", np.float32, ()),
    ("agents.length", "length", np.float32, ()),
    ("agents.width", "width", np.float32, ()),
    ("agents.height", "height", np.float32, ()),
    ("agents.speed", "speed", np.float32, ()),
]
_LIGHTS = [
    ("lights.xy", "xy", np.float32, (2,)),
    ("lights.heading", "heading", np.float32, ()),
    ("lights.width", "width", np.float32, ()),
    ("lights.state", "state", np.int8, ()),
]
_LANES = [
    ("lanes.id", "ids", np.int32, ()),
    ("lanes.width", "width", np.float32, ()),
    ("lanes.junction", "junction", np.bool_, ()),
    ("lanes.speed_limit", "speed_limit", np.float32, ()),
    ("lanes.line_left", "line_left", np.int8, ()),
    ("lanes.line_right", "line_right", np.int8, ()),
]
_POLYLINES = [("lanes.centre", "centre"), ("lanes.left", "left"), ("lanes.right", "right")]
# numpy dtype and per-value shape of each column's innermost values
_LAYOUT: dict[str, tuple[type, tuple[int, ...]]] = {
    "ego_pose": (np.float64, (3,)),
    "ego_speed": (np.float64, ()),
    "ego_size": (np.float64, (2,)),
    "ego_lane": (np.int32, ()),
    "signal": (np.int8, ()),
    "target_point": (np.float32, (2,)),
    "route_lanes": (np.int32, ()),
    "plan_path": (np.float32, (2,)),
    **{name: (np.float32, (2,)) for name, _ in _POLYLINES},
    **{name: (dtype, shape) for name, _, dtype, shape in _AGENTS + _LIGHTS + _LANES},
    "crosswalks.corners": (np.float32, (4, 2)),
}


# -- encoding -------------------------------------------------------------------------


def _leaf(values: np.ndarray, type_: pa.DataType) -> pa.Array:
    """An array of ``type_`` (primitive or nested fixed_size_list) from ``(N, *shape)`` values."""
    if pa.types.is_fixed_size_list(type_):
        n = len(values)
        child = _leaf(values.reshape(n * type_.list_size, *values.shape[2:]), type_.value_type)
        return pa.FixedSizeListArray.from_arrays(child, type=type_)
    return pa.array(np.ascontiguousarray(values).reshape(-1), type=type_)


def _offsets(counts: Sequence[int]) -> pa.Array:
    return pa.array(np.concatenate([[0], np.cumsum(counts, dtype=np.int64)]).astype(np.int32))


def _ragged(items: list[np.ndarray], type_: pa.ListType, dtype: type, shape: tuple[int, ...]) -> pa.Array:
    """A list column from one ``(n_i, *shape)`` array per frame."""
    items = [np.asarray(a, dtype).reshape(-1, *shape) for a in items]
    values = np.concatenate(items) if items else np.zeros((0, *shape), dtype)
    return pa.ListArray.from_arrays(_offsets([len(a) for a in items]), _leaf(values, type_.value_type), type=type_)


def _check_lengths(what: str, arrays: dict[str, np.ndarray]) -> None:
    lengths = {k: len(v) for k, v in arrays.items()}
    if len(set(lengths.values())) > 1:
        raise ValueError(f"{what}: arrays of different lengths {lengths}")


def _lane_points(lanes: LaneSet) -> tuple[np.ndarray, dict[str, np.ndarray]]:
    """Lane offsets (L+1,) and the three polylines, checked against each other."""
    offsets = np.asarray(lanes.offsets, np.int64).reshape(-1)
    polylines = {attr: np.asarray(getattr(lanes, attr), np.float32).reshape(-1, 2) for _, attr in _POLYLINES}
    n_points = len(polylines["centre"])
    if len(offsets) != len(lanes.ids) + 1 or offsets[0] != 0 or offsets[-1] != n_points or np.any(np.diff(offsets) < 0):
        raise ValueError(
            f"lanes: offsets {offsets.tolist()} do not split {n_points} points into {len(lanes.ids)} lanes"
        )
    _check_lengths("lanes polylines", polylines)
    return offsets, polylines


def scenes_to_columns(scenes: Sequence[SceneState]) -> dict[str, pa.Array]:
    """The ``RAW_SCENE_FIELDS`` columns of a run of frames, keyed by column name."""
    cols: dict[str, pa.Array] = {}
    n = len(scenes)

    def fixed(name: str, values: list[Any], dtype: type, shape: tuple[int, ...]) -> None:
        arr = np.asarray(values, dtype).reshape(n, *shape)
        cols[P + name] = _leaf(arr, _TYPES[P + name])

    fixed("ego_pose", [s.ego_pose for s in scenes], np.float64, (3,))
    fixed("ego_speed", [s.ego_speed for s in scenes], np.float64, ())
    fixed("ego_size", [s.ego_size for s in scenes], np.float64, (2,))
    fixed("ego_lane", [s.ego_lane for s in scenes], np.int32, ())
    fixed("signal", [s.signal for s in scenes], np.int8, ())
    fixed("target_point", [s.target_point for s in scenes], np.float32, (2,))
    cols[P + "route_lanes"] = _ragged([s.route_lanes for s in scenes], _TYPES[P + "route_lanes"], np.int32, ())
    cols[P + "plan_path"] = _ragged([s.plan_path for s in scenes], _TYPES[P + "plan_path"], np.float32, (2,))

    for group, attrs in (("agents", _AGENTS), ("lights", _LIGHTS), ("lanes", _LANES)):
        sets = [getattr(s, group) for s in scenes]
        for s in sets:
            _check_lengths(group, {attr: np.asarray(getattr(s, attr)) for _, attr, _, _ in attrs})
        for name, attr, dtype, shape in attrs:
            cols[P + name] = _ragged([getattr(s, attr) for s in sets], _TYPES[P + name], dtype, shape)
    corners = [np.asarray(s.crosswalks.corners, np.float32).reshape(-1, 4, 2) for s in scenes]
    cols[P + "crosswalks.corners"] = _ragged(corners, _TYPES[P + "crosswalks.corners"], np.float32, (4, 2))

    # Polylines: frame -> lane offsets, then lane -> point offsets over all frames' points.
    lane_data = [_lane_points(s.lanes) for s in scenes]
    frame_offsets = _offsets([len(o) - 1 for o, _ in lane_data])
    point_base = np.concatenate([[0], np.cumsum([o[-1] for o, _ in lane_data], dtype=np.int64)])
    lane_offsets = np.concatenate([[0]] + [o[1:] + point_base[i] for i, (o, _) in enumerate(lane_data)])
    lane_offsets = pa.array(lane_offsets.astype(np.int32))
    for name, attr in _POLYLINES:
        points = np.concatenate([p[attr] for _, p in lane_data]) if lane_data else np.zeros((0, 2), np.float32)
        per_lane = pa.ListArray.from_arrays(lane_offsets, _leaf(points, XY), type=POLYLINE)
        cols[P + name] = pa.ListArray.from_arrays(frame_offsets, per_lane, type=_TYPES[P + name])
    return {f.name: cols[f.name] for f in RAW_SCENE_FIELDS}


# -- decoding -------------------------------------------------------------------------


def _whole(col: pa.Array | pa.ChunkedArray, name: str) -> pa.Array:
    arr = col.combine_chunks() if isinstance(col, pa.ChunkedArray) else col
    if arr.null_count:
        raise ValueError(f"column {name!r} has nulls")
    return arr


def _leaf_np(arr: pa.Array, dtype: type, shape: tuple[int, ...]) -> np.ndarray:
    """``(N, *shape)`` numpy values of a primitive or nested fixed_size_list array."""
    n = len(arr)
    while pa.types.is_fixed_size_list(arr.type):
        arr = arr.flatten()
    return arr.to_numpy(zero_copy_only=False).astype(dtype, copy=False).reshape(n, *shape)


def _list_np(arr: pa.Array, dtype: type, shape: tuple[int, ...]) -> tuple[np.ndarray, np.ndarray]:
    """Offsets ``(N+1,)`` and values ``(M, *shape)`` of a list array."""
    return arr.offsets.to_numpy().astype(np.int64), _leaf_np(arr.values, dtype, shape)


def scenes_from_columns(columns: Mapping[str, pa.Array | pa.ChunkedArray] | pa.Table) -> list[SceneState]:
    """The scenes of a run of frames from their ``scene.*`` columns (a table or a name -> array map)."""
    if isinstance(columns, pa.Table):
        columns = {name: columns.column(name) for name in columns.column_names}
    missing = [f.name for f in RAW_SCENE_FIELDS if f.name not in columns]
    if missing:
        raise ValueError(f"scene columns missing: {missing}")
    arrays = {f.name: _whole(columns[f.name], f.name) for f in RAW_SCENE_FIELDS}
    n = len(arrays[P + "ego_pose"])

    def fixed(name: str, dtype: type, shape: tuple[int, ...]) -> np.ndarray:
        return _leaf_np(arrays[P + name], dtype, shape)

    def ragged(name: str, dtype: type, shape: tuple[int, ...]) -> tuple[np.ndarray, np.ndarray]:
        return _list_np(arrays[P + name], dtype, shape)

    ego_pose, ego_speed = fixed("ego_pose", np.float64, (3,)), fixed("ego_speed", np.float64, ())
    ego_size, ego_lane = fixed("ego_size", np.float64, (2,)), fixed("ego_lane", np.int32, ())
    signal, target = fixed("signal", np.int8, ()), fixed("target_point", np.float32, (2,))
    route, plan = ragged("route_lanes", np.int32, ()), ragged("plan_path", np.float32, (2,))
    groups = {
        group: {attr: ragged(name, dtype, shape) for name, attr, dtype, shape in attrs}
        for group, attrs in (("agents", _AGENTS), ("lights", _LIGHTS), ("lanes", _LANES))
    }
    corners = ragged("crosswalks.corners", np.float32, (4, 2))

    # Polylines: (frame -> lane offsets, lane -> point offsets, points) per column.
    polylines = {}
    for name, attr in _POLYLINES:
        col = arrays[P + name]
        polylines[attr] = (
            col.offsets.to_numpy().astype(np.int64),
            col.values.offsets.to_numpy().astype(np.int64),
            _leaf_np(col.values.values, np.float32, (2,)),
        )
    c_frames, c_lanes, _ = polylines["centre"]
    for name, attr in _POLYLINES[1:]:
        frames, lanes, _ = polylines[attr]
        if not (
            np.array_equal(np.diff(frames), np.diff(c_frames))
            and np.array_equal(
                np.diff(lanes[frames[0] : frames[-1] + 1]), np.diff(c_lanes[c_frames[0] : c_frames[-1] + 1])
            )
        ):
            raise ValueError(f"column {P + name!r} does not have the lanes and points of {P + 'lanes.centre'!r}")

    def part(offsets_values: tuple[np.ndarray, np.ndarray], i: int) -> np.ndarray:
        offsets, values = offsets_values
        return values[offsets[i] : offsets[i + 1]].copy()

    scenes = []
    for i in range(n):
        drawn = {}
        for attr, (frames, lanes, pts) in polylines.items():
            bounds = lanes[frames[i] : frames[i + 1] + 1]
            drawn[attr] = pts[bounds[0] : bounds[-1]].copy()
            if attr == "centre":
                lane_offsets = (bounds - bounds[0]).astype(np.int32)
        lane_set = LaneSet(offsets=lane_offsets, **drawn, **{attr: part(v, i) for attr, v in groups["lanes"].items()})
        scenes.append(
            SceneState(
                ego_pose=ego_pose[i].copy(),
                ego_speed=float(ego_speed[i]),
                ego_size=ego_size[i].copy(),
                ego_lane=int(ego_lane[i]),
                lanes=lane_set,
                agents=AgentSet(**{attr: part(v, i) for attr, v in groups["agents"].items()}),
                lights=LightSet(**{attr: part(v, i) for attr, v in groups["lights"].items()}),
                crosswalks=CrosswalkSet(part(corners, i)),
                route_lanes=part(route, i),
                plan_path=part(plan, i),
                signal=int(signal[i]),
                target_point=target[i].copy(),
            )
        )
    return scenes


def frame_arrays(
    columns: Mapping[str, pa.Array | pa.ChunkedArray] | pa.Table, names: Sequence[str]
) -> dict[str, tuple[list[np.ndarray], np.ndarray]]:
    """Some ``scene.*`` columns of a run of frames as flat numpy arrays, no ``SceneState`` built.

    The fast path for readers that work on many frames at once (the labeller).

    :param names: column names without the ``scene.`` prefix (``"lanes.centre"``)
    :return: per name ``(offsets, values)``: ``offsets`` has one int64 array per list
        level, each from 0 (a lane polyline column: frame -> lane ``(F+1,)``, then lane ->
        point ``(L+1,)``; a per-frame column: none), and ``values`` the innermost values,
        ``(N, *shape)`` in the dtype the column stores
    """
    if isinstance(columns, pa.Table):
        columns = {name: columns.column(name) for name in columns.column_names}
    out = {}
    for name in names:
        if P + name not in columns:
            raise ValueError(f"scene column missing: {P + name!r}")
        arr = _whole(columns[P + name], P + name)
        offsets = []
        while pa.types.is_list(arr.type):
            o = arr.offsets.to_numpy().astype(np.int64)
            offsets.append(o - o[0])
            arr = arr.flatten()  # the values of this (possibly sliced) array's rows only
        dtype, shape = _LAYOUT[name]
        out[name] = offsets, _leaf_np(arr, dtype, shape)
    return out


def scene_from_row(row: Mapping[str, Any]) -> SceneState:
    """The scene of one frame from its row as Python values (``Dataset.read_frame``)."""
    missing = [f.name for f in RAW_SCENE_FIELDS if f.name not in row]
    if missing:
        raise ValueError(f"scene columns missing: {missing}")
    return scenes_from_columns({f.name: pa.array([row[f.name]], type=f.type) for f in RAW_SCENE_FIELDS})[0]
