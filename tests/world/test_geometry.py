"""Geometry helpers of php_cli.world.geometry."""

import numpy as np
import pytest

from php_cli.world import geometry as geo

# An L-shaped polyline: 2 m east, then 3 m north.
CUM = [0.0, 2.0, 5.0]
XS = [0.0, 2.0, 2.0]
YS = [0.0, 0.0, 3.0]


@pytest.mark.parametrize(
    ("s", "expected"),
    [
        (1.0, (1.0, 0.0)),  # half way along the first segment
        (2.0, (2.0, 0.0)),  # on the corner vertex
        (3.5, (2.0, 1.5)),  # 1.5 m up the second segment
        (-1.0, (0.0, 0.0)),  # clamped to the start
        (7.0, (2.0, 3.0)),  # clamped to the end
        (5.0, (2.0, 3.0)),  # exactly the end
    ],
)
def test_interp_xy_by_hand(s, expected):
    assert geo.interp_xy(CUM, XS, YS, s) == expected


def test_interp_xy_matches_np_interp_bit_for_bit():
    rng = np.random.default_rng(0)
    cum = np.concatenate([[0.0], np.cumsum(rng.uniform(0.1, 2.0, 30))])
    xs, ys = rng.normal(0.0, 100.0, 31), rng.normal(0.0, 100.0, 31)
    for s in [*rng.uniform(-3.0, cum[-1] + 3.0, 200).tolist(), *cum.tolist()]:
        x, y = geo.interp_xy(cum.tolist(), xs.tolist(), ys.tolist(), s)
        assert (x, y) == (np.interp(s, cum, xs), np.interp(s, cum, ys))
