"""Steering noise injected into the expert's driving while a raw dataset is recorded.

Every training frame of a plain run is seen from the expert's own, centred pose; once a
network's driving drifts, it looks at the road from poses it has never seen. Following
the noise injection of conditional imitation learning (Codevilla et al., ICRA 2018) and
DART (Laskey et al., CoRL 2017), a share of the episodes adds triangular steering pulses
to the expert's command: the offset rises linearly to a random peak and falls back over
a random duration, with a random pause between pulses. The expert, which steers from
the ego's actual pose, recovers; the recorded controls stay the expert's own commands
and the labels the scene's truth, so the data shows how to get back, not how to swerve.

Noise draws come from their own generator (stream 3 of the episode), so an episode
without noise is bit for bit the episode of a run without this feature.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from php_cli.dataset.config_io import ConfigError


@dataclass
class NoiseConfig:
    share: float = 0.0  # fraction of the episodes driven with steering noise (0: none)
    steer: float = 0.3  # largest peak offset of a pulse [rad]; each pulse draws its peak in [steer/3, steer]
    duration: tuple[float, float] = (0.8, 2.0)  # a pulse's length, drawn uniformly in this range [s]
    gap: tuple[float, float] = (2.0, 6.0)  # the pause before each pulse, drawn uniformly in this range [s]

    def check(self) -> None:
        if not (math.isfinite(self.share) and 0.0 <= self.share <= 1.0):
            raise ConfigError("noise.share", f"must be in [0, 1], not {self.share}")
        if not (math.isfinite(self.steer) and 0.0 <= self.steer <= math.pi / 4):
            raise ConfigError("noise.steer", f"must be in [0, pi/4] rad, not {self.steer}")
        for key, (lo, hi) in (("duration", self.duration), ("gap", self.gap)):
            if not (math.isfinite(lo) and math.isfinite(hi) and 0.0 < lo <= hi):
                raise ConfigError(f"noise.{key}", f"must be a range 0 < low <= high [s], not {[lo, hi]}")


class SteeringNoise:
    """The offset [rad] to add to the expert's steering at each physics step of one episode."""

    def __init__(self, cfg: NoiseConfig, rng: np.random.Generator, dt: float) -> None:
        self.cfg, self.rng, self.dt = cfg, rng, dt
        self.active = bool(rng.random() < cfg.share) and cfg.steer > 0
        self._t = 0.0
        self._start, self._length, self._peak = self._next(0.0)

    def _next(self, after: float) -> tuple[float, float, float]:
        start = after + float(self.rng.uniform(*self.cfg.gap))
        length = float(self.rng.uniform(*self.cfg.duration))
        peak = float(self.rng.uniform(self.cfg.steer / 3.0, self.cfg.steer)) * (
            1.0 if self.rng.random() < 0.5 else -1.0
        )
        return start, length, peak

    def offset(self) -> float:
        """This step's steering offset [rad] (0 outside a pulse or in an episode without noise); advances time."""
        if not self.active:
            return 0.0
        t = self._t
        self._t += self.dt
        if t >= self._start + self._length:
            self._start, self._length, self._peak = self._next(self._start + self._length)
        if t < self._start:
            return 0.0
        phase = (t - self._start) / self._length  # 0 .. 1 over the pulse
        return self._peak * (1.0 - abs(2.0 * phase - 1.0))
