"""The labelled dataset: building it from a raw one, its meta, resume, workers, and the joined reader."""

from __future__ import annotations

import json
import shutil

import numpy as np
import pyarrow.parquet as pq
import pytest
from raw_fixture import CAMERA_COLOURS, EPISODES, IMAGE_SIZE, write_raw

from php_cli.dataset.config_io import ConfigError
from php_cli.dataset.format import DatasetError, file_sha256, sidecar_path
from php_cli.dataset.reader import Dataset
from php_cli.dataset.scene_codec import scene_from_row
from php_cli.draw import GAP
from php_cli.label import dataset as label_ds
from php_cli.label.config import LabelConfig
from php_cli.label.dataset import label_dataset, raw_fingerprint, staging_path
from php_cli.label.double_edge import LABEL_KEYS, label_scene
from php_cli.label.reader import LabelledDataset
from php_cli.label.view import ATTRIBUTES, COLOURS, agent_boxes, bev_panel, draw_planned_lane, render_frame
from php_cli.sensors.camera import CameraRig

FRAMES = sum(n for _, _, n in EPISODES)


@pytest.fixture(scope="module")
def raw(tmp_path_factory):
    return write_raw(tmp_path_factory.mktemp("raw") / "raw")


@pytest.fixture(scope="module")
def labelled(raw, tmp_path_factory):
    out = tmp_path_factory.mktemp("labelled") / "labelled"
    summary = label_dataset(raw, out)
    return out, summary


def data_digests(root):
    return {p.name: file_sha256(p) for p in sorted((root / "data").glob("shard-*.parquet"))}


def test_summary(labelled):
    out, summary = labelled
    assert list(summary) == ["out", "frames", "seconds", "mean_lanes_per_frame", "plan_fraction", "occupied_fraction"]
    assert summary["out"] == str(out) and summary["frames"] == FRAMES
    assert summary["mean_lanes_per_frame"] > 5
    assert 0 < summary["plan_fraction"] < 0.5 and 0 < summary["occupied_fraction"] < 0.5
    assert not staging_path(out).exists()


def test_episodes_and_info_follow_the_raw_dataset(raw, labelled):
    out, _ = labelled
    r, lab = Dataset(raw), Dataset(out)
    assert lab.kind == "labelled" and len(lab) == len(r) == FRAMES
    assert lab.episode_indexes() == r.episode_indexes()
    for i in r.episode_indexes():
        assert lab.episode_key(i) == r.episode_key(i)
        assert lab.episode_meta(i)["frames"] == r.episode_meta(i)["frames"]
    info = lab.info
    assert info["config"] == LabelConfig().to_dict()
    assert info["fps"] == r.info["fps"] and info["cameras"] == r.info["cameras"]
    ref = info["raw"]
    assert ref["path"] == str(raw.resolve()) and (out / ref["relative_path"]).resolve() == raw.resolve()
    assert ref["format_version"] == r.info["format_version"] and ref["counts"] == r.info["counts"]
    assert ref["fingerprint"] == raw_fingerprint(r)
    sidecars = [json.loads(sidecar_path(raw, s).read_text())["sha256"] for s in r.shard_numbers()]
    assert [s["sha256"] for s in ref["shards"]] == sidecars
    assert [c for c in info["features"] if c.startswith("label.")] == [f"label.{k}" for k in LABEL_KEYS]
    assert not [c for c in info["features"] if c.startswith("image.")]  # labels only: images stay in the raw dataset


def test_frame_has_images_and_labels(labelled):
    ds = LabelledDataset(labelled[0])
    assert len(ds) == FRAMES
    frame = ds.frame(0)
    assert list(frame["images"]) == ["front", "left", "right", "back"]
    for name, image in frame["images"].items():
        assert image.shape == (IMAGE_SIZE[1], IMAGE_SIZE[0], 3) and image.dtype == np.uint8
        assert np.abs(image.reshape(-1, 3).mean(axis=0) - CAMERA_COLOURS[name]).max() < 6  # RGB, not BGR
    assert frame["target_point"].shape == (2,) and frame["target_point"].dtype == np.float32
    assert frame["ego_speed"] == pytest.approx(4.0)
    label = frame["label"]
    assert label.points.shape == (30, 20, 2) and label.occ.shape == (30, 20) and label.int.shape == (30,)
    assert label.num_valid > 0 and label.plan.any()
    np.testing.assert_array_equal(frame["target_point"], label.target_point)


def test_labels_equal_label_scene_on_the_stored_scene(raw, labelled):
    ds, r = LabelledDataset(labelled[0]), Dataset(raw)
    for i in range(len(ds)):
        episode, frame = ds.locate(i)
        assert ds.index(episode, frame) == i
        scene = scene_from_row(r.read_frame(episode, frame))
        assert ds.label(i).equals(label_scene(scene, ds.config)), (episode, frame)


def test_batch_stacks_frames_in_the_order_asked(labelled):
    ds = LabelledDataset(labelled[0])
    order = [4, 0, 4, FRAMES - 1, -1]
    batch = ds.batch(order)
    assert batch["images"]["front"].shape == (5, IMAGE_SIZE[1], IMAGE_SIZE[0], 3)
    assert batch["label"]["points"].shape == (5, 30, 20, 2)
    for j, i in enumerate(order):
        frame = ds.frame(i)
        assert (batch["episode_index"][j], batch["frame_index"][j]) == (frame["episode_index"], frame["frame_index"])
        assert frame["label"].equals(ds.label(i))
        np.testing.assert_array_equal(batch["label"]["occ"][j], frame["label"].occ)
        np.testing.assert_array_equal(batch["images"]["back"][j], frame["images"]["back"])
        assert batch["ego_speed"][j] == np.float32(frame["ego_speed"])
    with pytest.raises(IndexError):
        ds.frame(FRAMES)


def test_relabel_with_another_config(raw, tmp_path):
    cfg = LabelConfig(bev_range=(-10.0, -15.0, 30.0, 15.0), nd=10, np=10, plan_distance=20.0)
    summary = label_dataset(raw, tmp_path / "small", cfg)
    assert summary["frames"] == FRAMES
    ds = LabelledDataset(tmp_path / "small")
    assert ds.config == cfg
    label = ds.frame(3)["label"]
    assert label.points.shape == (10, 10, 2) and label.plan.shape == (10, 10)
    pts = label.points[label.valid]
    assert pts[..., 0].min() >= -10 and pts[..., 0].max() <= 30 and np.abs(pts[..., 1]).max() <= 15


def test_any_worker_count_gives_the_same_dataset(raw, labelled, tmp_path):
    out, _ = labelled
    label_dataset(raw, tmp_path / "w2", workers=2)
    assert data_digests(tmp_path / "w2") == data_digests(out)
    assert pq.read_table(tmp_path / "w2" / "meta/episodes.parquet").equals(pq.read_table(out / "meta/episodes.parquet"))


class Interrupt(KeyboardInterrupt):
    pass


def interrupt_after(n_episodes):
    def progress(total):
        seen = []

        def tick(frames):
            seen.append(frames)
            if len(seen) == n_episodes:
                raise Interrupt()

        return tick

    return progress


def test_resume_after_an_abandoned_run(raw, labelled, tmp_path, monkeypatch):
    out = tmp_path / "lab"
    with pytest.raises(Interrupt):
        label_dataset(raw, out, max_shard_bytes=1, progress=interrupt_after(2))
    assert not out.exists()
    partial = staging_path(out)
    assert len(list((partial / "data").glob("shard-*.parquet"))) == 2

    with pytest.raises(DatasetError, match="another config"):
        label_dataset(raw, out, LabelConfig(nd=12), resume=True)
    assert partial.exists() and not out.exists()

    calls = []
    real = label_ds.read_episode
    monkeypatch.setattr(label_ds, "read_episode", lambda ds, i: calls.append(i) or real(ds, i))
    summary = label_dataset(raw, out, resume=True, max_shard_bytes=1)
    assert calls == [2]  # only the episode the abandoned run had not finished
    assert summary["frames"] == FRAMES and not partial.exists()
    assert summary["plan_fraction"] == pytest.approx(labelled[1]["plan_fraction"])
    a, b = LabelledDataset(out), LabelledDataset(labelled[0])
    assert all(a.label(i).equals(b.label(i)) for i in range(FRAMES))


def test_a_new_run_discards_an_abandoned_one(raw, tmp_path):
    out = tmp_path / "lab"
    with pytest.raises(Interrupt):
        label_dataset(raw, out, max_shard_bytes=1, progress=interrupt_after(1))
    assert staging_path(out).exists()
    assert label_dataset(raw, out)["frames"] == FRAMES
    assert not staging_path(out).exists()


@pytest.mark.parametrize("part", ["label_frames", "read_episode"])  # the labeller, the reader (a thread)
def test_a_failing_run_leaves_nothing(raw, tmp_path, monkeypatch, part):
    def boom(*args):
        raise RuntimeError(f"{part} broke")

    monkeypatch.setattr(label_ds, part, boom)
    with pytest.raises(RuntimeError):
        label_dataset(raw, tmp_path / "lab")
    assert list(tmp_path.iterdir()) == []


def test_resume_labels_the_episodes_a_grown_raw_dataset_gained(tmp_path):
    raw = write_raw(tmp_path / "raw", EPISODES[:2])
    out = tmp_path / "lab"
    assert label_dataset(raw, out)["frames"] == 7
    write_raw(raw, EPISODES, resume=True)  # the raw run continued: one more episode
    with pytest.raises(DatasetError, match="changed"):
        LabelledDataset(out)
    assert label_dataset(raw, out, resume=True)["frames"] == FRAMES
    assert len(LabelledDataset(out)) == FRAMES


def test_resume_accepts_a_dataset_labelled_before_a_config_key_existed(tmp_path):
    # A labelled dataset written before LabelConfig.occupancy has no such key in its config;
    # it was labelled with the default, so resuming it with the default config must go on.
    raw = write_raw(tmp_path / "raw", EPISODES[:2])
    out = tmp_path / "lab"
    label_dataset(raw, out)
    info = json.loads((out / "meta/info.json").read_text())
    del info["config"]["occupancy"]
    (out / "meta/info.json").write_text(json.dumps(info))
    write_raw(raw, EPISODES, resume=True)
    assert label_dataset(raw, out, resume=True)["frames"] == FRAMES
    with pytest.raises(DatasetError, match="another config"):
        label_dataset(raw, out, LabelConfig(occupancy="strip"), resume=True)


def test_overwrite_replaces_only_when_finished(raw, tmp_path):
    out = tmp_path / "lab"
    label_dataset(raw, out, LabelConfig(nd=5))
    with pytest.raises(DatasetError, match="not empty"):
        label_dataset(raw, out)
    label_dataset(raw, out, overwrite=True)
    assert LabelledDataset(out).config.nd == 30
    assert sorted(p.name for p in tmp_path.iterdir()) == ["lab"]


def test_a_moved_raw_dataset(raw, labelled, tmp_path):
    lab = shutil.copytree(labelled[0], tmp_path / "lab")
    moved = shutil.copytree(raw, tmp_path / "elsewhere" / "raw")
    assert LabelledDataset(lab).raw.root.resolve() == raw.resolve()
    ref = json.loads((lab / "meta/info.json").read_text())["raw"]
    ref_info = json.loads((lab / "meta/info.json").read_text())
    ref_info["raw"] = {**ref, "path": str(tmp_path / "gone"), "relative_path": "../gone"}
    (lab / "meta/info.json").write_text(json.dumps(ref_info))
    with pytest.raises(DatasetError, match="not found") as e:
        LabelledDataset(lab)
    assert str(tmp_path / "gone") in str(e.value)
    ds = LabelledDataset(lab, raw=moved)
    assert len(ds) == FRAMES and ds.frame(2)["images"]["front"].shape[2] == 3


def test_moving_both_datasets_together_keeps_the_link(raw, tmp_path):
    label_dataset(raw.parent / "raw", tmp_path / "a" / "lab")
    shutil.copytree(raw, tmp_path / "a" / "raw")
    label_dataset(tmp_path / "a" / "raw", tmp_path / "a" / "lab", overwrite=True)
    shutil.move(tmp_path / "a", tmp_path / "b")
    ds = LabelledDataset(tmp_path / "b" / "lab")
    assert ds.raw.root == tmp_path / "b" / "raw"


def test_a_changed_raw_dataset_is_refused(tmp_path):
    raw = write_raw(tmp_path / "raw", EPISODES[:1])
    label_dataset(raw, tmp_path / "lab")
    shutil.rmtree(raw)
    write_raw(raw, [("straight", 0, 3)])  # same place, other content
    with pytest.raises(DatasetError, match="changed since it was labelled"):
        label_dataset(raw, tmp_path / "lab", resume=True)
    with pytest.raises(DatasetError, match="content fingerprint"):
        LabelledDataset(tmp_path / "lab")
    with pytest.raises(DatasetError, match="has no episode"):
        LabelledDataset(tmp_path / "lab", verify=False)


def test_bad_input_writes_nothing(raw, labelled, tmp_path):
    cases = [
        (tmp_path / "nope", "no such folder"),
        (labelled[0], "not a raw one"),
        (tmp_path, "not a dataset"),
    ]
    for source, message in cases:
        with pytest.raises(DatasetError, match=message):
            label_dataset(source, tmp_path / "out")
        assert not (tmp_path / "out").exists() and not staging_path(tmp_path / "out").exists()
    with pytest.raises(ConfigError, match="must be an even integer >= 4") as e:
        label_dataset(raw, tmp_path / "out", LabelConfig(np=7))
    assert e.value.key == "np"
    with pytest.raises(ConfigError, match="cannot be combined with overwrite") as e:
        label_dataset(raw, tmp_path / "out", resume=True, overwrite=True)
    assert e.value.key == "resume"
    assert not (tmp_path / "out").exists() and not staging_path(tmp_path / "out").exists()
    with pytest.raises(DatasetError, match="inside the raw dataset"):
        label_dataset(raw, raw / "labels")
    assert not (raw / "labels").exists()


# -- pictures -----------------------------------------------------------------------


def colour_pixels(image, rgb):
    return int(np.all(image == np.array(rgb, np.uint8), axis=-1).sum())


def test_bev_panels_colour_the_attributes(labelled):
    ds = LabelledDataset(labelled[0])
    label = ds.label(1)  # crossroads ahead: junction lanes, a plan, free and occupied points
    for attribute in ("int", "dir", "occ", "plan"):
        panel = bev_panel(label, ds.config, attribute, size=200)
        assert panel.dtype == np.uint8 and panel.shape[2] == 3
        assert colour_pixels(panel, COLOURS[attribute]) > 20, attribute
    label.int[:] = 0
    assert colour_pixels(bev_panel(label, ds.config, "int", size=200), COLOURS["int"]) == 0


def test_planned_lane_on_the_front_camera(labelled):
    ds = LabelledDataset(labelled[0])
    label = ds.label(1)
    cam = CameraRig.default()["front"]
    grey = np.full((224, 224, 3), 100, np.uint8)
    drawn = draw_planned_lane(grey, label, cam)
    changed = np.any(drawn != grey, axis=-1)
    assert 500 < changed.sum() < 224 * 224 / 2
    assert changed[200:].sum() > changed[:100].sum()  # on the ground, below the horizon
    ys, xs = np.nonzero(changed)
    assert drawn[ys, xs, 0].mean() > drawn[ys, xs, 2].mean()  # yellowish
    label.plan[:] = 0
    np.testing.assert_array_equal(draw_planned_lane(grey, label, cam), grey)


def test_render_frame(labelled):
    """Frame 1's four camera images in rig order above frame 1's four BEV panels, a caption line below."""
    ds = LabelledDataset(labelled[0])
    image = render_frame(ds, 1, panel=160)
    label, scene = ds.label(1), ds.scene(1)
    panels = [bev_panel(label, ds.config, a, size=160, ego_size=tuple(scene.ego_size), agents=agent_boxes(scene))
              for a in ATTRIBUTES]  # fmt: skip
    w, h = panels[0].shape[1], panels[0].shape[0]
    cam_h = round(IMAGE_SIZE[1] * w / IMAGE_SIZE[0])  # the 24x16 images scaled to the panel width
    assert image.dtype == np.uint8 and image.shape == (cam_h + GAP + h + 22, 4 * w + 3 * GAP, 3)
    for k, name in enumerate(["front", "left", "right", "back"]):
        x0 = k * (w + GAP)
        sky = image[cam_h // 4, x0 + w - 12].astype(int)  # above the horizon: no planned lane drawn there
        np.testing.assert_allclose(sky, CAMERA_COLOURS[name], atol=25, err_msg=name)
        np.testing.assert_array_equal(image[cam_h + GAP : cam_h + GAP + h, x0 : x0 + w], panels[k], err_msg=name)
    foot = image[-22:]
    assert (foot < 128).any(axis=-1).sum() > 100  # the caption's ink
