"""Per-route videos of a closed-loop run (``php eval --record``): what the agent saw and did.

Each frame (one per physics step, played at real time) puts the front camera beside a
BEV of the ego frame with the ground-truth double-edges (grey, planned points green),
the agent's predicted double-edges (red, planned points orange) and its path (blue),
under a line with the time, the speed and the Stop flag with its reason. It reads the
agent's ``last`` dict (``images``, ``label``: the php agent's prediction, ``trajectory``,
``pose``: where it planned); what the agent does
not provide (the autopilot provides nothing) comes from the episode: the front camera is
rendered from its scene, the ground truth labelled from it. Written with OpenCV's
``mp4v`` codec through a temporary name, renamed when the route ends.
"""

from __future__ import annotations

from pathlib import Path
from typing import Any

import cv2
import numpy as np

from php_cli.draw import Canvas, fixed
from php_cli.evaluate.suites import RouteEntry
from php_cli.label.config import LabelConfig
from php_cli.label.double_edge import DoubleEdgeLabel, label_scene
from php_cli.sensors.camera import CameraRig
from php_cli.sensors.render import render_views
from php_cli.sensors.weather import get_weather
from php_cli.world import geometry as geo

PANEL = 360  # [px] height of both panels
FONT = cv2.FONT_HERSHEY_SIMPLEX
SHIFT = 2


class RouteRecorder:
    """Collects one frame per :meth:`add` into ``path`` (an MP4); :meth:`close` finishes it."""

    def __init__(self, path: str | Path, entry: RouteEntry, dt: float, label_config: LabelConfig | None = None) -> None:
        self.path = Path(path)
        self.path.parent.mkdir(parents=True, exist_ok=True)
        self.tmp = self.path.with_name(f".{self.path.stem}.tmp.mp4")
        self.fps = 1.0 / dt
        self.weather = get_weather(entry.weather)
        self.rig = CameraRig(tuple(c for c in CameraRig.default() if c.name == "front"))
        self.cfg = label_config or LabelConfig()
        self.canvas = Canvas.fit(self.cfg.bev_range, PANEL, up="x")
        self.rng = np.random.default_rng(entry.seed)
        self.writer: cv2.VideoWriter | None = None
        self.frames = 0

    def add(self, episode: Any, agent: Any) -> None:
        """Draw the current step of ``episode`` as driven by ``agent``."""
        last = getattr(agent, "last", None) or {}
        scene = episode.scene_state()
        front = (last.get("images") or {}).get("front")
        if front is None:
            front = render_views(scene, self.rig, self.weather, self.rng)["front"]
        truth = label_scene(scene, self.cfg)
        # The php agent's "label" is its prediction; the privileged agent's is the truth drawn twice.
        path = self._path_now(last, episode)
        frame = self.compose(front, truth, last.get("label"), last.get("trajectory"), path, episode)
        if self.writer is None:
            h, w = frame.shape[:2]
            self.writer = cv2.VideoWriter(str(self.tmp), cv2.VideoWriter_fourcc(*"mp4v"), self.fps, (w, h))
            if not self.writer.isOpened():
                raise OSError(f"{self.path}: OpenCV cannot write mp4v video here")
        self.writer.write(frame)
        self.frames += 1

    @staticmethod
    def _path_now(last: dict, episode: Any) -> np.ndarray | None:
        """The last plan's path (ego frame at its plan's ``pose``) seen from the ego's pose now."""
        traj = last.get("trajectory")
        path = getattr(traj, "path", None)
        if path is None or len(path) < 2:
            return None
        if "pose" not in last:
            return np.asarray(path, float)
        ego = episode.ego
        now = np.array([ego.position[0], ego.position[1], ego.heading])
        return geo.to_frame(geo.from_frame(np.asarray(path, float), last["pose"]), now)

    def compose(self, front: np.ndarray, truth: DoubleEdgeLabel, prediction: DoubleEdgeLabel | None,
                trajectory: Any, path: np.ndarray | None, episode: Any) -> np.ndarray:  # fmt: skip
        """One video frame (BGR): the front camera, the BEV, the status line."""
        h, w = front.shape[:2]
        cam = cv2.resize(cv2.cvtColor(front, cv2.COLOR_RGB2BGR), (round(w * PANEL / h), PANEL))
        bev = self.bev(truth, prediction, path)
        body = np.concatenate([cam, bev], axis=1)
        stop = bool(getattr(trajectory, "stop", False))
        reason = getattr(trajectory, "reason", "") or ""
        text = f"t {episode.t:6.1f} s   speed {episode.ego.speed:5.2f} m/s"
        if trajectory is not None:
            text += f"   target {getattr(trajectory, 'speed', 0.0):5.2f} m/s   " + (
                f"STOP ({reason})" if stop else "go"
            )
        foot = np.full((28, body.shape[1], 3), 30, np.uint8)
        cv2.putText(foot, text, (8, 19), FONT, 0.5, (0, 0, 255) if stop else (255, 255, 255), 1, cv2.LINE_AA)
        return np.concatenate([body, foot], axis=0)

    def bev(self, truth: DoubleEdgeLabel, prediction: DoubleEdgeLabel | None, path: np.ndarray | None) -> np.ndarray:
        img = self.canvas.image(250)
        self._edges(img, truth, (170, 170, 170), (60, 170, 60), 1)
        if prediction is not None:
            self._edges(img, prediction, (40, 40, 220), (0, 140, 255), 2)
        if path is not None:
            px = self.canvas.fixed(path, SHIFT)
            cv2.polylines(img, [px], False, (220, 90, 30), 2, cv2.LINE_AA, SHIFT)
        ego = self.canvas.to_px(np.array([[2.25, 0.95], [-2.25, -0.95]]))
        cv2.rectangle(img, tuple(int(v) for v in ego[0]), tuple(int(v) for v in ego[1]), (30, 30, 30), -1)
        tp = self.canvas.to_px(np.asarray(truth.target_point, float))
        cv2.drawMarker(img, (int(tp[0]), int(tp[1])), (200, 0, 200), cv2.MARKER_STAR, 12, 2)
        cv2.putText(img, "grey/green: truth  red/orange: predicted  blue: path", (6, 16), FONT, 0.4,
                    (40, 40, 40), 1, cv2.LINE_AA)  # fmt: skip
        return img

    def _edges(self, img: np.ndarray, label: DoubleEdgeLabel, line: tuple, planned: tuple, width: int) -> None:
        valid = np.flatnonzero(np.asarray(label.valid, bool))
        if not len(valid):
            return
        pts = self.canvas.to_px(np.asarray(label.points, float)[valid])
        nh = pts.shape[1] // 2
        lines = [p for p in pts[:, :nh]] + [p for p in pts[:, nh:]]
        cv2.polylines(img, [fixed(p, SHIFT) for p in lines], False, line, width, cv2.LINE_AA, SHIFT)
        on = np.asarray(label.plan, bool)[valid]
        for u, v in pts[on].reshape(-1, 2):
            cv2.circle(img, (int(u), int(v)), 2 + width // 2, planned, -1, cv2.LINE_AA)

    def close(self) -> Path | None:
        """Finish the video (renamed into place); None when no frame was added."""
        if self.writer is None:
            return None
        self.writer.release()
        self.tmp.replace(self.path)
        return self.path
