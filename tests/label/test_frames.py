"""php_cli.label.frames and label_frames: many frames at once, exactly as one at a time."""

from __future__ import annotations

from dataclasses import fields

import numpy as np
import pytest

from php_cli.dataset.scene_codec import scenes_from_columns
from php_cli.gen.config import GenConfig
from php_cli.gen.episode import generate_episode, work_plan
from php_cli.label.config import LabelConfig
from php_cli.label.double_edge import LABEL_KEYS, label_batch, label_frames, label_scene, unstack_label
from php_cli.label.frames import LABEL_SCENE_COLUMNS, SceneFrames
from php_cli.sensors.weather import WEATHERS

CONFIGS = [
    LabelConfig(),
    LabelConfig(nd=4, np=6, plan_distance=12.5, min_length=3.0),  # fewer lanes than in view, a short plan
    LabelConfig(bev_range=(-4.0, -6.0, 9.0, 5.0)),  # a box the lanes cross at odd places
]


@pytest.fixture(scope="module")
def episodes():
    """Simulated raw episodes (tiny images): a town with junctions and one with a roundabout."""
    cfg = GenConfig(towns=["city", "roundabout_town"], weathers=list(WEATHERS), episodes=2, frames=12,
                    image_size=(32, 24))  # fmt: skip
    tables = [generate_episode(unit, cfg).table for unit in work_plan(cfg)]
    assert all(t is not None and t.num_rows == 12 for t in tables)
    return tables


def _same_bits(a: dict[str, np.ndarray], b: dict[str, np.ndarray]) -> None:
    for key in LABEL_KEYS:
        assert a[key].dtype == b[key].dtype and a[key].shape == b[key].shape, key
        assert a[key].tobytes() == b[key].tobytes(), key


@pytest.mark.parametrize("cfg", CONFIGS, ids=["default", "small", "odd-box"])
def test_an_episode_at_once_is_each_frame_alone(episodes, cfg):
    for table in episodes:
        scenes = scenes_from_columns(table)
        batch = label_frames(SceneFrames.from_columns(table), cfg)
        if cfg == CONFIGS[0]:  # the scenes exercise every part of the label
            assert batch["valid"].any(axis=1).all() and batch["plan"].any()
            assert (batch["occ"][batch["valid"]] == 0).any()
        for i, scene in enumerate(scenes):
            assert unstack_label(batch, i).equals(label_scene(scene, cfg)), i
        _same_bits(label_batch(scenes, cfg), batch)
        # any run of frames, in any grouping, gives the same labels
        part = label_frames(SceneFrames.from_columns(table.slice(3, 5)), cfg)
        _same_bits(part, {k: v[3:8] for k, v in batch.items()})


def test_from_columns_reads_only_the_label_columns_and_equals_from_scenes(episodes):
    table = episodes[0].slice(2, 6)
    needed = table.select(["scene." + name for name in LABEL_SCENE_COLUMNS])
    a, b = SceneFrames.from_columns(needed), SceneFrames.from_scenes(scenes_from_columns(table))
    for f in fields(SceneFrames):
        x, y = getattr(a, f.name), getattr(b, f.name)
        assert x.shape == y.shape and np.array_equal(x, y), f.name
    assert len(a) == 6


def test_scene_frames_of_no_scenes_and_empty_scenes(sb):
    cfg = LabelConfig()
    assert label_frames(SceneFrames.from_scenes([]), cfg)["points"].shape == (0, 30, 20, 2)
    empty = sb.scene([])
    one = sb.scene([sb.lane(3, sb.straight((-10, 0), (30, 0)))], boxes=[(5, 0, 0, 4, 2)], ego_lane=3, route=[3],
                   plan_path=sb.straight((0, 0), (30, 0)))  # fmt: skip
    batch = label_batch([empty, one, empty], cfg)
    assert batch["valid"].sum(axis=1).tolist() == [0, 1, 0]
    for i, scene in enumerate([empty, one, empty]):
        assert unstack_label(batch, i).equals(label_scene(scene, cfg))


def test_from_columns_refuses_edges_unlike_the_centres(episodes):
    cols = {name: episodes[0].column(name) for name in episodes[0].column_names}
    other = episodes[1].column("scene.lanes.left")
    assert other.to_pylist() != cols["scene.lanes.left"].to_pylist()  # another town: other lanes and points
    with pytest.raises(ValueError, match="lanes.left"):
        SceneFrames.from_columns(dict(cols, **{"scene.lanes.left": other}))
    with pytest.raises(ValueError, match="scene.agents.xy"):
        SceneFrames.from_columns({k: v for k, v in cols.items() if k != "scene.agents.xy"})
