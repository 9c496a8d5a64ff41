"""The php agent's cameras: the four views rendered live from the episode's scene, as ``php gen-data`` does.

Same renderer (:func:`~php_cli.sensors.render.render_views`) with the checkpoint's camera
rig, the route's weather and the default :class:`~php_cli.sensors.config.RenderConfig`,
OpenCV on one thread, a render generator seeded per episode as gen-data seeds it
(``(seed, crc32(town), 1)``), and the same JPEG round trip at gen-data's default quality,
so the network sees in closed loop what it saw in training.
"""

from __future__ import annotations

import zlib

import cv2
import numpy as np

from php_cli.sensors.camera import CameraRig
from php_cli.sensors.config import RenderConfig
from php_cli.sensors.render import opencv_threads, render_views
from php_cli.sensors.weather import Weather
from php_cli.world.scene import SceneState

GEN_DATA_IMAGE_SIZE = (224, 224)  # gen-data's default camera image (width, height) [px]
GEN_DATA_JPEG_QUALITY = 90  # gen-data's default JPEG quality
RENDER_STREAM = 1  # gen-data's tag of the render generator of an episode


def render_rng(town: str, seed: int) -> np.random.Generator:
    """The render generator gen-data gives the episode ``(town, seed)``."""
    return np.random.default_rng([int(seed), zlib.crc32(town.encode()), RENDER_STREAM])


def jpeg_round_trip(image: np.ndarray, quality: int) -> np.ndarray:
    """``image`` (H, W, 3) uint8 RGB encoded as JPEG and decoded again, as a dataset stores and reads it."""
    ok, buf = cv2.imencode(".jpg", cv2.cvtColor(image, cv2.COLOR_RGB2BGR), [cv2.IMWRITE_JPEG_QUALITY, quality])
    if not ok:
        raise RuntimeError("cannot encode a camera view as JPEG")
    return cv2.cvtColor(cv2.imdecode(buf, cv2.IMREAD_COLOR), cv2.COLOR_BGR2RGB)


class LiveCameras:
    """Renders a rig's views of live scenes for one episode."""

    def __init__(
        self,
        rig: CameraRig,
        weather: Weather,
        rng: np.random.Generator,
        jpeg_quality: int | None = GEN_DATA_JPEG_QUALITY,
        render: RenderConfig | None = None,
    ) -> None:
        self.rig = rig
        self.weather = weather
        self.rng = rng
        self.jpeg_quality = jpeg_quality
        self.render_config = render or RenderConfig()

    def render(self, scene: SceneState) -> dict[str, np.ndarray]:
        """``{camera name: (H, W, 3) uint8 RGB}`` of ``scene``, in rig order."""
        with opencv_threads(1):
            views = render_views(scene, self.rig, self.weather, self.rng, self.render_config)
            if self.jpeg_quality is not None:
                views = {name: jpeg_round_trip(im, self.jpeg_quality) for name, im in views.items()}
        return views
