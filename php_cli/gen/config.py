"""The raw dataset's generating configuration, saved in every dataset's ``meta/info.json``.

``GenConfig`` holds what decides a dataset's content; how a run is executed (workers,
``--num-shards``/``--shard-index``, resume) is not part of it, so the parts of a split
run share one config and ``php merge`` keeps it. ``GenConfig.from_dict`` reads what
``to_dict`` writes (and a ``--config`` file) and raises ``ConfigError`` naming the key.
"""

from __future__ import annotations

import math
from dataclasses import asdict, dataclass, field, fields
from typing import Any

from php_cli.sensors.config import RenderConfig
from php_cli.sensors.imu import ImuGpsConfig
from php_cli.sensors.weather import WEATHERS
from php_cli.world.towns import TOWN_NAMES
from php_cli.world.traffic import TrafficConfig

IMAGE_FORMATS = ("jpg", "png")


class ConfigError(ValueError):
    """A configuration value is wrong; ``key`` names it (``"frames"``, ``"traffic.density"``)."""

    def __init__(self, key: str, message: str) -> None:
        self.key = key
        super().__init__(message)


@dataclass
class GenConfig:
    towns: list[str] = field(default_factory=list)  # town names; episode i drives towns[i % len(towns)]
    episodes: int = 9  # episodes in the work plan
    frames: int = 20  # recorded frames per episode (fewer when the episode ends first)
    weathers: list[str] = field(default_factory=list)  # weather names; one per episode, drawn from its seed
    image_size: tuple[int, int] = (224, 224)  # camera image width, height [px]
    image_format: str = "jpg"  # "jpg" or "png"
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
        for key, names, known in (("towns", self.towns, TOWN_NAMES), ("weathers", self.weathers, list(WEATHERS))):
            if not names:
                raise ConfigError(key, "none given")
            unknown = [n for n in names if n not in known]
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
        known = {f.name for f in fields(GenConfig)}
        unknown = [k for k in data if k not in known]
        if unknown:
            raise ConfigError(unknown[0], f"unknown key; known keys: {', '.join(sorted(known))}")
        kwargs: dict[str, Any] = {}
        for key, value in data.items():
            if key in ("traffic", "render", "sensors"):
                kwargs[key] = _nested(key, value)
            elif key in ("towns", "weathers"):
                kwargs[key] = _names(key, value)
            elif key == "image_size":
                kwargs[key] = parse_image_size(value)
            elif key == "route_length":
                kwargs[key] = None if value is None else _pair(key, value)
            else:
                kwargs[key] = _scalar(key, value, GenConfig.__dataclass_fields__[key].default)
        return GenConfig(**kwargs)


_NESTED = {"traffic": TrafficConfig, "render": RenderConfig, "sensors": ImuGpsConfig}


def _nested(key: str, value: Any) -> Any:
    cls = _NESTED[key]
    if not isinstance(value, dict):
        raise ConfigError(key, f"must be an object, not {type(value).__name__}")
    defaults = cls()
    names = {f.name for f in fields(cls)}
    unknown = [k for k in value if k not in names]
    if unknown:
        raise ConfigError(f"{key}.{unknown[0]}", f"unknown key; known keys: {', '.join(sorted(names))}")
    return cls(**{k: _scalar(f"{key}.{k}", v, getattr(defaults, k)) for k, v in value.items()})


def _names(key: str, value: Any) -> list[str]:
    if isinstance(value, str):
        value = [v.strip() for v in value.split(",") if v.strip()]
    if not isinstance(value, list) or not all(isinstance(v, str) for v in value):
        raise ConfigError(key, "must be a list of names or a comma-separated string")
    return list(value)


def _pair(key: str, value: Any) -> tuple[float, float]:
    if not isinstance(value, list | tuple) or len(value) != 2:
        raise ConfigError(key, "must be a pair of numbers")
    return (_scalar(key, value[0], 0.0), _scalar(key, value[1], 0.0))


def _scalar(key: str, value: Any, default: Any) -> Any:
    """``value`` checked against the type of ``default`` (None defaults take a number or None)."""
    if isinstance(default, bool):
        if not isinstance(value, bool):
            raise ConfigError(key, f"must be true or false, not {value!r}")
        return value
    if isinstance(default, int) or isinstance(default, float) or default is None:
        if value is None and default is None:
            return None
        if isinstance(value, bool) or not isinstance(value, int | float):
            raise ConfigError(key, f"must be a number, not {value!r}")
        if isinstance(default, int):
            if value != int(value):
                raise ConfigError(key, f"must be a whole number, not {value!r}")
            return int(value)
        return float(value)
    if isinstance(default, str):
        if not isinstance(value, str):
            raise ConfigError(key, f"must be a string, not {value!r}")
        return value
    return value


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
