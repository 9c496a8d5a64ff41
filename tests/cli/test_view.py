"""php view: a PNG of the cameras and the top-down scene; one ``Error:`` line for a bad request."""

from __future__ import annotations

import json

import cv2
import numpy as np
import pytest
from click.testing import CliRunner

from php_cli.cli.main import cli
from php_cli.export import frame_view
from php_cli.export.topdown import COLOURS, TopdownView, draw_topdown
from php_cli.gen.config import GenConfig
from php_cli.gen.run import RunOptions, generate_dataset
from php_cli.sensors.weather import WEATHERS
from php_cli.world.scene import AgentSet, LaneSet, LightSet, SceneState


@pytest.fixture(scope="module")
def raw(tmp_path_factory):
    out = tmp_path_factory.mktemp("view") / "raw"
    cfg = GenConfig(towns=["roundabout_town"], weathers=list(WEATHERS), episodes=1, frames=2, image_size=(32, 24))
    generate_dataset(cfg, RunOptions(out, progress=False))
    return out


def view(*args):
    return CliRunner().invoke(cli, ["view", *map(str, args)])


def test_writes_a_png_of_the_cameras_and_the_scene(raw, tmp_path):
    out = tmp_path / "sub" / "frame.png"
    result = view(raw, "--episode", 0, "--frame", 1, "-o", out)
    assert result.exit_code == 0, result.output
    assert result.stdout == f"{out}\n"
    image = cv2.imread(str(out))
    # cameras strip (4 x 32 px + 3 gaps) above the 448 px top-down panel, a 4 px gap between
    assert image.shape == (24 + 4 + 448, 448, 3)
    result = view(raw, "--frame", 0, "--topdown-size", 200, "-o", out)
    assert result.exit_code == 0, result.output
    assert cv2.imread(str(out)).shape == (24 + 4 + 200, 200, 3)


def test_bad_requests_are_one_error_line(raw, tmp_path):
    out = tmp_path / "x.png"
    cases = [
        (["--frame", "2"], f"Error: {raw}: episode 0 has 2 frames (0..1), not frame 2\n"),
        (["--frame", "-1"], f"Error: {raw}: episode 0 has 2 frames (0..1), not frame -1\n"),
        (["--episode", "3"], f"Error: {raw}: no episode 3 (episodes: 0)\n"),
    ]
    for args, message in cases:
        result = view(raw, *args, "-o", out)
        assert result.exit_code == 2
        assert result.stderr == message
        assert result.stdout == ""
    result = view(tmp_path, "-o", out)
    assert result.exit_code == 2 and result.stderr == f"Error: {tmp_path}: not a dataset (no meta/info.json)\n"
    assert not out.exists()


def test_views_are_looked_up_by_kind():
    assert frame_view.view_function("raw") is frame_view.raw_view
    with pytest.raises(KeyError, match="no view for 'odd' datasets"):
        frame_view.view_function("odd")


def _scene() -> SceneState:
    centre = np.stack([np.zeros(41), np.arange(-20.0, 21.0)], axis=-1).astype(np.float32)  # a lane going north
    lanes = LaneSet(
        ids=np.array([7], np.int32), offsets=np.array([0, 41], np.int32), centre=centre,
        left=centre - [1.75, 0], right=centre + [1.75, 0], width=np.array([3.5], np.float32),
        junction=np.array([False]), speed_limit=np.array([10.0], np.float32),
        line_right=np.zeros(1, np.int8), line_left=np.zeros(1, np.int8),
    )  # fmt: skip
    agents = AgentSet(np.array([0], np.int8), np.array([[0.0, 10.0]], np.float32), *(np.array([v], np.float32)
                      for v in (np.pi / 2, 4.0, 2.0, 1.5, 5.0)))  # fmt: skip
    return SceneState(np.array([0.0, 0.0, np.pi / 2]), 5.0, np.array([4.8, 2.0]), 7, lanes, agents, LightSet.empty())


def test_topdown_puts_the_ego_driving_up():
    scene = _scene()
    view = TopdownView(scene.ego_pose, 200, 40.0, ahead=10.0)
    assert view.to_px(np.array([0.0, 0.0])) == pytest.approx([99.5, 149.5])  # the ego, 10 m below the centre
    assert view.to_px(np.array([-1.0, 0.0])) == pytest.approx([94.5, 149.5])  # west is left when driving north
    img = draw_topdown(scene, view=view)
    assert img.shape == (200, 200, 3) and img.dtype == np.uint8
    u, v = np.round(view.to_px(np.array([0.0, 10.0]))).astype(int)
    assert tuple(img[v, u]) == COLOURS["vehicle"]  # the car ahead
    assert tuple(img[150, 100]) == COLOURS["ego"]
    assert tuple(img[100, 180]) == COLOURS["background"]  # off the lane


def test_dash_reads_the_dataset_from_stdin(raw, tmp_path):
    out = tmp_path / "frame.png"
    line = json.dumps({"out": str(raw), "frames": 2}) + "\n"  # php gen-data's line
    result = CliRunner().invoke(cli, ["view", "-", "-o", str(out)], input=line)
    assert result.exit_code == 0, result.output
    assert result.stdout == f"{out}\n" and out.exists()
