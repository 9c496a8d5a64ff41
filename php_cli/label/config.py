"""The labeller's configuration: BEV range, double-edge sizes and look-ahead distances.

Ego frame: x forward, y left [m]. Saved inside every labelled dataset (``to_dict``) so
the labels can be reproduced and the network sized from them; ``from_dict`` reads it
back (``php_cli.dataset.config_io``) and ``check`` raises ``ConfigError`` naming the field.
``signal_distance`` is recorded but fixed: the labeller copies the signal the simulator
stored with each frame, decided at ``SIMULATOR_SIGNAL_DISTANCE``, so another value is
refused rather than silently ignored (docs/deviations.md).
"""

from __future__ import annotations

import math
from dataclasses import asdict, dataclass
from typing import Any

from php_cli.dataset.config_io import ConfigError, config_from_dict

# php_cli.world.sim.SIGNAL_DISTANCE (a test keeps them equal; importing the simulator here would
# load highway-env for every label config): the simulator decides the stored ``scene.signal`` with it.
SIMULATOR_SIGNAL_DISTANCE = 30.0
OCCUPANCY_MODES = ("section", "strip")  # LabelConfig.occupancy: what of a cross-section a box must meet


@dataclass
class LabelConfig:
    bev_range: tuple[float, float, float, float] = (
        -20.0,
        -30.0,
        40.0,
        30.0,
    )  # x_min, y_min, x_max, y_max [m], ego frame
    nd: int = 30  # N_d: double-edges per frame (lanes kept; the rest padded)
    np: int = 20  # N_p: points per double-edge, N_p/2 on each edge; even, >= 4
    plan_distance: float = 40.0  # D: look-ahead along the expert's path that ``plan`` marks [m]
    signal_distance: float = (
        SIMULATOR_SIGNAL_DISTANCE  # range of the light governing the route [m]; must be the simulator's
    )
    min_length: float = 1.0  # clipped lane pieces shorter than this are dropped [m]
    occupancy: str = "section"  # occ = 0 where a box meets the cross-section line ("section", the paper's) or
    # the section's strip, half-way to its neighbours ("strip": walkers between two sections count)

    @property
    def points_per_edge(self) -> int:
        """N_p / 2."""
        return self.np // 2

    def check(self) -> None:
        """Raise ``ConfigError`` naming the first bad field."""
        if len(self.bev_range) != 4 or not all(math.isfinite(float(v)) for v in self.bev_range):
            raise ConfigError(
                "bev_range", f"must be 4 finite numbers (x_min, y_min, x_max, y_max), got {self.bev_range!r}"
            )
        x_min, y_min, x_max, y_max = (float(v) for v in self.bev_range)
        if x_min >= x_max or y_min >= y_max:
            raise ConfigError(
                "bev_range",
                f"is empty: x in [{x_min}, {x_max}], y in [{y_min}, {y_max}] (need x_min < x_max, y_min < y_max)",
            )
        if not (x_min <= 0.0 <= x_max and y_min <= 0.0 <= y_max):
            raise ConfigError("bev_range", f"{self.bev_range!r} must contain the ego at (0, 0)")
        if isinstance(self.nd, bool) or not isinstance(self.nd, int) or self.nd < 1:
            raise ConfigError("nd", f"must be an integer >= 1, got {self.nd!r}")
        if isinstance(self.np, bool) or not isinstance(self.np, int) or self.np < 4 or self.np % 2:
            raise ConfigError("np", f"must be an even integer >= 4 (N_p/2 points per edge), got {self.np!r}")
        for key, value in (("plan_distance", self.plan_distance), ("signal_distance", self.signal_distance)):
            if not (math.isfinite(value) and value > 0):
                raise ConfigError(key, f"must be positive [m], got {value!r}")
        if self.signal_distance != SIMULATOR_SIGNAL_DISTANCE:
            raise ConfigError(
                "signal_distance",
                f"must be {SIMULATOR_SIGNAL_DISTANCE} [m], not {self.signal_distance!r}: the raw frames' signal was "
                "decided by the simulator at that range (docs/deviations.md)",
            )
        if self.occupancy not in OCCUPANCY_MODES:
            raise ConfigError("occupancy", f"must be one of {', '.join(OCCUPANCY_MODES)}, got {self.occupancy!r}")
        if not (math.isfinite(self.min_length) and self.min_length >= 0):
            raise ConfigError("min_length", f"must be >= 0 [m], got {self.min_length!r}")

    def to_dict(self) -> dict[str, Any]:
        d = asdict(self)
        d["bev_range"] = [float(v) for v in self.bev_range]
        return d

    @staticmethod
    def from_dict(d: dict[str, Any]) -> LabelConfig:
        """Inverse of :meth:`to_dict`, checked; unknown keys are an error, missing keys take defaults."""
        cfg = config_from_dict(LabelConfig, d)
        cfg.check()
        return cfg
