"""A small raw dataset with the columns ``php gen-data`` writes, built without simulating.

Scenes come from :mod:`php_cli.sensors.testing` (a signalised crossroads, a straight
two-way road) with a route and the expert's path added; images are tiny JPEGs of a
flat colour per camera, so a test can check it got the right camera back. ``marked``
images are brighter by ``MARK_STEP`` per frame (counted over the episodes), so a stand-in
predictor can tell frames apart by what it is shown, as a network would.
"""

from __future__ import annotations

from pathlib import Path

import cv2
import numpy as np
import pyarrow as pa

from php_cli.dataset.scene_codec import RAW_SCENE_FIELDS, scenes_to_columns
from php_cli.dataset.writer import DatasetWriter
from php_cli.sensors.camera import CAMERA_NAMES, CameraRig
from php_cli.sensors.testing import crossroads_scene, straight_road_scene, vehicle
from php_cli.world import geometry as geo
from php_cli.world.scene import SceneState

IMAGE_SIZE = (24, 16)  # width, height [px]
CAMERA_COLOURS = {"front": (200, 40, 40), "left": (40, 200, 40), "right": (40, 40, 200), "back": (200, 200, 40)}
MARK_STEP = 8  # a marked frame's colour is its camera's plus this times its mark, in every channel


def _f(name: str, type_: pa.DataType, description: str, unit: str | None = None) -> pa.Field:
    meta = {"description": description, **({"unit": unit} if unit else {})}
    return pa.field(name, type_, nullable=False, metadata=meta)


XY = pa.list_(pa.float32(), 2)
RAW_FIELDS = [
    _f("timestamp", pa.float64(), "time since the episode started", "s"),
    _f("town", pa.string(), "town name"),
    _f("seed", pa.int64(), "episode seed"),
    _f("weather", pa.string(), "weather preset"),
    *[_f(f"image.{n}", pa.binary(), f"{n} camera, JPEG") for n in CAMERA_NAMES],
    _f("ego.speed", pa.float32(), "ego speed", "m/s"),
    _f("imu.accel", XY, "acceleration, ego frame", "m/s^2"),
    _f("imu.yaw_rate", pa.float32(), "yaw rate", "rad/s"),
    _f("gps.xy", XY, "noisy position", "m"),
    _f("target_point", XY, "next route waypoint, ego frame", "m"),
    _f("control.steering", pa.float32(), "expert steering", "rad"),
    _f("control.acceleration", pa.float32(), "expert acceleration", "m/s^2"),
    *RAW_SCENE_FIELDS,
]
RAW_SCHEMA = pa.schema(RAW_FIELDS)
EPISODES = [("crossroads", 0, 3), ("straight", 1, 4), ("crossroads", 2, 2)]  # town, seed, frames


def _with_route(scene: SceneState, path: np.ndarray) -> SceneState:
    """Give ``scene`` the expert path ``path`` (world frame) and, as its route, the lanes along it."""
    path = geo.resample_step(np.asarray(path, float), 1.0)
    lanes, route = scene.lanes, []
    for i, lane_id in enumerate(lanes.ids):
        centre = lanes.polyline(i).astype(float)
        d = np.linalg.norm(centre[:, None] - path[None], axis=-1)  # (points, path points)
        near = d.min(axis=1) < 0.3
        heading = centre[-1] - centre[0]
        if near.sum() >= 2 and np.dot(heading, path[-1] - path[0]) > 0:
            route.append((int(d.argmin(axis=1)[near].min()), int(lane_id)))  # ordered along the path
    route = [lane_id for _, lane_id in sorted(route)]
    scene.route_lanes = np.asarray(route, np.int32)
    scene.ego_lane = route[0] if route else -1
    scene.plan_path = path.astype(np.float32)
    target = geo.to_frame(path[min(len(path) - 1, 30)][None], scene.ego_pose)[0]
    scene.target_point = target.astype(np.float32)
    return scene


def episode_scenes(town: str, seed: int, frames: int) -> list[SceneState]:
    scenes = []
    for f in range(frames):
        if town == "crossroads":
            s = crossroads_scene(seed=seed, ego_distance=34.0 - 5.0 * f)
            x, y = s.ego_pose[:2]
            s = _with_route(s, [(x, y), (x, y + 70.0)])
        else:
            ego_x = -30.0 + 4.0 * f
            s = straight_road_scene(
                ego_x=ego_x, agents=[vehicle(ego_x + 18.0, -1.75), vehicle(ego_x - 5.0, 5.25, np.pi)]
            )
            y = s.ego_pose[1]
            s = _with_route(s, [(ego_x, y), (ego_x + 60.0, y)])
        s.ego_speed = 4.0 + f
        scenes.append(s)
    return scenes


def jpeg(rgb: tuple[int, int, int], size: tuple[int, int] = IMAGE_SIZE) -> bytes:
    image = np.zeros((size[1], size[0], 3), np.uint8)
    image[:] = rgb
    ok, data = cv2.imencode(".jpg", cv2.cvtColor(image, cv2.COLOR_RGB2BGR))
    assert ok
    return data.tobytes()


def marked(rgb: tuple[int, int, int], mark: int) -> tuple[int, int, int]:
    """The colour of a camera ``rgb`` on the frame marked ``mark``."""
    return tuple(min(255, v + MARK_STEP * mark) for v in rgb)


def episode_table(town: str, seed: int, frames: int, marks: range | None = None) -> pa.Table:
    scenes = episode_scenes(town, seed, frames)
    n = len(scenes)
    marks = marks if marks is not None else [0] * n
    zeros2 = pa.array([[0.0, 0.0]] * n, XY)
    cols = {
        "timestamp": pa.array(np.arange(n) * 0.5, pa.float64()),
        "town": pa.array([town] * n, pa.string()),
        "seed": pa.array([seed] * n, pa.int64()),
        "weather": pa.array(["ClearNoon"] * n, pa.string()),
        **{
            f"image.{c}": pa.array([jpeg(marked(CAMERA_COLOURS[c], k)) for k in marks], pa.binary())
            for c in CAMERA_NAMES
        },  # fmt: skip
        "ego.speed": pa.array([s.ego_speed for s in scenes], pa.float32()),
        "imu.accel": zeros2,
        "imu.yaw_rate": pa.array([0.0] * n, pa.float32()),
        "gps.xy": pa.array([s.ego_pose[:2].tolist() for s in scenes], XY),
        "target_point": pa.array([s.target_point.tolist() for s in scenes], XY),
        "control.steering": pa.array([0.0] * n, pa.float32()),
        "control.acceleration": pa.array([0.5] * n, pa.float32()),
        **scenes_to_columns(scenes),
    }
    return pa.table(cols)


def write_raw(root: Path, episodes=EPISODES, marked: bool = False, **writer_kwargs) -> Path:
    """Write the raw fixture at ``root`` (one shard per episode) and return ``root``; ``marked``:
    frame k (counted over the episodes) is brighter by ``k * MARK_STEP``."""
    rig = CameraRig.default(width=IMAGE_SIZE[0], height=IMAGE_SIZE[1])
    info = {"fps": 2, "cameras": rig.to_dict(), "config": {"fixture": True}}
    w = DatasetWriter(root, "raw", RAW_SCHEMA, info, max_shard_bytes=1, **writer_kwargs)
    first = 0
    for i, (town, seed, frames) in enumerate(episodes):
        key = {"episode_index": i, "town": town, "seed": seed, "weather": "ClearNoon"}
        if not w.is_done(key):
            w.write_episode(key, episode_table(town, seed, frames, range(first, first + frames) if marked else None))
        first += frames
    w.finalize()
    return root
