"""Pinhole cameras on the ego: their configuration, intrinsics, extrinsics and projection.

Frames (all right-handed, lengths [m], angles [rad]):

- world: x east, y north, z up, the ground at z = 0;
- ego: x forward, y left, z up, origin on the ground under the ego's centre;
- camera: OpenCV's, x right, y down, z forward along the optical axis.

Pixel coordinates follow OpenCV too: ``(u, v)`` with the centre of pixel ``(0, 0)`` at
``(0, 0)``, so an image of width ``W`` spans ``u`` in ``[-0.5, W - 0.5]`` and its centre,
the principal point, is ``((W - 1) / 2, (H - 1) / 2)``.
"""

from __future__ import annotations

import math
from collections.abc import Iterator
from dataclasses import asdict, dataclass, field, fields, replace
from functools import lru_cache

import numpy as np

CAMERA_NAMES = ("front", "left", "right", "back")
FOCUS_CAMERA = "focus"  # the narrow front view for traffic lights (InterFuser's focus view; docs/deviations.md)


@dataclass(frozen=True)
class CameraConfig:
    """One pinhole camera rigidly mounted on the ego."""

    name: str
    width: int = 224  # image width [px]
    height: int = 224  # image height [px]
    fov: float = 90.0  # horizontal field of view [deg]; square pixels set the vertical one
    x: float = 0.0  # mounting position in the ego frame [m], forward
    y: float = 0.0  # [m], left
    z: float = 1.6  # [m], up: about roof height
    yaw: float = 0.0  # optical axis heading in the ego frame [rad], counter-clockwise (left = +pi/2)
    pitch: float = 0.1  # downward tilt of the optical axis [rad], positive looks down

    @property
    def focal(self) -> float:
        """Focal length [px] (the same along u and v)."""
        return (self.width / 2.0) / math.tan(math.radians(self.fov) / 2.0)

    @property
    def vertical_fov(self) -> float:
        """Vertical field of view [deg]."""
        return math.degrees(2.0 * math.atan((self.height / 2.0) / self.focal))

    def intrinsics(self) -> np.ndarray:
        """The 3x3 camera matrix K (pixels from normalised camera coordinates)."""
        return camera_matrix(self).copy()

    def rotation(self) -> np.ndarray:
        """3x3 rotation taking ego-frame vectors into the camera frame (rows: right, down, forward)."""
        return _extrinsics(self)[:3, :3].copy()

    def extrinsics(self) -> np.ndarray:
        """The 4x4 camera-from-ego transform."""
        return _extrinsics(self).copy()

    def to_dict(self) -> dict:
        """JSON-ready: the configuration plus its derived ``intrinsics`` and ``extrinsics``."""
        return {**asdict(self), "intrinsics": self.intrinsics().tolist(), "extrinsics": self.extrinsics().tolist()}

    @staticmethod
    def from_dict(data: dict) -> CameraConfig:
        """Inverse of :meth:`to_dict` (derived matrices are recomputed, not read)."""
        names = {f.name for f in fields(CameraConfig)}
        return CameraConfig(**{k: v for k, v in data.items() if k in names})


@lru_cache(maxsize=256)
def camera_matrix(cam: CameraConfig) -> np.ndarray:
    """``cam.intrinsics()`` cached and read-only, for hot paths."""
    f = cam.focal
    k = np.array([[f, 0.0, (cam.width - 1) / 2.0], [0.0, f, (cam.height - 1) / 2.0], [0.0, 0.0, 1.0]])
    k.flags.writeable = False  # cached and shared
    return k


@lru_cache(maxsize=256)
def _extrinsics(cam: CameraConfig) -> np.ndarray:
    cy, sy = math.cos(cam.yaw), math.sin(cam.yaw)
    cp, sp = math.cos(cam.pitch), math.sin(cam.pitch)
    forward = np.array([cp * cy, cp * sy, -sp])
    right = np.array([sy, -cy, 0.0])
    down = np.cross(forward, right)
    out = np.eye(4)
    out[:3, :3] = np.stack([right, down, forward])
    out[:3, 3] = -out[:3, :3] @ np.array([cam.x, cam.y, cam.z])
    out.flags.writeable = False  # cached and shared
    return out


def default_cameras(
    width: int = 224, height: int = 224, fov: float = 90.0, z: float = 1.6, pitch: float = 0.1
) -> tuple[CameraConfig, ...]:
    """The four roof cameras: front, left, right and back, a little apart around the roof centre."""
    mounts = {"front": (1.0, 0.0, 0.0), "left": (0.0, 0.5, math.pi / 2), "right": (0.0, -0.5, -math.pi / 2),
              "back": (-1.5, 0.0, math.pi)}  # fmt: skip
    return tuple(CameraConfig(name, width, height, fov, x, y, z, yaw, pitch) for name, (x, y, yaw) in mounts.items())


def focus_camera(width: int = 224, height: int = 224, fov: float = 30.0) -> CameraConfig:
    """The narrow front camera the traffic query reads the lamps through.

    A 90-degree view 224 px wide has a focal length of 112 px, so a 0.26 m lamp at 20 m
    spans 1.5 px (0.8 px at the ``small`` preset's 128 px); at 30 degrees the focal length
    is 418 px and the lamp 5.4 px (2.4 px at 45 m). The view turns a little right (the
    heads stand right of the stop line) and up (the housing is 3-4 m above the ground),
    so it holds a head 2.5 m right of the ego's lane from about 8 m on.
    """
    return CameraConfig(FOCUS_CAMERA, width, height, fov, x=1.0, y=0.0, z=1.6, yaw=-0.1, pitch=-0.05)


@dataclass(frozen=True)
class CameraRig:
    """The ego's cameras, in the order views are rendered and stored."""

    cameras: tuple[CameraConfig, ...] = field(default_factory=default_cameras)

    def __post_init__(self) -> None:
        names = [c.name for c in self.cameras]
        assert len(set(names)) == len(names), f"camera names must be unique: {names}"

    @staticmethod
    def default(focus: bool = False, **kwargs) -> CameraRig:
        """The four default cameras, and the :func:`focus_camera` after them when ``focus``;
        ``kwargs`` go to :func:`default_cameras` (width, height, fov, z, pitch)."""
        cams = default_cameras(**kwargs)
        if focus:
            cams = (*cams, focus_camera(kwargs.get("width", 224), kwargs.get("height", 224)))
        return CameraRig(cams)

    @property
    def names(self) -> list[str]:
        return [c.name for c in self.cameras]

    def __iter__(self) -> Iterator[CameraConfig]:
        return iter(self.cameras)

    def __len__(self) -> int:
        return len(self.cameras)

    def __getitem__(self, name: str) -> CameraConfig:
        for cam in self.cameras:
            if cam.name == name:
                return cam
        raise KeyError(f"no camera {name!r}; the rig has {self.names}")

    def with_image_size(self, width: int, height: int) -> CameraRig:
        return CameraRig(tuple(replace(c, width=width, height=height) for c in self.cameras))

    def intrinsics(self) -> dict[str, np.ndarray]:
        """3x3 K per camera name."""
        return {c.name: c.intrinsics() for c in self.cameras}

    def extrinsics(self) -> dict[str, np.ndarray]:
        """4x4 camera-from-ego per camera name."""
        return {c.name: c.extrinsics() for c in self.cameras}

    def to_dict(self) -> dict:
        return {"cameras": [c.to_dict() for c in self.cameras]}

    @staticmethod
    def from_dict(data: dict) -> CameraRig:
        return CameraRig(tuple(CameraConfig.from_dict(c) for c in data["cameras"]))


def ego_from_world(ego_pose: np.ndarray) -> np.ndarray:
    """4x4 transform of world points into the ego frame; ``ego_pose = (x, y, heading)``."""
    x, y, h = ego_pose.tolist() if isinstance(ego_pose, np.ndarray) else map(float, ego_pose)
    c, s = math.cos(h), math.sin(h)
    return np.array([[c, s, 0.0, -(c * x + s * y)], [-s, c, 0.0, s * x - c * y], [0.0, 0.0, 1.0, 0.0],
                     [0.0, 0.0, 0.0, 1.0]])  # fmt: skip


def camera_from_world(ego_pose: np.ndarray, cam: CameraConfig) -> np.ndarray:
    """4x4 transform of world points into ``cam``'s frame."""
    return _extrinsics(cam) @ ego_from_world(ego_pose)


def project(points_world: np.ndarray, ego_pose: np.ndarray, cam: CameraConfig) -> tuple[np.ndarray, np.ndarray]:
    """The exact pinhole projection of world points into ``cam``.

    :param points_world: (N, 3) world points [m]
    :param ego_pose: (3,) ego x [m], y [m], heading [rad]
    :return: pixel coordinates (N, 2) [px] and depth along the optical axis (N,) [m];
        points with depth <= 0 are behind the camera and get NaN pixels.
    """
    pts = np.asarray(points_world, dtype=float).reshape(-1, 3)
    m = camera_from_world(ego_pose, cam)
    pc = pts @ m[:3, :3].T + m[:3, 3]  # (N, 3) camera frame
    depth = pc[:, 2]
    with np.errstate(divide="ignore", invalid="ignore"):
        uvw = pc @ camera_matrix(cam).T
        uv = uvw[:, :2] / depth[:, None]
    uv[depth <= 0] = np.nan
    return uv, depth


def ground_homography(ego_pose: np.ndarray, cam: CameraConfig) -> np.ndarray:
    """3x3 homography from world ground points ``(x, y, 1)`` (z = 0) to homogeneous pixels."""
    m = camera_from_world(ego_pose, cam)
    return camera_matrix(cam) @ m[:3, [0, 1, 3]]


def pixel_rays(cam: CameraConfig) -> np.ndarray:
    """Unit ray directions (H, W, 3) in the ego frame through every pixel centre."""
    x, y, z = pixel_ray_planes(cam)
    return np.stack([x, y, z], axis=-1)


def pixel_ray_planes(cam: CameraConfig, dtype: type = np.float64) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """The unit rays' x, y and z components, each (H, W): 2-D planes, not a trailing axis of three,
    keep every operation one fast elementwise loop."""
    m = (np.linalg.inv(cam.intrinsics()).T @ cam.rotation()).astype(dtype)  # camera -> ego: R^T on row vectors
    u = np.arange(cam.width, dtype=dtype)[None, :]
    v = np.arange(cam.height, dtype=dtype)[:, None]
    planes = [u * m[0, i] + v * m[1, i] + m[2, i] for i in range(3)]  # (u, v, 1) @ m, one component each
    norm = np.sqrt(planes[0] * planes[0] + planes[1] * planes[1] + planes[2] * planes[2])
    return tuple(p / norm for p in planes)
