"""``php eval --record``: one video per route, one frame per physics step, of the size the layout gives
(issue 21, item 7).

The expected size, by hand: the front camera (224 x 224 in the default rig) scaled to the 360 px
panel height is 360 x 360; beside it the BEV panel, 360 px for the default 60 m x 60 m BEV range,
so 360 x 360 too: 720 px wide; under both a 28 px status line: 388 px high. Frames are written
at real time: one per 0.1 s physics step, 10 per second.
"""

from __future__ import annotations

import json

import cv2
import pytest
from click.testing import CliRunner

from php_cli.cli.main import cli
from tests.evaluate.suite_helpers import write_tiny_suite

# As tests/cli/test_eval.py: no traffic or walkers and a timeout of 0.001 s/m + 5 s, about 50 steps.
FAST = ["--timeout-per-m", "0.001", "--no-pedestrians", "--set", "traffic.density=0"]


def test_record_writes_one_video_per_route_with_a_frame_per_step(tmp_path):
    suite = write_tiny_suite(tmp_path / "tiny.json")
    out = tmp_path / "run"
    args = ["eval", "--agent", "autopilot", "--suite", str(suite), "--routes", "0:1", "--record", "-o", str(out)]
    result = CliRunner().invoke(cli, [*args, *FAST])
    assert result.exit_code == 0, result.output
    videos = sorted(p.name for p in (out / "videos").iterdir())
    assert videos == ["000.mp4"]  # one route driven, no temporary file left beside it
    steps = json.loads((out / "routes" / "000.json").read_text())["outcome"]["steps"]
    assert steps > 10
    cap = cv2.VideoCapture(str(out / "videos" / "000.mp4"))
    try:
        assert cap.isOpened()
        assert cap.get(cv2.CAP_PROP_FPS) == pytest.approx(10.0)
        frames = 0
        while True:
            ok, frame = cap.read()
            if not ok:
                break
            assert frame.shape == (388, 720, 3)
            frames += 1
    finally:
        cap.release()
    assert frames == steps


def test_without_record_no_video_is_written(tmp_path):
    suite = write_tiny_suite(tmp_path / "tiny.json")
    out = tmp_path / "run"
    args = ["eval", "--agent", "autopilot", "--suite", str(suite), "--routes", "0:1", "-o", str(out)]
    result = CliRunner().invoke(cli, [*args, *FAST])
    assert result.exit_code == 0, result.output
    assert not (out / "videos").exists()
