"""The end-to-end baseline: its loss by hand, its targets by hand, overfitting, checkpoints, kinds."""

from __future__ import annotations

import json
import math
from dataclasses import replace

import numpy as np
import pytest
import torch

from php_cli.dataset.config_io import ConfigError
from php_cli.label.config import LabelConfig
from php_cli.model.checkpoint import CheckpointError, load_checkpoint, save_checkpoint
from php_cli.model.config import ModelConfig, preset
from php_cli.model.e2e import E2ELoss, E2ENet
from php_cli.model.inference import Predictor, WaypointPredictor
from php_cli.sensors.camera import CameraRig
from php_cli.train.loop import TrainConfig, train
from php_cli.train.waypoints import future_waypoints

QUIET = dict(balance=0.0, junction_boost=0.0, device="cpu")


def _e2e(**e2e) -> ModelConfig:
    cfg = preset("tiny", kind="e2e")
    for k, v in e2e.items():
        setattr(cfg.e2e, k, v)
    return cfg.validate()


# -- the loss ---------------------------------------------------------------------------


def test_the_loss_on_two_waypoints_worked_by_hand():
    # errors (1, 0) and (0, 2): L1 = (1 + 0 + 0 + 2) / 4 coordinates = 0.75 m; distances 1 and 2 m,
    # ADE 1.5 m, FDE 2 m. Signal logits all 0: cross-entropy ln 4; loss = 1 * 0.75 + 0.5 * ln 4.
    loss = E2ELoss(_e2e(waypoints=2, signal=0.5))
    outputs = {"waypoints": torch.tensor([[[1.0, 0.0], [2.0, 1.0]]]), "signal": torch.zeros(1, 4)}
    gt = {"waypoints": torch.tensor([[[0.0, 0.0], [2.0, 3.0]]]), "waypoint_valid": torch.tensor([[True, True]]),
          "signal": torch.tensor([3])}  # fmt: skip
    out = loss(outputs, gt)
    assert float(out["wp"]) == pytest.approx(0.75)
    assert float(out["ade_m"]) == pytest.approx(1.5) and float(out["fde_m"]) == pytest.approx(2.0)
    assert float(out["signal"]) == pytest.approx(math.log(4))
    assert float(out["loss"]) == pytest.approx(0.75 + 0.5 * math.log(4))


def test_waypoints_the_recording_does_not_reach_are_left_out():
    # the second waypoint is invalid: its error of 2 m counts nowhere; L1 = (1 + 0) / 2 = 0.5 m
    loss = E2ELoss(_e2e(waypoints=2))
    outputs = {"waypoints": torch.tensor([[[1.0, 0.0], [2.0, 1.0]]], requires_grad=True)}
    gt = {"waypoints": torch.tensor([[[0.0, 0.0], [2.0, 3.0]]]), "waypoint_valid": torch.tensor([[True, False]]),
          "signal": torch.tensor([0])}  # fmt: skip
    out = loss(outputs, gt)
    assert float(out["wp"].detach()) == pytest.approx(0.5) and float(out["ade_m"]) == pytest.approx(1.0)
    assert float(out["signal"].detach()) == 0.0  # no head, no term
    out["loss"].backward()  # and a frame with no valid waypoint at all still has a graph
    none = loss(outputs, {**gt, "waypoint_valid": torch.tensor([[False, False]])})
    assert float(none["loss"].detach()) == 0.0
    none["loss"].backward()


# -- the targets -------------------------------------------------------------------------


def test_future_waypoints_are_the_later_poses_in_each_frames_ego_frame():
    # one episode at 2 Hz: (0, 0) heading east, (1, 0) east, (1, 1) north; a second one interleaved
    episode = np.array([0, 1, 0, 0, 1])
    t = np.array([0.0, 0.0, 0.5, 1.0, 0.5])
    pose = np.array([[0, 0, 0], [50, 50, 0], [1, 0, 0], [1, 1, np.pi / 2], [60, 50, 0]], float)
    wp, valid = future_waypoints(episode, t, pose, 2, 0.5)
    np.testing.assert_allclose(wp[0], [[1, 0], [1, 1]], atol=1e-6)  # ahead, then 1 m ahead and 1 m left
    assert valid[0].tolist() == [True, True]
    np.testing.assert_allclose(wp[2, 0], [0, 1], atol=1e-6)  # from (1, 0) east: (1, 1) is 1 m to the left
    assert valid[2].tolist() == [True, False] and valid[3].tolist() == [False, False]
    np.testing.assert_allclose(wp[1, 0], [10, 0], atol=1e-6)  # the other episode's own future, not this one's
    half, _ = future_waypoints(episode, t, pose, 1, 0.25)
    np.testing.assert_allclose(half[0, 0], [0.5, 0], atol=1e-6)  # between two recorded frames: linear in time


def test_the_training_frames_hold_waypoints_on_the_experts_path(labelled8):
    from php_cli.label.reader import LabelledDataset
    from php_cli.train.waypoints import dataset_waypoints
    from php_cli.world import geometry as geo

    ds = LabelledDataset(labelled8)
    wp, valid = dataset_waypoints(ds, 2, 0.5)
    assert valid.any() and not valid.all()  # each episode's last frames have no future recorded
    for i in np.flatnonzero(valid.all(1)):
        scene = ds.scene(int(i))
        ahead = geo.to_frame(np.asarray(scene.plan_path, float), scene.ego_pose)  # the expert's path, ego frame
        _, lateral = geo.project(ahead, wp[i].astype(float))
        assert np.abs(lateral).max() < 0.3, (i, wp[i])


# -- the network -----------------------------------------------------------------------


def test_the_network_reads_the_target_point_and_the_speed():
    torch.manual_seed(0)
    net = E2ENet(_e2e()).eval()
    images = torch.randint(0, 255, (2, 4, 3, 64, 64), dtype=torch.uint8)
    target, speed = torch.tensor([[20.0, 0.0], [20.0, 0.0]]), torch.tensor([3.0, 3.0])
    base = net(images, target, speed)["waypoints"]
    assert base.shape == (2, 4, 2)
    assert not torch.allclose(base, net(images, torch.tensor([[5.0, 10.0]] * 2), speed)["waypoints"])
    assert not torch.allclose(base, net(images, target, torch.tensor([9.0, 9.0]))["waypoints"])
    blind = E2ENet(_e2e(speed_input=False)).eval()
    a, b = blind(images, target, speed)["waypoints"], blind(images, target, speed * 3)["waypoints"]
    assert torch.equal(a, b)


def test_tiny_overfits_three_frames(labelled8, tmp_path):
    cfg = TrainConfig(preset="tiny", steps=60, batch_size=3, lr=3e-3, warmup_steps=5, log_every=1, epoch_size=3,
                      **QUIET)  # fmt: skip
    summary = train([labelled8], tmp_path / "run", _e2e(), cfg, progress=False, limit=3)
    assert summary["finished"] and summary["frames"] == 3 and summary["model"] == "e2e"
    records = [json.loads(line) for line in (tmp_path / "run" / "metrics.jsonl").read_text().splitlines()]
    first, last = records[0]["wp"], sum(r["wp"] for r in records[-5:]) / 5
    assert first / last >= 10, (first, last)
    assert set(records[-1]) >= {"loss", "wp", "signal", "ade_m", "fde_m"}


def test_a_validated_run_keeps_the_lowest_ade_and_resumes(labelled8, tmp_path):
    cfg = TrainConfig(preset="tiny", steps=4, batch_size=4, lr=1e-3, warmup_steps=1, log_every=1, epoch_size=4,
                      **QUIET)  # fmt: skip
    train([labelled8], tmp_path / "run", _e2e(), replace(cfg, stop_after=2), val=labelled8, progress=False)
    train([labelled8], tmp_path / "run", _e2e(), cfg, val=labelled8, progress=False, resume=True)
    vals = [json.loads(line)["val"] for line in (tmp_path / "run" / "metrics.jsonl").read_text().splitlines()
            if '"val"' in line]  # fmt: skip
    assert len(vals) == 4 and all({"l1_m", "ade_m", "fde_m"} <= set(v) for v in vals)
    best = load_checkpoint(tmp_path / "run" / "best.pt")
    assert best["best"] == pytest.approx(-min(v["ade_m"] for v in vals))
    assert load_checkpoint(tmp_path / "run" / "last.pt")["step"] == 4


# -- checkpoints and kinds ---------------------------------------------------------------


def _checkpoint(model, path):
    state = {"model": model.state_dict(), "model_config": model.cfg.to_dict(),
             "label_config": LabelConfig().to_dict(), "camera_rig": CameraRig.default().to_dict()}  # fmt: skip
    return save_checkpoint(state, path)


def test_a_checkpoint_round_trip_gives_the_same_waypoints(tmp_path):
    torch.manual_seed(1)
    net = E2ENet(_e2e(signal=0.5)).eval()
    loaded = WaypointPredictor.load(_checkpoint(net, tmp_path / "e2e.pt"))
    assert loaded.config == net.cfg and loaded.camera_names == ("front", "left", "right", "back")
    rng = np.random.default_rng(0)
    images = {name: rng.integers(0, 255, (48, 64, 3), dtype=np.uint8) for name in loaded.camera_names}
    pred = loaded.predict(images, np.array([15.0, -2.0], np.float32), 4.0)
    from php_cli.model.inputs import prepare_views

    views = torch.from_numpy(prepare_views(images, loaded.camera_names, (64, 64)))
    with torch.no_grad():
        out = net(views, torch.tensor([[15.0, -2.0]]), torch.tensor([4.0]))
    np.testing.assert_array_equal(pred.waypoints, out["waypoints"][0].numpy())
    assert pred.dt == 0.5 and pred.signal_prob.shape == (4,)


def test_each_predictor_refuses_the_other_kinds_checkpoint_naming_the_file(tmp_path):
    e2e = _checkpoint(E2ENet(_e2e()), tmp_path / "e2e.pt")
    php = _checkpoint(Predictor.untrained("tiny").model, tmp_path / "php.pt")
    with pytest.raises(CheckpointError, match=r"e2e\.pt: holds an e2e network .*not a php one"):
        Predictor.load(e2e)
    with pytest.raises(CheckpointError, match=r"php\.pt: holds a php network .*not an e2e one"):
        WaypointPredictor.load(php)


def test_a_config_without_kind_is_a_php_network_and_a_bad_kind_is_refused():
    old = preset("small").to_dict()
    del old["kind"], old["e2e"]  # a config saved before the e2e baseline
    assert ModelConfig.from_dict(old) == preset("small")
    with pytest.raises(ValueError, match="kind must be one of php, e2e"):
        ModelConfig.from_dict({**old, "kind": "cilrs"})
    with pytest.raises(ValueError, match="e2e.waypoints must be an integer >= 1"):
        ModelConfig.from_dict({**old, "e2e": {"waypoints": 0}})
    with pytest.raises(ConfigError, match="e2e.gru"):
        ModelConfig.from_dict({**old, "e2e": {"gru": 3}})


def test_the_e2e_network_has_the_php_networks_backbone():
    php, e2e = Predictor.untrained("small").model, E2ENet(preset("small", kind="e2e"))
    assert type(php.backbone) is type(e2e.backbone)
    assert php.backbone.state_dict().keys() == e2e.backbone.state_dict().keys()
    shapes = [v.shape for v in php.backbone.state_dict().values()]
    assert shapes == [v.shape for v in e2e.backbone.state_dict().values()]
