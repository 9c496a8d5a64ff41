"""The one inference entry point: a checkpoint in, :class:`Prediction` objects out.

>>> p = Predictor.load("run/best.pt")
>>> pred = p.predict(frame["images"], frame["target_point"])
>>> pred.points, pred.score, pred.plan_prob, pred.signal_prob

Images are camera name -> (H, W, 3) uint8 RGB of any size (resized to the network's
``image_size`` as in training); the target point is (2,) [m] in the ego frame (the network
reads no speed; the interpreter takes the ego's from its caller). Closed-loop evaluation,
open-loop metrics and ``php export`` all call this.

The end-to-end baseline's checkpoints (``model.kind = e2e``) load as a :class:`WaypointPredictor`:

>>> w = WaypointPredictor.load("e2e_run/best.pt")
>>> w.predict(frame["images"], frame["target_point"], frame["ego_speed"]).waypoints  # (K, 2) [m]

Each refuses the other's checkpoint with a :class:`CheckpointError` that names the file
and its kind (:func:`check_kind`).
"""

from __future__ import annotations

import os
from collections.abc import Mapping
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np
import torch

from php_cli.label.config import LabelConfig
from php_cli.model.checkpoint import CheckpointError, load_checkpoint
from php_cli.model.config import ModelConfig, preset
from php_cli.model.e2e import E2ENet
from php_cli.model.inputs import prepare_views
from php_cli.model.network import PHPNet
from php_cli.model.prediction import Prediction
from php_cli.sensors.camera import CameraRig


def resolve_device(device: str) -> torch.device:
    """``cpu`` | ``cuda`` | ``auto`` (cuda when available)."""
    if device == "auto":
        return torch.device("cuda" if torch.cuda.is_available() else "cpu")
    if device == "cuda" and not torch.cuda.is_available():
        raise ValueError("--device cuda: no CUDA device is available")
    return torch.device(device)


def outputs_to_numpy(outputs: dict[str, torch.Tensor]) -> dict[str, np.ndarray]:
    """Raw network outputs -> probabilities and values, stacked over the batch (open-loop metrics' form)."""
    sig = torch.sigmoid
    return {
        "points": outputs["points"].float().cpu().numpy(),
        "score": sig(outputs["exist"]).float().cpu().numpy(),
        "int_prob": sig(outputs["int"]).float().cpu().numpy(),
        "dir_prob": sig(outputs["dir"]).float().cpu().numpy(),
        "occ_prob": sig(outputs["occ"]).float().cpu().numpy(),
        "plan_prob": sig(outputs["plan"]).float().cpu().numpy(),
        "speed": outputs["speed"].float().cpu().numpy(),
        "signal_prob": outputs["signal"].float().softmax(-1).cpu().numpy(),
    }


AGENT_OF_KIND = {"php": "php", "e2e": "e2e"}  # the php eval --agent that drives a network of each kind


def model_kind(state: dict[str, Any]) -> str:
    """``model.kind`` of a checkpoint's dict (a checkpoint saved before the key existed holds a php network)."""
    config = state.get("model_config")
    return str(config.get("kind", "php")) if isinstance(config, Mapping) else "php"


def check_kind(state: dict[str, Any], path: str | os.PathLike, kind: str) -> None:
    """CheckpointError unless the checkpoint at ``path`` holds a network of ``kind``."""
    found = model_kind(state)
    if found != kind:
        drive = f"; php eval --agent {AGENT_OF_KIND[found]} drives it" if found in AGENT_OF_KIND else ""
        raise CheckpointError(Path(path), f"holds {_a(found)} network (model.kind = {found}), not {_a(kind)} "
                              f"one{drive}")  # fmt: skip


def _a(kind: str) -> str:
    return ("an " if kind[:1] in "aeiou" else "a ") + kind


def _network(state: dict[str, Any], path: Path, build) -> tuple[Any, LabelConfig, CameraRig | None]:
    """The network ``build(cfg, rig)`` of a checkpoint's configs with its weights, its label config and rig."""
    try:
        cfg = ModelConfig.from_dict(dict(state["model_config"]))
        label_config = LabelConfig.from_dict(dict(state["label_config"]))
        rig = CameraRig.from_dict(state["camera_rig"]) if state.get("camera_rig") else None
        model = build(cfg, rig)
        model.load_state_dict(state["model"])
    except (TypeError, ValueError, KeyError, RuntimeError) as e:
        raise CheckpointError(path, f"does not describe a network this version builds ({e})") from e
    return model, label_config, rig


class Predictor:
    """A network in eval mode with everything needed to feed it and read it."""

    def __init__(
        self,
        model: PHPNet,
        label_config: LabelConfig,
        camera_rig: CameraRig | None = None,
        path: Path | None = None,
        device: str | torch.device = "cpu",
        min_score: float | None = None,
    ) -> None:
        """``min_score``: the lane existence cut-off of the predictions; None: the network's ``min_score``."""
        self.device = torch.device(device)
        self.model = model.to(self.device).eval()
        self.config: ModelConfig = model.cfg
        self.label_config = label_config
        self.camera_rig = camera_rig
        self.camera_names: tuple[str, ...] = tuple(self.config.cameras)
        self.image_size: tuple[int, int] = tuple(self.config.image_size)  # type: ignore[assignment]
        self.min_score = float(self.config.min_score if min_score is None else min_score)
        self.path = path

    @staticmethod
    def load(path: str | os.PathLike, device: str = "cpu", min_score: float | None = None) -> Predictor:
        """The checkpoint's network, ready to predict (``min_score``: see :class:`Predictor`).
        Raises :class:`CheckpointError` on a bad file."""
        return Predictor.from_state(load_checkpoint(path), path, device, min_score)

    @staticmethod
    def from_state(
        state: dict[str, Any], path: str | os.PathLike, device: str = "cpu", min_score: float | None = None
    ) -> Predictor:
        """The network of a checkpoint already read from ``path`` (``load_checkpoint``'s dict)."""
        path = Path(path)
        check_kind(state, path, "php")
        model, label_config, rig = _network(state, path, PHPNet)
        return Predictor(model, label_config, rig, path, resolve_device(device), min_score)

    @staticmethod
    def untrained(
        preset_name: str, label_config: LabelConfig | None = None, camera_rig: CameraRig | None = None, seed: int = 0
    ) -> Predictor:
        """A freshly initialised network of a preset (latency benchmarks, tests)."""
        label_config = label_config or LabelConfig()
        torch.manual_seed(seed)
        cfg = preset(preset_name, nd=label_config.nd, np=label_config.np, bev_range=tuple(label_config.bev_range))
        return Predictor(PHPNet(cfg, camera_rig), label_config, camera_rig)

    @torch.inference_mode()
    def forward_numpy(self, images: Mapping[str, np.ndarray], target_point: np.ndarray) -> dict[str, np.ndarray]:
        """Stacked probabilities (see :func:`outputs_to_numpy`) for a batch of frames."""
        views = torch.from_numpy(prepare_views(images, self.camera_names, self.image_size)).to(self.device)
        target = torch.as_tensor(np.asarray(target_point, np.float32).reshape(-1, 2), device=self.device)
        return outputs_to_numpy(self.model(views, target))

    def predict_batch(self, images: Mapping[str, np.ndarray], target_point: np.ndarray) -> list[Prediction]:
        """Camera name -> (B, H, W, 3) uint8, target (B, 2) [m] -> B predictions."""
        out = self.forward_numpy(images, target_point)
        targets = np.asarray(target_point, np.float32).reshape(-1, 2)
        return [
            Prediction.from_arrays(
                points=out["points"][i],
                score=out["score"][i],
                int_prob=out["int_prob"][i],
                dir_prob=out["dir_prob"][i],
                occ_prob=out["occ_prob"][i],
                plan_prob=out["plan_prob"][i],
                speed=float(out["speed"][i]),
                signal_prob=out["signal_prob"][i],
                target_point=targets[i],
                min_score=self.min_score,
            )
            for i in range(len(targets))
        ]

    def predict(self, images: Mapping[str, np.ndarray], target_point: np.ndarray) -> Prediction:
        """One frame: camera name -> (H, W, 3) uint8 RGB, target (2,) [m]."""
        batch = {name: np.asarray(im)[None] for name, im in images.items()}
        return self.predict_batch(batch, np.asarray(target_point, np.float32)[None])[0]


@dataclass
class WaypointPrediction:
    """What the end-to-end network says of one frame."""

    waypoints: np.ndarray  # (K, 2) float [m], ego frame, the ego's centre dt, 2 dt, ... ahead
    dt: float  # time between waypoints [s] (model.e2e.waypoint_dt)
    signal_prob: np.ndarray | None = None  # (4,) none, green, yellow, red; None without the head


class WaypointPredictor:
    """The end-to-end baseline (``model.kind = e2e``) in eval mode, fed as :class:`Predictor` feeds its network."""

    def __init__(self, model: E2ENet, camera_rig: CameraRig | None = None, path: Path | None = None,
                 device: str | torch.device = "cpu") -> None:  # fmt: skip
        self.device = torch.device(device)
        self.model = model.to(self.device).eval()
        self.config: ModelConfig = model.cfg
        self.camera_rig = camera_rig
        self.camera_names: tuple[str, ...] = tuple(self.config.cameras)
        self.image_size: tuple[int, int] = tuple(self.config.image_size)  # type: ignore[assignment]
        self.path = path

    @staticmethod
    def load(path: str | os.PathLike, device: str = "cpu") -> WaypointPredictor:
        """The checkpoint's network; :class:`CheckpointError` on a bad file or a php network's checkpoint."""
        return WaypointPredictor.from_state(load_checkpoint(path), path, device)

    @staticmethod
    def from_state(state: dict[str, Any], path: str | os.PathLike, device: str = "cpu") -> WaypointPredictor:
        """The network of a checkpoint already read from ``path`` (``load_checkpoint``'s dict)."""
        path = Path(path)
        check_kind(state, path, "e2e")
        model, _, rig = _network(state, path, E2ENet)
        return WaypointPredictor(model, rig, path, resolve_device(device))

    @torch.inference_mode()
    def predict(self, images: Mapping[str, np.ndarray], target_point: np.ndarray, speed: float) -> WaypointPrediction:
        """One frame: camera name -> (H, W, 3) uint8 RGB, target (2,) [m], the ego's speed [m/s]."""
        batch = {name: np.asarray(im)[None] for name, im in images.items()}
        views = torch.from_numpy(prepare_views(batch, self.camera_names, self.image_size)).to(self.device)
        target = torch.as_tensor(np.asarray(target_point, np.float32).reshape(1, 2), device=self.device)
        out = self.model(views, target, torch.tensor([float(speed)], device=self.device))
        signal = out["signal"][0].float().softmax(-1).cpu().numpy() if "signal" in out else None
        return WaypointPrediction(out["waypoints"][0].float().cpu().numpy(), float(self.config.e2e.waypoint_dt), signal)
