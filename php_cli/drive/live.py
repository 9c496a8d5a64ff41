"""The php agent's cameras: the views rendered live from the episode's scene, as ``php gen-data`` does.

Same renderer (:func:`~php_cli.sensors.render.render_views`) with the checkpoint's camera
rig, the route's weather and the default :class:`~php_cli.sensors.config.RenderConfig`,
OpenCV on one thread, gen-data's render generator of the episode
(:func:`php_cli.gen.episode.render_rng`) and its JPEG round trip
(:func:`php_cli.gen.episode.encode_view`) at gen-data's default quality
(``GenConfig.jpeg_quality``), so the network sees in closed loop what it saw in training:
the rules are imported from gen-data, not copied.
"""

from __future__ import annotations

import cv2
import numpy as np

from php_cli.gen.config import GenConfig
from php_cli.gen.episode import encode_view, render_rng
from php_cli.sensors.camera import CameraRig
from php_cli.sensors.config import RenderConfig
from php_cli.sensors.render import opencv_threads, render_views
from php_cli.sensors.weather import Weather
from php_cli.world.scene import SceneState

__all__ = ["LiveCameras", "jpeg_round_trip", "render_rng"]


def jpeg_round_trip(image: np.ndarray, quality: int) -> np.ndarray:
    """``image`` (H, W, 3) uint8 RGB encoded as gen-data stores it and decoded again, as a dataset reads it."""
    data = np.frombuffer(encode_view(image, "jpg", quality), np.uint8)
    return cv2.cvtColor(cv2.imdecode(data, cv2.IMREAD_COLOR), cv2.COLOR_BGR2RGB)


class LiveCameras:
    """Renders a rig's views of live scenes for one episode."""

    def __init__(
        self,
        rig: CameraRig,
        weather: Weather,
        rng: np.random.Generator,
        jpeg_quality: int | None = GenConfig.jpeg_quality,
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
