"""Scoring behaviours no other test pins (issue 21): the lane share over the distance driven on a
route that ended early, and km driven capped at the route's length.

Every route here has its length, its progress along it and the distance driven all different,
so a share or a total taken over the wrong one of them gives another number. Expected values
are worked out by hand in the comments.
"""

from __future__ import annotations

import pytest

from php_cli.evaluate import scoring
from tests.evaluate.test_scoring import hit, record


def test_lane_share_of_a_route_ended_early_is_over_the_distance_driven():
    # A 1000 m route left after 200 m along it (deviation) with 250 m driven (it wandered):
    # 30 m off-lane + 20 m wrong-way = 50 m of 250 m driven = 20 %: IS = 1 - 0.20 = 0.80,
    # RC = 200 / 1000 = 20 %, DS = 20 * 0.8 = 16.
    # (Over the route's length 5 %, over the progress 25 %, off-lane alone 12 %, wrong-way alone 8 %.)
    r = record(length=1000.0, progress=200.0, reason="deviation", driven=250.0, off=30.0, wrong=20.0)
    s = scoring.score_route(r)
    assert s["lane_pct"] == pytest.approx(20.0)
    assert s["IS"] == pytest.approx(0.80)
    assert s["RC"] == pytest.approx(20.0)
    assert s["DS"] == pytest.approx(16.0)
    assert scoring.summarise([r])["lane_pct_mean"] == pytest.approx(20.0)


def test_the_lane_share_multiplies_the_other_penalties():
    # The same early end with a red light: 0.70 * 0.80 = 0.56; DS = 20 * 0.56 = 11.2.
    r = record(length=1000.0, progress=200.0, reason="deviation", driven=250.0, off=30.0, wrong=20.0,
               infractions=[{"t": 4.0, "kind": "red_light", "xy": [0.0, 0.0]}])  # fmt: skip
    s = scoring.score_route(r)
    assert s["IS"] == pytest.approx(0.56)
    assert s["DS"] == pytest.approx(11.2)


def test_km_driven_is_capped_at_the_route_length():
    # Route 0: 1000 m long, completed with 1500 m of progress recorded (it drove on past the end;
    # 1600 m driven): counts 1000 m. Route 1: 2000 m long, left after 500 m (700 m driven): 500 m.
    # km driven = (1000 + 500) / 1000 = 1.5 (uncapped progress 2.0, distance driven 2.3, lengths 3.0).
    # Infractions: two vehicle collisions (two cars) and one red light:
    #   vehicle 2 / 1.5 = 1.333 per km, red light 1 / 1.5 = 0.667 per km.
    a = record(0, length=1000.0, progress=1500.0, driven=1600.0, infractions=[hit(1.0, actor="a"), hit(2.0, actor="b")])
    b = record(1, length=2000.0, progress=500.0, reason="timeout", driven=700.0,
               infractions=[{"t": 3.0, "kind": "red_light", "xy": [0.0, 0.0]}])  # fmt: skip
    s = scoring.summarise([a, b])
    assert s["km_driven"] == pytest.approx(1.5)
    assert s["infractions"]["collision_vehicle"] == 2 and s["infractions"]["red_light"] == 1
    assert s["infractions_per_km"]["collision_vehicle"] == pytest.approx(2 / 1.5)
    assert s["infractions_per_km"]["red_light"] == pytest.approx(1 / 1.5)
    assert s["infractions_per_km"]["collision_pedestrian"] == 0.0
    # RC: the completed route 100; the other 500 / 2000 = 25 %.
    assert s["RC"] == pytest.approx((100.0 + 25.0) / 2)
