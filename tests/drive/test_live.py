"""The php agent's live cameras render what gen-data stores: the same seed rule, image size and JPEG quality."""

from __future__ import annotations

import cv2
import numpy as np

from php_cli.drive.agents import PhpAgent, live_rig
from php_cli.drive.live import LiveCameras
from php_cli.gen.config import GenConfig
from php_cli.gen.episode import camera_rig, generate_episode, render_rng, work_plan
from php_cli.world.sim import Episode, EpisodeConfig
from php_cli.world.towns import get_town


class _Camera:
    """A stand-in network: the agent's cameras are all this test reads."""

    def __init__(self, rig) -> None:
        self.camera_rig, self.camera_names, self.path = rig, tuple(rig.names), None

    def predict(self, images, target_point):
        return None


def test_a_live_render_of_an_episode_is_gen_datas_stored_image_of_that_frame():
    # gen-data's first frame of a figure8 episode (after 1 s of warm-up), and the php agent rendering
    # the same episode at the same step with the dataset's rig: pixel for pixel the decoded JPEGs.
    cfg = GenConfig(towns=["figure8"], episodes=1, frames=1, image_size=(48, 32), plan_tail=0.5)
    unit = work_plan(cfg)[0]
    stored = generate_episode(unit, cfg).table
    config = EpisodeConfig(dt=cfg.dt, route_length=cfg.route_length, traffic=cfg.traffic, pedestrians=cfg.pedestrians)
    episode = Episode(get_town(unit.town), unit.seed, config)
    agent = PhpAgent(_Camera(camera_rig(cfg)))
    agent.reset(episode, unit.weather)
    for _ in range(cfg.warmup_steps):
        episode.step()
    agent.perceive(episode)
    live = agent.last["images"]
    assert sorted(live) == sorted(camera_rig(cfg).names)
    for name, image in live.items():
        data = np.frombuffer(stored.column(f"image.{name}")[0].as_py(), np.uint8)
        np.testing.assert_array_equal(image, cv2.cvtColor(cv2.imdecode(data, cv2.IMREAD_COLOR), cv2.COLOR_BGR2RGB))


def test_without_a_rig_in_the_checkpoint_the_agent_renders_gen_datas_default_cameras_and_quality():
    camera = _Camera(camera_rig(GenConfig()))
    camera.camera_rig = None
    assert live_rig(camera).to_dict() == camera_rig(GenConfig()).to_dict()
    assert PhpAgent(camera).jpeg_quality == GenConfig().jpeg_quality
    assert LiveCameras(live_rig(camera), None, render_rng("figure8", 0)).jpeg_quality == GenConfig().jpeg_quality
