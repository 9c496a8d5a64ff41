"""The network's configuration and its presets (``paper``, ``small``, ``tiny``).

One :class:`ModelConfig` names a whole network; its nested :class:`LossConfig` holds the
loss weights of Section III-F (defaults are the paper's). Both are saved inside every
checkpoint (``to_dict``) and rebuilt from it (``from_dict``), so a checkpoint alone says
what it is. ``nd``, ``np`` and ``bev_range`` come from the labelled dataset the network is
trained on, not from the preset. ``hef`` and ``tgp`` (Table IV's switches) are the
network's; ``php train --no-hef`` / ``--no-tgp`` set them.

``kind`` says which network the config builds: ``php`` (the paper's, ``PHPNet``) or
``e2e``, the end-to-end baseline of ``php_cli.model.e2e`` (the paper's Fig. 1(a)), which
reads the same backbone fields (``backbone``, ``width``, ``pretrained``, ``image_size``,
``cameras``) and its own :class:`E2EConfig` (``model.e2e.*``); the double-edge fields do
not shape it. A config saved before ``kind`` existed is a php network's.
"""

from __future__ import annotations

import math
from dataclasses import asdict, dataclass, field, fields, replace
from typing import Any

from php_cli.dataset.config_io import ConfigError, config_from_dict

BACKBONES = ("resnet18", "resnet34", "resnet50")
KINDS = ("php", "e2e")  # the PHP network; the end-to-end waypoint baseline


@dataclass
class LossConfig:
    """Loss weights and matching costs (paper Section III-F; DETR/MapTR where it is silent)."""

    edge: float = 5.0  # gamma: L_edge_bev (L1 on points in BEV-normalised units)
    int: float = 2.0  # delta: L_int (focal)
    dir: float = 1.0  # epsilon: L_dir (focal)
    occ: float = 3.0  # varepsilon: L_occ (focal)
    plan: float = 4.0  # zeta: L_plan (Eq. 15)
    speed: float = 1.0  # eta: L_speed (SmoothL1 [m/s])
    signal: float = 0.1  # theta: L_signal (cross-entropy)
    exist: float = 2.0  # lane existence (focal, over all queries); the paper leaves it implicit
    match_lane: float = 5.0  # alpha: L_lane in the matching cost (Eq. 12)
    match_point: float = 2.0  # beta: L_point in the matching cost (Eq. 12)
    rho: float = 0.25  # rho of Eq. 15
    plan_min_distance: float = 1.0  # D_p2t is clamped to at least this [m] (Eq. 15 divides by it)
    focal_alpha: float = 0.25  # focal loss alpha (int, dir, occ, exist)
    focal_gamma: float = 2.0  # focal loss gamma
    signal_class_weights: tuple[float, float, float, float] = (1.0, 1.0, 1.0, 1.0)  # none, green, yellow, red

    def validate(self) -> LossConfig:
        for f in fields(self):
            value = getattr(self, f.name)
            values = value if isinstance(value, tuple) else (value,)
            if not all(isinstance(v, (int, float)) and math.isfinite(v) and v >= 0 for v in values):
                raise ValueError(f"loss.{f.name} must be a finite number >= 0, got {value!r}")
        if len(self.signal_class_weights) != 4:
            raise ValueError("loss.signal_class_weights must have 4 entries (none, green, yellow, red)")
        if self.plan_min_distance <= 0:
            raise ValueError(f"loss.plan_min_distance must be > 0 [m], got {self.plan_min_distance!r}")
        return self


@dataclass
class E2EConfig:
    """The end-to-end baseline's own part (AIM / TransFuser's GRU waypoint decoder; ``php_cli.model.e2e``)."""

    waypoints: int = 4  # future waypoints predicted (TransFuser: 4)
    waypoint_dt: float = 0.5  # time between waypoints, the first this far ahead [s] (TransFuser: 0.5 s)
    hidden: int = 64  # GRU hidden size (AIM / TransFuser: 64)
    join_dim: int = 256  # first layer of the MLP from the pooled image features to the GRU's state
    position_scale: float = 10.0  # positions enter the GRU divided by this [m]
    speed_input: bool = True  # the ego's speed / speed_scale joins the image features (as CILRS's measurement)
    speed_scale: float = 10.0  # [m/s]
    wp: float = 1.0  # weight of the L1 on the waypoints [m]
    signal: float = 0.0  # weight of an auxiliary traffic-light head (cross-entropy); 0: no such head

    def validate(self) -> E2EConfig:
        for name in ("waypoints", "hidden", "join_dim"):
            value = getattr(self, name)
            if isinstance(value, bool) or not isinstance(value, int) or value < 1:
                raise ValueError(f"e2e.{name} must be an integer >= 1, got {value!r}")
        for name, low in (("waypoint_dt", 0.0), ("position_scale", 0.0), ("speed_scale", 0.0)):
            value = getattr(self, name)
            if isinstance(value, bool) or not (
                isinstance(value, (int, float)) and math.isfinite(value) and value > low
            ):
                raise ValueError(f"e2e.{name} must be a finite number > 0, got {value!r}")
        for name in ("wp", "signal"):
            value = getattr(self, name)
            if isinstance(value, bool) or not (isinstance(value, (int, float)) and math.isfinite(value) and value >= 0):
                raise ValueError(f"e2e.{name} must be a finite number >= 0, got {value!r}")
        return self


@dataclass
class ModelConfig:
    """A whole PHP network. Shapes: B frames x 4 cameras x 3 x H x W in, N_d x N_p points out."""

    preset: str = "small"  # the preset this config started from (informational)
    kind: str = "php"  # php (the paper's network) | e2e (the end-to-end waypoint baseline, model.e2e.*)
    backbone: str = "resnet18"  # resnet18 | resnet34 | resnet50
    width: int = 16  # channels of the backbone's first stage (64 in torchvision's ResNets)
    pretrained: str = ""  # a local weights file for the backbone ("" = train from scratch)
    image_size: tuple[int, int] = (128, 128)  # W, H the network sees [px]; inputs are resized to it
    embed_dim: int = 96  # E: transformer width
    heads: int = 4  # attention heads
    ffn_dim: int = 192  # transformer feed-forward width
    enc_layers: int = 1  # K encoder layers
    dec_layers: int = 2  # K decoder layers
    dropout: float = 0.0
    nd: int = 30  # N_d double-edges (from the labelled dataset)
    np: int = 20  # N_p points per double-edge (from the labelled dataset)
    bev_range: tuple[float, float, float, float] = (-20.0, -30.0, 40.0, 30.0)  # x_min, y_min, x_max, y_max [m]
    cameras: tuple[str, ...] = ("front", "left", "right", "back")  # set from the training dataset by php train
    position: str = "sine"  # token position encoding: sine (the paper's 2D sinusoid) | ray | sine+ray
    hef: bool = True  # hierarchical feature early fusion (Eq. 4-6); off: Table IV rows A/B
    tgp: bool = True  # target-guided planning (Eq. 7-8); off: plan head on f_plan alone
    target_tokens: int = 8  # points sampled along the target vector, one token each
    rff_features: int = 64  # random Fourier features per target token (sin and cos halves)
    rff_scale: float = 1.0  # std of the random frequencies, per BEV extent
    min_score: float = 0.5  # existence score from which a predicted lane counts (interpreter, export)
    loss: LossConfig = field(default_factory=LossConfig)
    e2e: E2EConfig = field(default_factory=E2EConfig)  # read when kind = e2e

    @property
    def num_points(self) -> int:
        return self.nd * self.np

    def validate(self) -> ModelConfig:
        if self.kind not in KINDS:
            raise ValueError(f"kind must be one of {', '.join(KINDS)}, got {self.kind!r}")
        if self.backbone not in BACKBONES:
            raise ValueError(f"backbone must be one of {', '.join(BACKBONES)}, got {self.backbone!r}")
        for name in ("width", "embed_dim", "heads", "ffn_dim", "nd", "target_tokens", "rff_features"):
            value = getattr(self, name)
            if isinstance(value, bool) or not isinstance(value, int) or value < 1:
                raise ValueError(f"{name} must be an integer >= 1, got {value!r}")
        for name in ("enc_layers", "dec_layers"):
            value = getattr(self, name)
            if isinstance(value, bool) or not isinstance(value, int) or value < 0:
                raise ValueError(f"{name} must be an integer >= 0, got {value!r}")
        if self.dec_layers < 1:
            raise ValueError("dec_layers must be >= 1 (the queries need at least one look at the images)")
        if self.embed_dim % self.heads:
            raise ValueError(f"embed_dim ({self.embed_dim}) must be divisible by heads ({self.heads})")
        if self.embed_dim % 4:
            raise ValueError(f"embed_dim must be divisible by 4 (2D sinusoidal encoding), got {self.embed_dim}")
        if self.rff_features % 2:
            raise ValueError(f"rff_features must be even (sin and cos halves), got {self.rff_features}")
        if isinstance(self.np, bool) or not isinstance(self.np, int) or self.np < 4 or self.np % 2:
            raise ValueError(f"np must be an even integer >= 4, got {self.np!r}")
        if len(self.image_size) != 2 or any(int(v) < 32 for v in self.image_size):
            raise ValueError(f"image_size must be (W, H) with both >= 32 px, got {self.image_size!r}")
        x0, y0, x1, y1 = self.bev_range
        if not (x0 < 0 < x1 and y0 < 0 < y1):
            raise ValueError(f"bev_range must contain the ego strictly inside, got {self.bev_range!r}")
        if not self.cameras:
            raise ValueError("cameras must name at least one camera")
        if len(set(self.cameras)) != len(self.cameras):
            raise ValueError(f"cameras must not repeat a name, got {list(self.cameras)}")
        if self.position not in ("sine", "ray", "sine+ray"):
            raise ValueError(f"position must be sine, ray or sine+ray, got {self.position!r}")
        if not 0.0 <= self.dropout < 1.0:
            raise ValueError(f"dropout must be in [0, 1), got {self.dropout!r}")
        if not 0.0 < self.min_score < 1.0:
            raise ValueError(f"min_score must be in (0, 1), got {self.min_score!r}")
        self.loss.validate()
        self.e2e.validate()
        return self

    def to_dict(self) -> dict[str, Any]:
        d = asdict(self)
        d["image_size"] = list(self.image_size)
        d["bev_range"] = list(self.bev_range)
        d["cameras"] = list(self.cameras)
        d["loss"]["signal_class_weights"] = list(self.loss.signal_class_weights)
        return d

    @staticmethod
    def from_dict(d: dict[str, Any]) -> ModelConfig:
        """Inverse of :meth:`to_dict` (``php_cli.dataset.config_io``, as every config is read), validated;
        unknown keys are an error that names them (``loss.plan2: unknown key; ...``), missing keys take defaults."""
        try:
            cfg = config_from_dict(ModelConfig, d)
        except ConfigError as e:
            raise ConfigError(e.key, f"{e.key}: {e}") from e
        return cfg.validate()


PRESETS: dict[str, ModelConfig] = {
    # The paper's network (Section IV-A): ResNet-50, 224x224, E = 256, 6 + 6 layers.
    "paper": ModelConfig(
        preset="paper",
        backbone="resnet50",
        width=64,
        image_size=(224, 224),
        embed_dim=256,
        heads=8,
        ffn_dim=1024,
        enc_layers=6,
        dec_layers=6,
        dropout=0.1,
    ),
    # Sized by measurement for a 2-core CPU (benchmarks/model.py, docs/model.md).
    "small": ModelConfig(preset="small"),
    # For tests: a few thousand parameters' worth of everything.
    "tiny": ModelConfig(
        preset="tiny",
        width=8,
        image_size=(64, 64),
        embed_dim=32,
        heads=2,
        ffn_dim=64,
        enc_layers=1,
        dec_layers=1,
        target_tokens=4,
        rff_features=16,
    ),
}


def preset(name: str, **overrides: Any) -> ModelConfig:
    """A copy of preset ``name`` with ``overrides`` (field names of :class:`ModelConfig`)."""
    if name not in PRESETS:
        raise ValueError(f"unknown preset {name!r}; presets: {', '.join(PRESETS)}")
    overrides.setdefault("loss", replace(PRESETS[name].loss))  # copies: the preset's own stay as they are
    overrides.setdefault("e2e", replace(PRESETS[name].e2e))
    return replace(PRESETS[name], **overrides).validate()
