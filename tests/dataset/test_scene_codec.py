"""Scene codec: exact round trip of random SceneStates through Arrow columns and rows."""

from __future__ import annotations

import dataclasses

import numpy as np
import pyarrow as pa
import pytest
from dataset_helpers import random_scene
from hypothesis import given, settings
from hypothesis import strategies as st
from hypothesis.extra.numpy import arrays

from php_cli.dataset.scene_codec import (
    RAW_SCENE_FIELDS,
    RAW_SCENE_SCHEMA,
    scene_from_row,
    scenes_from_columns,
    scenes_to_columns,
)
from php_cli.world.scene import AgentSet, CrosswalkSet, LaneSet, LightSet, SceneState

f32 = st.floats(width=32, allow_nan=True, allow_infinity=True)
f64 = st.floats(allow_nan=True, allow_infinity=True)


def _arr(dtype, shape, elements=None):
    return arrays(dtype, shape, elements=elements)


def _ints(dtype):
    info = np.iinfo(dtype)
    return st.integers(int(info.min), int(info.max))


@st.composite
def lane_sets(draw):
    counts = draw(st.lists(st.integers(0, 4), max_size=4))
    n = len(counts)
    p = sum(counts)
    return LaneSet(
        ids=draw(_arr(np.int32, n, _ints(np.int32))),
        offsets=np.concatenate([[0], np.cumsum(counts)]).astype(np.int32),
        centre=draw(_arr(np.float32, (p, 2), f32)),
        left=draw(_arr(np.float32, (p, 2), f32)),
        right=draw(_arr(np.float32, (p, 2), f32)),
        width=draw(_arr(np.float32, n, f32)),
        junction=draw(_arr(np.bool_, n)),
        speed_limit=draw(_arr(np.float32, n, f32)),
        line_right=draw(_arr(np.int8, n, _ints(np.int8))),
        line_left=draw(_arr(np.int8, n, _ints(np.int8))),
    )


@st.composite
def scene_states(draw):
    a = draw(st.integers(0, 3))
    s = draw(st.integers(0, 3))
    agents = AgentSet(
        kind=draw(_arr(np.int8, a, st.integers(0, 2))),
        xy=draw(_arr(np.float32, (a, 2), f32)),
        heading=draw(_arr(np.float32, a, f32)),
        length=draw(_arr(np.float32, a, f32)),
        width=draw(_arr(np.float32, a, f32)),
        height=draw(_arr(np.float32, a, f32)),
        speed=draw(_arr(np.float32, a, f32)),
    )
    lights = LightSet(
        xy=draw(_arr(np.float32, (s, 2), f32)),
        heading=draw(_arr(np.float32, s, f32)),
        width=draw(_arr(np.float32, s, f32)),
        state=draw(_arr(np.int8, s, st.integers(0, 3))),
    )
    return SceneState(
        ego_pose=draw(_arr(np.float64, 3, f64)),
        ego_speed=draw(f64),
        ego_size=draw(_arr(np.float64, 2, f64)),
        ego_lane=draw(_ints(np.int32)),
        lanes=draw(lane_sets()),
        agents=agents,
        lights=lights,
        crosswalks=CrosswalkSet(draw(_arr(np.float32, (draw(st.integers(0, 2)), 4, 2), f32))),
        route_lanes=draw(_arr(np.int32, draw(st.integers(0, 4)), _ints(np.int32))),
        plan_path=draw(_arr(np.float32, (draw(st.integers(0, 5)), 2), f32)),
        signal=draw(st.integers(0, 3)),
        target_point=draw(_arr(np.float32, 2, f32)),
    )


def _same(a, b, where="scene"):
    """Exact equality: same types, dtypes, shapes and bytes (NaN and -0.0 included)."""
    if dataclasses.is_dataclass(a):
        assert type(a) is type(b), where
        for f in dataclasses.fields(a):
            _same(getattr(a, f.name), getattr(b, f.name), f"{where}.{f.name}")
    elif isinstance(a, np.ndarray):
        assert isinstance(b, np.ndarray) and a.dtype == b.dtype and a.shape == b.shape, where
        assert a.tobytes() == b.tobytes(), where
    else:
        assert type(a) is type(b), where
        assert np.asarray(a).tobytes() == np.asarray(b).tobytes(), where


@settings(max_examples=60, deadline=None)
@given(st.lists(scene_states(), max_size=5), st.integers(0, 5))
def test_round_trip_columns_rows_and_slices(scenes, start):
    cols = scenes_to_columns(scenes)
    assert list(cols) == [f.name for f in RAW_SCENE_FIELDS]
    table = pa.table(cols)
    assert all(table.schema.field(f.name).type == f.type for f in RAW_SCENE_FIELDS)
    for a, b in zip(scenes_from_columns(table), scenes, strict=True):
        _same(a, b)
    start = min(start, len(scenes))
    for a, b in zip(scenes_from_columns(table.slice(start)), scenes[start:], strict=True):
        _same(a, b)  # sliced arrays keep their offsets
    for row, b in zip(table.to_pylist(), scenes, strict=True):
        _same(scene_from_row(row), b)


def test_chunked_columns_decode():
    rng = np.random.default_rng(0)
    scenes = [random_scene(rng) for _ in range(6)]
    table = pa.concat_tables([pa.table(scenes_to_columns(scenes[:2])), pa.table(scenes_to_columns(scenes[2:]))])
    assert table.column("scene.lanes.centre").num_chunks == 2
    for a, b in zip(scenes_from_columns(table), scenes, strict=True):
        _same(a, b)


def test_fields_are_prefixed_and_described():
    assert all(f.name.startswith("scene.") and f.metadata[b"description"] for f in RAW_SCENE_FIELDS)
    assert RAW_SCENE_SCHEMA.field("scene.lanes.centre").type == pa.list_(pa.list_(pa.list_(pa.float32(), 2)))


def test_bad_lane_offsets_are_refused():
    lanes = LaneSet.empty()
    lanes.offsets = np.array([0, 3], np.int32)
    scene = SceneState(np.zeros(3), 0.0, np.ones(2), -1, lanes, AgentSet.empty(), LightSet.empty())
    with pytest.raises(ValueError, match="offsets"):
        scenes_to_columns([scene])


def test_inconsistent_agents_are_refused():
    agents = AgentSet.empty()
    agents.kind = np.zeros(2, np.int8)
    scene = SceneState(np.zeros(3), 0.0, np.ones(2), -1, LaneSet.empty(), agents, LightSet.empty())
    with pytest.raises(ValueError, match="agents"):
        scenes_to_columns([scene])


def test_missing_scene_column():
    with pytest.raises(ValueError, match="scene columns missing"):
        scene_from_row({"scene.ego_pose": [0.0, 0.0, 0.0]})
