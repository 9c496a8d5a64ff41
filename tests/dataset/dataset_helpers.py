"""Small deterministic raw-like datasets for the dataset tests: scene columns, an image, a speed."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pyarrow as pa

from php_cli.dataset.reader import Dataset
from php_cli.dataset.scene_codec import RAW_SCENE_FIELDS, scenes_to_columns
from php_cli.dataset.writer import DatasetWriter
from php_cli.world.scene import AgentSet, CrosswalkSet, LaneSet, LightSet, SceneState

FIELDS = [
    pa.field("image.front", pa.binary(), metadata={"description": "front camera, encoded"}),
    pa.field("speed", pa.float32(), metadata={"description": "ego speed", "unit": "m/s"}),
    *RAW_SCENE_FIELDS,
]
SCHEMA = pa.schema(FIELDS)
INFO = {"fps": 2, "cameras": {"front": {"fov": 90}}, "config": {"frames": "3-6"}}
PLAN = [("town01", 0), ("town01", 1), ("town01", 2), ("town02", 0), ("town02", 5), ("town03", 1), ("town03", 2)]


def random_scene(rng: np.random.Generator) -> SceneState:
    n_lanes = int(rng.integers(0, 4))
    counts = rng.integers(0, 5, n_lanes)
    offsets = np.concatenate([[0], np.cumsum(counts)]).astype(np.int32)
    p = int(offsets[-1])

    def f32(*shape: int) -> np.ndarray:
        return rng.normal(size=shape).astype(np.float32)

    lanes = LaneSet(
        ids=rng.integers(0, 1000, n_lanes).astype(np.int32),
        offsets=offsets,
        centre=f32(p, 2),
        left=f32(p, 2),
        right=f32(p, 2),
        width=f32(n_lanes),
        junction=rng.random(n_lanes) < 0.5,
        speed_limit=f32(n_lanes),
        line_right=rng.integers(0, 4, n_lanes).astype(np.int8),
        line_left=rng.integers(0, 4, n_lanes).astype(np.int8),
    )
    a = int(rng.integers(0, 3))
    agents = AgentSet(rng.integers(0, 3, a).astype(np.int8), f32(a, 2), f32(a), f32(a), f32(a), f32(a), f32(a))
    s = int(rng.integers(0, 2))
    lights = LightSet(f32(s, 2), f32(s), f32(s), rng.integers(0, 4, s).astype(np.int8))
    return SceneState(
        ego_pose=rng.normal(size=3),
        ego_speed=float(rng.random() * 10),
        ego_size=np.array([4.8, 1.9]),
        ego_lane=int(rng.integers(-1, 100)),
        lanes=lanes,
        agents=agents,
        lights=lights,
        crosswalks=CrosswalkSet(f32(int(rng.integers(0, 2)), 4, 2)),
        route_lanes=rng.integers(0, 100, int(rng.integers(0, 4))).astype(np.int32),
        plan_path=f32(int(rng.integers(0, 5)), 2),
        signal=int(rng.integers(0, 4)),
        target_point=f32(2),
    )


def episode_scenes(town: str, seed: int) -> list[SceneState]:
    rng = np.random.default_rng([seed, sum(map(ord, town))])
    return [random_scene(rng) for _ in range(int(rng.integers(3, 7)))]


def episode_table(town: str, seed: int) -> pa.Table:
    """A deterministic episode of 3-6 frames for ``(town, seed)``."""
    scenes = episode_scenes(town, seed)
    rng = np.random.default_rng([seed, sum(map(ord, town)), 1])
    images = [rng.bytes(int(rng.integers(300, 900))) for _ in scenes]
    cols = {
        "image.front": pa.array(images, pa.binary()),
        "speed": pa.array([s.ego_speed for s in scenes], pa.float32()),
        **scenes_to_columns(scenes),
    }
    return pa.table(cols)


def key_of(i: int, town: str, seed: int) -> dict:
    return {"episode_index": i, "town": town, "seed": seed, "weather": "ClearNoon" if seed % 2 else "WetSunset"}


def write_dataset(
    root: Path, plan: list[tuple[str, int]] = PLAN, *, start_index: int = 0, kind: str = "raw", **kwargs
) -> dict:
    """Write ``plan`` (episode_index = start_index + position) and finalize; returns the info."""
    w = DatasetWriter(root, kind, SCHEMA, INFO, **kwargs)
    for i, (town, seed) in enumerate(plan):
        w.write_episode(key_of(start_index + i, town, seed), episode_table(town, seed))
    return w.finalize()


def same_columns(a: pa.Table, b: pa.Table) -> bool:
    """Equal column names and values (nullability and list item names aside)."""
    return a.column_names == b.column_names and all(a.column(n).equals(b.column(n)) for n in a.column_names)


def sorted_frames(root: Path) -> pa.Table:
    return Dataset(root).table().sort_by([("episode_index", "ascending"), ("frame_index", "ascending")])
