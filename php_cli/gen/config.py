"""The raw dataset's generating configuration, saved in every dataset's ``meta/info.json``.

``GenConfig`` holds what decides a dataset's content; how a run is executed (workers,
``--num-shards``/``--shard-index``, resume) is not part of it, so the parts of a split
run share one config and ``php merge`` keeps it. ``GenConfig.from_dict`` reads what
``to_dict`` writes (``php gen-data --config`` reads a file the same way,
``php_cli.dataset.config_io``) and raises ``ConfigError`` naming the key.
"""

from __future__ import annotations

import math
from dataclasses import asdict, dataclass, field
from typing import Any

from php_cli.dataset.config_io import ConfigError, config_from_dict
from php_cli.gen.noise import NoiseConfig
from php_cli.sensors.config import RenderConfig
from php_cli.sensors.imu import ImuGpsConfig
from php_cli.sensors.weather import WEATHERS
from php_cli.world.towns import GENERATED, TOWN_NAMES, ProceduralSpec, is_town, train_towns
from php_cli.world.towns.procedural import SpecError
from php_cli.world.traffic import TrafficConfig

IMAGE_FORMATS = ("jpg", "png")
PROCEDURAL = "procedural"  # a towns entry: a fresh generated town for every episode, proc-<episode seed>
__all__ = ["IMAGE_FORMATS", "PROCEDURAL", "ConfigError", "GenConfig", "parse_image_size", "pool_size"]


def pool_size(entry: str) -> int | None:
    """N of a ``procedural:N`` towns entry (a pool of the generated towns proc-0 .. proc-(N-1));
    None for any other entry; ConfigError for an N that is not a whole number >= 1."""
    head, sep, n = entry.partition(":")
    if head != PROCEDURAL or not sep:
        return None
    if not n.isdigit() or int(n) < 1:
        raise ConfigError("towns", f"{entry!r}: N of procedural:N must be a whole number >= 1")
    return int(n)


def parse_image_size(value: Any) -> tuple[int, int]:
    """``224`` or ``"224"`` -> (224, 224); ``"224x160"`` or ``[224, 160]`` -> (224, 160) (width, height)."""
    if isinstance(value, int) and not isinstance(value, bool):
        return (value, value)
    if isinstance(value, list | tuple) and len(value) == 2 and all(isinstance(v, int) for v in value):
        return (int(value[0]), int(value[1]))
    if isinstance(value, str):
        parts = value.lower().split("x")
        if 1 <= len(parts) <= 2 and all(p.strip().lstrip("-").isdigit() for p in parts):
            w = int(parts[0])
            return (w, int(parts[1]) if len(parts) == 2 else w)
    raise ConfigError("image_size", f"{value!r} is not W or WxH (e.g. 224 or 224x160)")


@dataclass
class GenConfig:
    towns: list[str] = field(  # towns, proc-<seed>, procedural or procedural:N; episode i drives towns[i % len(towns)]
        default_factory=train_towns, metadata={"default_help": "all training towns", "metavar": "NAME,..."}
    )
    episodes: int = 9  # episodes in the work plan
    frames: int = 20  # recorded frames per episode (fewer when the episode ends first)
    weathers: list[str] = field(  # weather presets; one per episode, drawn from its seed
        default_factory=lambda: list(WEATHERS), metadata={"default_help": "all 13", "metavar": "NAME,..."}
    )
    image_size: tuple[int, int] = field(  # camera image width, height [px]: W or WxH
        default=(224, 224), metadata={"parse": parse_image_size, "metavar": "W[xH]", "default_help": "224x224"}
    )
    focus_camera: bool = False  # a fifth, narrow (30 deg) front view for the traffic lights, stored as image.focus
    image_format: str = field(default="jpg", metadata={"metavar": "[jpg|png]"})  # image encoding
    jpeg_quality: int = 90  # 0..100
    fps: float = 2.0  # recorded frames per second of simulated time [Hz]
    seed: int = 0  # base seed: episode i simulates seed * 100003 + i
    dt: float = 0.1  # physics step [s]
    warmup: float = 1.0  # simulated time before the first frame, so the ego moves [s]
    plan_horizon: float = 60.0  # length of each frame's plan_path [m]
    plan_tail: float = 10.0  # at most this much simulated time after the last frame, for plan_path [s]
    route_length: tuple[float, float] | None = None  # sampled route length range [m]; None: the town's default
    pedestrians: bool = True
    traffic: TrafficConfig = field(default_factory=TrafficConfig)
    render: RenderConfig = field(default_factory=RenderConfig)
    sensors: ImuGpsConfig = field(default_factory=ImuGpsConfig)
    noise: NoiseConfig = field(default_factory=NoiseConfig)  # steering noise on a share of episodes (off: share 0)
    procedural: ProceduralSpec = field(default_factory=ProceduralSpec)  # what the generated towns are drawn from

    @property
    def steps_per_frame(self) -> int:
        """Physics steps between two recorded frames."""
        return round(1.0 / (self.fps * self.dt))

    @property
    def warmup_steps(self) -> int:
        return round(self.warmup / self.dt)

    def check(self) -> None:
        """Raise ConfigError for the first value out of range or unknown name."""
        positive = {"episodes": self.episodes, "frames": self.frames, "fps": self.fps, "dt": self.dt,
                    "plan_horizon": self.plan_horizon}  # fmt: skip
        for key, value in positive.items():
            if not value > 0:
                raise ConfigError(key, f"must be positive, not {value}")
        w, h = self.image_size
        if w <= 0 or h <= 0:
            raise ConfigError("image_size", f"must be positive, not {w}x{h}")
        if self.image_format not in IMAGE_FORMATS:
            raise ConfigError("image_format", f"must be one of {', '.join(IMAGE_FORMATS)}, not {self.image_format!r}")
        if not 0 <= self.jpeg_quality <= 100:
            raise ConfigError("jpeg_quality", f"must be in 0..100, not {self.jpeg_quality}")
        period = 1.0 / (self.fps * self.dt)
        if period < 1.0 - 1e-9 or not math.isclose(period, round(period), abs_tol=1e-6):
            raise ConfigError(
                "fps", f"{self.fps}: 1/fps must be a whole number of {self.dt} s physics steps (e.g. 1, 2, 5, 10)"
            )
        if self.warmup < 0 or self.plan_tail < 0:
            raise ConfigError("warmup" if self.warmup < 0 else "plan_tail", "must not be negative")
        if self.seed < 0:
            raise ConfigError("seed", f"must not be negative, not {self.seed}")
        self.noise.check()
        try:
            self.procedural.check()
        except SpecError as e:
            raise ConfigError(f"procedural.{e.key}", str(e)) from e
        towns = [*TOWN_NAMES, GENERATED, PROCEDURAL, f"{PROCEDURAL}:N"]
        for key, names, known, valid in (
            ("towns", self.towns, towns, lambda n: is_town(n) or n == PROCEDURAL or pool_size(n) is not None),
            ("weathers", self.weathers, list(WEATHERS), lambda n: n in WEATHERS),
        ):
            if not names:
                raise ConfigError(key, "none given")
            unknown = [n for n in names if not valid(n)]
            if unknown:
                raise ConfigError(key, f"unknown {key[:-1]} {unknown[0]!r}; valid {key}: {', '.join(known)}")

    def to_dict(self) -> dict[str, Any]:
        out = asdict(self)
        out["image_size"] = list(self.image_size)
        out["route_length"] = list(self.route_length) if self.route_length is not None else None
        return out

    @staticmethod
    def from_dict(data: dict[str, Any]) -> GenConfig:
        """The config of ``data`` (keys as :meth:`to_dict` writes them); missing keys take defaults."""
        return config_from_dict(GenConfig, data)
