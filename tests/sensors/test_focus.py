"""The focus camera and the far-side signal heads: lamps the network can read."""

from __future__ import annotations

import math

import numpy as np

from php_cli.sensors.boxes import light_heads
from php_cli.sensors.camera import FOCUS_CAMERA, CameraRig, focus_camera
from php_cli.sensors.render import render_views
from php_cli.sensors.testing import light_set, straight_road_scene
from php_cli.sensors.weather import Weather
from php_cli.world.scene import SIGNAL_GREEN, SIGNAL_RED

QUIET = Weather("Test", noise_sigma=0.0)


def test_focus_camera_focal_length_gives_the_lamp_pixels_of_the_arithmetic():
    # 224 px over 30 degrees: f = 112 / tan(15 deg) = 418.0 px; a 0.26 m lamp at 20 m spans 0.26 * 418 / 20 = 5.4 px.
    cam = focus_camera()
    assert math.isclose(cam.focal, 417.98, abs_tol=0.01)
    assert math.isclose(0.26 * cam.focal / 20.0, 5.43, abs_tol=0.01)
    assert cam.name == FOCUS_CAMERA and cam.yaw < 0 and cam.pitch < 0  # turned right and up


def test_default_rig_gains_the_focus_camera_last_only_when_asked():
    assert CameraRig.default().names == ["front", "left", "right", "back"]
    rig = CameraRig.default(focus=True, width=160, height=120)
    assert rig.names == ["front", "left", "right", "back", "focus"]
    assert (rig["focus"].width, rig["focus"].height) == (160, 120)


def test_an_approach_with_an_opposite_one_gets_a_far_side_head():
    # Light 0: stop line at the origin facing east (+x), 7 m long. Light 1: the opposite approach,
    # 30 m ahead and 7 m to the left, facing west. A head stands 7/2 + 0.8 = 4.3 m right of each stop line.
    # Light 0's far head: 30 m ahead of its stop line, 4.3 m right: (30, -4.3).
    # Light 1 (forward (-1, 0), right (0, 1)): 30 m ahead is (0, 7), 4.3 m right of that (0, 11.3).
    lights = light_set([(0.0, 0.0, 0.0, 7.0, SIGNAL_RED), (30.0, 7.0, math.pi, 7.0, SIGNAL_GREEN)])
    base, heading, owner = light_heads(lights)
    np.testing.assert_allclose(base, [[0.0, -4.3], [30.0, 11.3], [30.0, -4.3], [0.0, 11.3]], atol=1e-5)
    np.testing.assert_array_equal(owner, [0, 1, 0, 1])
    np.testing.assert_allclose(heading, [0.0, math.pi, 0.0, math.pi], atol=1e-6)


def test_no_far_head_without_an_opposite_approach():
    # A T-junction's side approach (facing north) and a light facing the same way 30 m on: neither is opposite.
    lights = light_set([(0.0, 0.0, 0.0, 7.0, SIGNAL_RED), (30.0, 0.0, 0.0, 7.0, SIGNAL_RED),
                        (15.0, -20.0, math.pi / 2, 3.5, SIGNAL_RED)])  # fmt: skip
    base, _, owner = light_heads(lights)
    assert len(base) == 3
    np.testing.assert_array_equal(owner, [0, 1, 2])
    # An opposite stop line behind the approach does not count either.
    base, _, _ = light_heads(light_set([(0.0, 0.0, 0.0, 7.0, SIGNAL_RED), (-30.0, 7.0, math.pi, 7.0, SIGNAL_RED)]))
    assert len(base) == 2


def _lit(image: np.ndarray, signal: int) -> np.ndarray:
    im = image.astype(int)
    if signal == SIGNAL_RED:
        return (im[..., 0] > 170) & (im[..., 1] < 110) & (im[..., 2] < 110)
    return (im[..., 1] > 170) & (im[..., 0] < 110)


def test_a_car_standing_at_the_line_reads_the_far_head_in_the_focus_view():
    # The ego (centre at x = 0 on the rightmost forward lane, y = -5.25; its cameras 1 m ahead of that)
    # stands 2.5 m before its stop line (x = 2.5, centre y = -3.5, 7 m long); the opposite stop line is
    # 30 m past it (x = 32.5, y = 3.5). The near head stands 4.3 m right of the stop line's centre,
    # (2.5, -7.8): 1.5 m ahead of the cameras and 2.55 m right, 60 degrees off the axis, outside the
    # front view. The far head, (32.5, -7.8), is 31.5 m ahead and 2.55 m right (4.6 degrees right).
    # Its lamp spans 0.26 * 112 / 31.5 = 0.9 px in the front view and 0.26 * 418 / 31.5 = 3.4 px in the focus.
    # The opposite light's own heads face its traffic, away from us: its red must not show.
    rig = CameraRig.default(focus=True)
    lights = [(2.5, -3.5, 0.0, 7.0, SIGNAL_GREEN), (32.5, 3.5, math.pi, 7.0, SIGNAL_RED)]
    views = render_views(straight_road_scene(lights=lights), rig, QUIET, np.random.default_rng(0))
    lit = _lit(views["focus"], SIGNAL_GREEN)
    assert lit.sum() >= 4
    # Where: the view is turned 0.1 rad (5.7 deg) right, so the lamp is 1.1 deg left of its axis,
    # u = 111.5 - 418 tan(1.1 deg) = 103.5; the axis looks 0.05 rad up, so the horizon is at
    # v = 111.5 + 418 tan(0.05) = 132.4, and the green lamp (about 3.2 m up, 1.6 m above the camera)
    # 418 * 1.6 / 31.5 = 21 px above it, v = 111.
    rows, cols = np.nonzero(lit)
    assert abs(cols.mean() - 103.5) < 4 and abs(rows.mean() - 111) < 4
    assert not _lit(views["focus"], SIGNAL_RED).any()
    assert _lit(views["front"], SIGNAL_GREEN).sum() < lit.sum()


def test_gen_data_stores_the_focus_view_as_a_fifth_image_column(tmp_path):
    from click.testing import CliRunner

    from php_cli.cli.main import cli
    from php_cli.dataset.reader import Dataset
    from php_cli.label.reader import LabelledDataset

    raw, lab = tmp_path / "raw", tmp_path / "lab"
    args = ["gen-data", "--towns", "figure8", "--episodes", "1", "--frames", "2", "--image-size", "48"]
    result = CliRunner().invoke(cli, [*args, "--set", "focus_camera=true", "-o", str(raw)])
    assert result.exit_code == 0, result.output
    ds = Dataset(raw)
    cams = ds.info["cameras"]["cameras"]
    assert [c["name"] for c in cams] == ["front", "left", "right", "back", "focus"]
    assert cams[4]["fov"] == 30.0 and cams[4]["width"] == 48
    table = ds.table()
    assert [n for n in table.schema.names if n.startswith("image.")] == [
        "image.front", "image.left", "image.right", "image.back", "image.focus"
    ]  # fmt: skip
    assert CliRunner().invoke(cli, ["label", str(raw), "-o", str(lab)]).exit_code == 0
    frame = LabelledDataset(lab).frame(0)
    assert frame["images"]["focus"].shape == (48, 48, 3)
