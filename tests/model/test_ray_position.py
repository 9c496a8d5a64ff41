"""The ray position encoding (PETR's 3D position embedding on a flat world) and the camera choice."""

from __future__ import annotations

import math

import numpy as np
import pytest
import torch

from php_cli.model.config import ModelConfig, preset
from php_cli.model.encoder import RAY_RANGE, feature_grid, ray_features
from php_cli.model.network import PHPNet, network_rig
from php_cli.sensors.camera import CameraConfig, CameraRig


def test_feature_grid_rounds_up_at_each_of_five_halvings():
    assert feature_grid((128, 128)) == (4, 4)
    assert feature_grid((224, 224)) == (7, 7)  # 224 -> 112 -> 56 -> 28 -> 14 -> 7
    # W 100 -> 50 -> 25 -> 13 -> 7 -> 4; H 60 -> 30 -> 15 -> 8 -> 4 -> 2
    assert feature_grid((100, 60)) == (2, 4)


def test_the_centre_token_looks_down_the_optical_axis_to_where_it_meets_the_ground():
    # A 90-degree front camera, 224 px, 1.6 m up at x = 1 m, tilted 0.1 rad down. On a 7 x 7 grid the
    # centre cell (row 3, col 3) is centred on pixel 3.5 * 32 - 0.5 = 111.5: the principal point.
    # Its ray is (cos 0.1, 0, -sin 0.1) = (0.99500, 0, -0.09983); it meets the ground 1.6 / tan 0.1 =
    # 15.946 m ahead (horizontally) of the camera: x = 16.946 m, y = 0.
    cam = CameraConfig("front", 224, 224, 90.0, x=1.0, y=0.0, z=1.6, yaw=0.0, pitch=0.1)
    f = ray_features([cam], (7, 7), (40.0, 30.0))[0]
    centre = f[3 * 7 + 3]
    np.testing.assert_allclose(centre[:3], [0.99500, 0.0, -0.09983], atol=1e-5)
    assert centre[3] == 1.0  # meets the ground within range
    assert centre[4] == pytest.approx(math.log1p(15.946) / math.log1p(RAY_RANGE), abs=1e-4)
    # Fourier features of (x, y) = (16.946 / 40, 0 / 30): for x, then y, sin over 6 octaves, then cos.
    x = 16.946 / 40.0
    assert centre[5] == pytest.approx(math.sin(math.pi * x), abs=1e-4)  # x, sin, octave 0
    assert centre[6] == pytest.approx(math.sin(2 * math.pi * x), abs=1e-4)  # x, sin, octave 1
    assert centre[11] == pytest.approx(math.cos(math.pi * x), abs=1e-4)  # x, cos, octave 0
    assert centre[17] == pytest.approx(0.0, abs=1e-6)  # y, sin, octave 0 (y = 0)
    assert centre[23] == pytest.approx(1.0, abs=1e-6)  # y, cos, octave 0
    # The top row looks above the horizon (the ray's vertical angle: 0.1 - atan(96 / 112) < 0 -> up):
    # no ground point, the distance is the range.
    top = f[3]
    assert top[2] > 0 and top[3] == 0.0 and top[4] == pytest.approx(1.0)


def test_a_camera_turned_left_sees_ground_to_the_left():
    left = CameraConfig("left", 224, 224, 90.0, x=0.0, y=0.5, z=1.6, yaw=math.pi / 2, pitch=0.1)
    f = ray_features([left], (7, 7), (40.0, 30.0))[0]
    centre = f[3 * 7 + 3]
    np.testing.assert_allclose(centre[:3], [0.0, 0.99500, -0.09983], atol=1e-5)


def _net(position: str, rig: CameraRig | None = None) -> PHPNet:
    torch.manual_seed(0)
    return PHPNet(preset("tiny", nd=4, np=4, position=position), rig).eval()


def test_ray_encoding_runs_and_differs_from_the_sine_only_network():
    images = torch.randint(0, 255, (2, 4, 3, 64, 64), dtype=torch.uint8)
    target = torch.tensor([[10.0, 2.0], [20.0, -5.0]])
    with torch.inference_mode():
        outs = {p: _net(p)(images, target)["points"] for p in ("sine", "ray", "sine+ray")}
    assert outs["ray"].shape == (2, 4, 4, 2)
    assert not torch.allclose(outs["sine"], outs["sine+ray"])
    assert "encoder.rays" in _net("ray").state_dict() and "encoder.rays" not in _net("sine").state_dict()


def test_the_rays_follow_the_rig_and_travel_in_the_state_dict():
    wide = CameraRig.default(fov=90.0)
    narrow = CameraRig.default(fov=60.0)
    a, b = _net("ray", wide), _net("ray", narrow)
    assert not torch.allclose(a.encoder.rays, b.encoder.rays)
    c = _net("ray", wide)
    c.load_state_dict(b.state_dict())  # a checkpoint keeps the rays it was trained with
    assert torch.equal(c.encoder.rays, b.encoder.rays)


def test_network_rig_picks_the_networks_cameras_in_its_order_and_names_a_missing_one():
    rig = network_rig(("focus", "front"), CameraRig.default(focus=True))
    assert rig.names == ["focus", "front"]
    with pytest.raises(ValueError, match="focus"):
        network_rig(("front", "focus"), CameraRig.default())


def test_bad_position_and_repeated_cameras_are_refused():
    with pytest.raises(ValueError, match="position"):
        ModelConfig(position="learned").validate()
    with pytest.raises(ValueError, match="repeat"):
        ModelConfig(cameras=("front", "front")).validate()


def test_a_run_reads_the_cameras_it_is_told_and_its_checkpoint_predicts_from_them(labelled8, tmp_path):
    from php_cli.label.reader import LabelledDataset
    from php_cli.model.inference import Predictor
    from php_cli.train.loop import TrainConfig, train

    cfg = TrainConfig(preset="tiny", steps=2, batch_size=4, seed=0, device="cpu", cameras=["back", "front"])
    summary = train([labelled8], tmp_path / "run", preset("tiny", position="sine+ray"), cfg, progress=False, limit=4)
    predictor = Predictor.load(summary["last"])
    assert predictor.camera_names == ("back", "front")
    assert predictor.camera_rig is not None and predictor.model.encoder.rays.shape[0] == 2
    # The rays are those of the dataset's back and front cameras (tiny: 64 px, a 2 x 2 grid of cells,
    # each within 45 degrees of the axis): the back camera's all look along -x, the front's along +x.
    rays = predictor.model.encoder.rays
    assert rays.shape[1] == 4 and bool((rays[0, :, 0] < 0).all()) and bool((rays[1, :, 0] > 0).all())
    frame = LabelledDataset(labelled8).frame(0)
    pred = predictor.predict({k: frame["images"][k] for k in ("front", "back")}, frame["target_point"])
    assert pred.points.shape[-1] == 2
