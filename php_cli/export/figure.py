"""The picture ``php export --png`` draws per frame: the paper's Figure 5, prediction beside ground truth.

Each half is :func:`php_cli.label.view.render_label`: the four cameras (the planned lane
filled into the front one through the dataset's camera rig) above the int, dir, occ and
plan BEV panels (Figure 3's colours; the occ panel with the traffic participants as
dashed boxes), with a caption naming what it shows and the interpreter's Path, Speed and
Stop. The prediction is on the left, the ground truth on the right; a frame without
ground truth (a raw dataset) or a ground-truth export has one half.
"""

from __future__ import annotations

import os
from collections.abc import Mapping
from pathlib import Path

import cv2
import numpy as np

from php_cli.draw import GAP, tile
from php_cli.draw import write_png as _write_png
from php_cli.drive.interpreter import Trajectory
from php_cli.label.config import LabelConfig
from php_cli.label.double_edge import DoubleEdgeLabel
from php_cli.label.view import INK, agent_boxes, render_label
from php_cli.sensors.camera import CameraRig
from php_cli.world.scene import SceneState

_FONT = cv2.FONT_HERSHEY_SIMPLEX


def trajectory_text(trajectory: Trajectory | None) -> str:
    """``"Path 14 points, Speed 8.3 m/s, Stop no"``; empty without a trajectory."""
    if trajectory is None:
        return ""
    stop = f"yes ({trajectory.reason})" if trajectory.stop and trajectory.reason else "yes" if trajectory.stop else "no"
    return f"Path {len(trajectory.path)} points, Speed {trajectory.speed:.1f} m/s, Stop {stop}"


def _header(width: int, text: str) -> np.ndarray:
    strip = np.full((24, width, 3), 255, np.uint8)
    cv2.putText(strip, text, (6, 17), _FONT, 0.55, INK, 1, cv2.LINE_AA)
    return strip


def _half(
    title: str,
    label: DoubleEdgeLabel,
    cfg: LabelConfig,
    trajectory: Trajectory | None,
    images: Mapping[str, np.ndarray] | None,
    rig: CameraRig | None,
    scene: SceneState | None,
    panel: int,
) -> np.ndarray:
    caption = trajectory_text(trajectory)
    body = render_label(
        label,
        cfg,
        images,
        rig,
        panel=panel,
        ego_size=tuple(float(v) for v in scene.ego_size) if scene is not None else (4.5, 1.9),
        agents=agent_boxes(scene) if scene is not None else None,
        caption=f"{caption}." if caption else "",
    )
    return np.concatenate([_header(body.shape[1], title), body], axis=0)


def frame_figure(
    label: DoubleEdgeLabel,
    cfg: LabelConfig,
    *,
    title: str,
    trajectory: Trajectory | None = None,
    truth: DoubleEdgeLabel | None = None,
    truth_cfg: LabelConfig | None = None,
    truth_trajectory: Trajectory | None = None,
    images: Mapping[str, np.ndarray] | None = None,
    rig: CameraRig | None = None,
    scene: SceneState | None = None,
    panel: int = 220,
) -> np.ndarray:
    """One frame's picture: (H, W, 3) uint8 RGB.

    :param label: what was exported (a prediction, or the labels of a ground-truth export)
    :param title: the left half's heading (what ``label`` is and where it came from)
    :param truth: the labels beside a prediction, drawn as the right half
    :param images: camera name -> (H, W, 3) uint8 RGB, the frame's cameras
    :param rig: the cameras that took ``images`` (the dataset's rig)
    :param scene: the frame's stored scene (agent boxes and the ego's size for the panels)
    :param panel: pixels along the longer side of each BEV panel's range
    """
    halves = [_half(title, label, cfg, trajectory, images, rig, scene, panel)]
    if truth is not None:
        halves.append(_half("ground truth", truth, truth_cfg or cfg, truth_trajectory, images, rig, scene, panel))
    return tile([halves], gap=4 * GAP)


def write_png(path: str | os.PathLike, image: np.ndarray) -> Path:
    """Write a frame's picture (RGB) as PNG with :func:`php_cli.draw.write_png`, zlib level 3: a picture
    per frame, so a tenth of level 9's time for a file a quarter larger."""
    return _write_png(path, image, compression=3)
