"""Steering noise injection (CIL / DART): the pulse shape, its share of episodes, what a frame records."""

from __future__ import annotations

import math
from types import SimpleNamespace

import numpy as np
import pytest

from php_cli.dataset.config_io import ConfigError
from php_cli.gen.episode import recorded_control
from php_cli.gen.noise import NoiseConfig, SteeringNoise


def offsets(cfg: NoiseConfig, steps: int, seed: int = 0, dt: float = 0.1) -> np.ndarray:
    noise = SteeringNoise(cfg, np.random.default_rng(seed), dt)
    return np.array([noise.offset() for _ in range(steps)])


def test_no_share_no_noise():
    assert not offsets(NoiseConfig(share=0.0), 500).any()


def test_a_pulse_is_a_triangle_after_a_gap():
    # Fixed ranges make one shape: 3 s of nothing, then a 1 s pulse up to its peak at 0.5 s and back.
    # At dt = 0.1 s: steps 0-29 are 0; step 30 starts the pulse at 0; step 35, its middle, is the peak,
    # drawn in [steer/3, steer] = [0.1, 0.3] either way.
    cfg = NoiseConfig(share=1.0, steer=0.3, duration=(1.0, 1.0), gap=(3.0, 3.0))
    o = offsets(cfg, 80)
    assert not o[:30].any()
    peak = o[35]
    assert 0.1 <= abs(peak) <= 0.3
    # linear rise and fall: step 30 + k is k/5 of the peak for k = 0..5, then falls back
    np.testing.assert_allclose(o[30:41], peak * np.array([0, 0.2, 0.4, 0.6, 0.8, 1.0, 0.8, 0.6, 0.4, 0.2, 0.0]),
                               atol=1e-9)  # fmt: skip
    # the next pulse starts 3 s after this one ends (t = 4 s + 3 s = 7 s, step 70)
    assert not o[41:70].any() and o[71] != 0.0


def test_offsets_stay_within_the_largest_peak_and_repeat_with_the_seed():
    cfg = NoiseConfig(share=1.0, steer=0.2)
    o = offsets(cfg, 3000, seed=5)
    assert np.abs(o).max() <= 0.2 + 1e-12 and (o != 0).mean() > 0.1
    assert (o > 0).any() and (o < 0).any()  # both ways
    np.testing.assert_array_equal(o, offsets(cfg, 3000, seed=5))


def test_the_share_of_noisy_episodes():
    cfg = NoiseConfig(share=0.3)
    noisy = [SteeringNoise(cfg, np.random.default_rng(s), 0.1).active for s in range(2000)]
    assert abs(np.mean(noisy) - 0.3) < 0.04  # binomial sd over 2000 draws: 0.010


def test_a_frame_records_the_experts_steering_while_noise_is_added():
    ep = SimpleNamespace(last_action={"steering": 0.25, "acceleration": -1.5},
                         expert_action={"steering": 1.2, "acceleration": -1.0})  # fmt: skip
    assert recorded_control(ep, 0.0) == (0.25, -1.5)  # no noise: what the ego did
    steer, acc = recorded_control(ep, 0.1)
    assert steer == pytest.approx(math.pi / 4) and acc == -1.5  # the expert's, within +-pi/4


@pytest.mark.parametrize(
    "kw, key", [({"share": 1.5}, "noise.share"), ({"steer": 1.0}, "noise.steer"), ({"duration": (2.0, 1.0)}, "noise.duration"),
                ({"gap": (0.0, 1.0)}, "noise.gap")],
)  # fmt: skip
def test_bad_noise_settings_name_their_key(kw, key):
    with pytest.raises(ConfigError) as e:
        NoiseConfig(**kw).check()
    assert e.value.key == key
