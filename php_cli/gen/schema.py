"""The raw frame: its columns (``RAW_FRAME_FIELDS``) and the table of one episode's frames.

One row per recorded frame: identity and time, the four camera images as encoded bytes,
the ego's speed, IMU and GPS, the target point, the expert's controls, then the
``scene.*`` columns of ``php_cli.dataset.scene_codec``. ``schemas/raw_frame.schema.json``
is generated from ``RAW_FRAME_FIELDS``::

    python -m php_cli.dataset.schema_io schemas/raw_frame.schema.json \\
        php_cli.gen.schema:RAW_FRAME_FIELDS --title "raw frame"
"""

from __future__ import annotations

from collections.abc import Sequence

import numpy as np
import pyarrow as pa

from php_cli.dataset.scene_codec import RAW_SCENE_FIELDS, scenes_to_columns
from php_cli.sensors.camera import CAMERA_NAMES
from php_cli.world.scene import SceneState


def _f(name: str, type_: pa.DataType, unit: str | None, description: str) -> pa.Field:
    meta = {"description": description}
    if unit is not None:
        meta["unit"] = unit
    return pa.field(name, type_, nullable=False, metadata=meta)


IMAGE_COLUMNS = [f"image.{name}" for name in CAMERA_NAMES]


def _image_field(name: str) -> pa.Field:
    return _f(f"image.{name}", pa.binary(), None, f"{name} camera image, RGB, encoded as in info.json image_format "
              "(JPEG or PNG)")  # fmt: skip


_HEAD_FIELDS: list[pa.Field] = [
    _f("episode_index", pa.int64(), None, "episode of this frame"),
    _f("frame_index", pa.int64(), None, "frame number within its episode, from 0"),
    _f("timestamp", pa.float64(), "s", "simulated time of the frame since the episode started"),
    _f("town", pa.string(), None, "town name (php towns)"),
    _f("seed", pa.int64(), None, "episode seed: (town, seed) reproduces the episode"),
    _f("weather", pa.string(), None, "weather preset the cameras render"),
]
_TAIL_FIELDS: list[pa.Field] = [
    _f("ego.speed", pa.float32(), "m/s", "ego speed"),
    _f("imu.accel", pa.list_(pa.float32(), 2), "m/s^2", "IMU acceleration in the ego frame: longitudinal, lateral"),
    _f("imu.yaw_rate", pa.float32(), "rad/s", "IMU yaw rate, counter-clockwise positive"),
    _f("gps.xy", pa.list_(pa.float64(), 2), "m", "GPS position in the world frame (x east, y north), with noise"),
    _f("target_point", pa.list_(pa.float32(), 2), "m", "next sparse route waypoint, ego frame (x forward, y left)"),
    _f("control.steering", pa.float32(), "rad", "expert's steering from this frame on, clipped to +-pi/4"),
    _f("control.acceleration", pa.float32(), "m/s^2", "expert's acceleration from this frame on, clipped to [-6, 3]"),
    *RAW_SCENE_FIELDS,
]


def raw_frame_fields(cameras: Sequence[str] = CAMERA_NAMES) -> list[pa.Field]:
    """The raw frame's fields with one image column per camera, in ``cameras`` order."""
    return [*_HEAD_FIELDS, *(_image_field(name) for name in cameras), *_TAIL_FIELDS]


RAW_FRAME_FIELDS: list[pa.Field] = raw_frame_fields()  # the default rig's four cameras
RAW_FRAME_SCHEMA = pa.schema(RAW_FRAME_FIELDS)


def frames_table(
    *,
    episode_index: int,
    town: str,
    seed: int,
    weather: str,
    timestamp: np.ndarray,
    images: dict[str, Sequence[bytes]],
    speed: np.ndarray,
    accel: np.ndarray,
    yaw_rate: np.ndarray,
    gps: np.ndarray,
    controls: np.ndarray,
    scenes: Sequence[SceneState],
) -> pa.Table:
    """One episode's frames as a table of ``raw_frame_fields(images)`` (``RAW_FRAME_SCHEMA`` for the four cameras).

    :param images: encoded images per camera name, one per frame, in rig order
    :param controls: (F, 2) steering [rad], acceleration [m/s^2]
    """
    n = len(scenes)
    fields = raw_frame_fields(list(images))
    types = {f.name: f.type for f in fields}

    def xy(values: np.ndarray, name: str) -> pa.Array:
        type_ = types[name]
        flat = pa.array(np.asarray(values).reshape(-1), type=type_.value_type)
        return pa.FixedSizeListArray.from_arrays(flat, type=type_)

    target = np.array([s.target_point for s in scenes], np.float32).reshape(n, 2)
    columns: dict[str, pa.Array] = {
        "episode_index": pa.array(np.full(n, episode_index, np.int64)),
        "frame_index": pa.array(np.arange(n, dtype=np.int64)),
        "timestamp": pa.array(np.asarray(timestamp, np.float64)),
        "town": pa.array([town] * n, pa.string()),
        "seed": pa.array(np.full(n, seed, np.int64)),
        "weather": pa.array([weather] * n, pa.string()),
        **{f"image.{name}": pa.array(list(images[name]), pa.binary()) for name in images},
        "ego.speed": pa.array(np.asarray(speed, np.float32)),
        "imu.accel": xy(np.asarray(accel, np.float32), "imu.accel"),
        "imu.yaw_rate": pa.array(np.asarray(yaw_rate, np.float32)),
        "gps.xy": xy(np.asarray(gps, np.float64), "gps.xy"),
        "target_point": xy(target, "target_point"),
        "control.steering": pa.array(np.asarray(controls[:, 0], np.float32)),
        "control.acceleration": pa.array(np.asarray(controls[:, 1], np.float32)),
        **scenes_to_columns(scenes),
    }
    return pa.Table.from_arrays([columns[f.name] for f in fields], schema=pa.schema(fields))
