"""Leaderboard scoring on constructed route records; expected values worked out by hand from docs/evaluation.md."""

from __future__ import annotations

import pytest

from php_cli.evaluate import scoring
from php_cli.world.infractions import Infractions


def record(index=0, town="city", length=200.0, progress=200.0, reason="completed", infractions=(),
           driven=200.0, off=0.0, wrong=0.0, latency=None) -> dict:  # fmt: skip
    return {"index": index, "id": f"r{index}", "town": town, "length_m": length,
            "outcome": {"reason": reason, "progress_m": progress},
            "infractions": list(infractions), "driven_m": driven, "off_lane_m": off, "wrong_way_m": wrong,
            "latency": latency or {}}  # fmt: skip


def hit(t, kind="vehicle", actor="vehicle-0"):
    return {"t": t, "kind": f"collision_{kind}", "xy": [0.0, 0.0], "actor": actor}


def test_vehicle_collision_and_red_light_give_is_042():
    s = scoring.score_route(record(infractions=[hit(3.0), {"t": 9.0, "kind": "red_light", "xy": [1.0, 2.0]}]))
    assert s["IS"] == pytest.approx(0.60 * 0.70)  # 0.42
    assert s["RC"] == 100.0 and s["DS"] == pytest.approx(42.0)


@pytest.mark.parametrize(
    ("kind", "penalty"),
    [("collision_pedestrian", 0.50), ("collision_vehicle", 0.60), ("collision_static", 0.65), ("red_light", 0.70),
     ("stop_sign", 0.80)],
)  # fmt: skip
def test_each_penalty(kind, penalty):
    assert scoring.score_route(record(infractions=[{"t": 1.0, "kind": kind}]))["IS"] == pytest.approx(penalty)


def test_suite_ds_is_the_mean_of_route_products_not_the_product_of_means():
    # A: RC 100, IS 0.5 (one pedestrian) -> DS 50. B: RC 50 (deviated halfway), IS 1 -> DS 50.
    a = record(0, infractions=[hit(1.0, "pedestrian", "pedestrian-0")])
    b = record(1, progress=100.0, reason="deviation")
    s = scoring.summarise([a, b], suite_routes=2)
    assert s["DS"] == pytest.approx(50.0)  # the product of the means would be 75 * 0.75 = 56.25
    assert s["RC"] == pytest.approx(75.0) and s["IS"] == pytest.approx(0.75)
    assert s["complete"] and s["ends"] == {"completed": 1, "deviation": 1}


def test_off_lane_and_wrong_way_percentages():
    # 200 m driven, 10 m off-lane + 20 m wrong-way = 15 % -> x 0.85; one pedestrian -> 0.5 x 0.85 = 0.425.
    s = scoring.score_route(record(off=10.0, wrong=20.0, infractions=[hit(2.0, "pedestrian", "p")]))
    assert s["lane_pct"] == pytest.approx(15.0)
    assert s["IS"] == pytest.approx(0.425)
    assert scoring.lane_infraction_pct(0.0, 50.0, 40.0) == 100.0  # clamped: IS goes to 0, not below
    assert scoring.lane_infraction_pct(5.0, 5.0, 0.0) == 0.0  # nothing driven, nothing to penalise


def test_two_hits_of_the_same_car_within_5_s_count_once():
    assert scoring.infraction_counts([hit(10.0), hit(13.0)])["collision_vehicle"] == 1
    assert scoring.infraction_counts([hit(10.0), hit(15.0)])["collision_vehicle"] == 2  # 5 s later: again
    assert scoring.infraction_counts([hit(10.0, actor="a"), hit(11.0, actor="b")])["collision_vehicle"] == 2
    # The window runs from the last counted hit: 0 counts, 4 not, 8 counts (8 s after 0).
    assert scoring.infraction_counts([hit(0.0), hit(4.0), hit(8.0)])["collision_vehicle"] == 2
    # Without an actor every event counts; order in the list does not matter.
    assert scoring.infraction_counts([hit(1.0, actor=None), hit(1.5, actor=None)])["collision_vehicle"] == 2
    assert scoring.infraction_counts([hit(13.0), hit(10.0)])["collision_vehicle"] == 1


def test_same_car_twice_scores_one_penalty():
    s = scoring.score_route(record(infractions=[hit(10.0), hit(12.0)]))
    assert s["IS"] == pytest.approx(0.60)


@pytest.mark.parametrize("reason", ["deviation", "blocked", "timeout"])
def test_early_ends_stop_route_completion_without_a_penalty(reason):
    # Ended 60 m into a 240 m route: RC 25 %, IS 1, DS 25.
    s = scoring.score_route(record(length=240.0, progress=60.0, reason=reason, driven=61.0))
    assert (s["RC"], s["IS"], s["DS"]) == (pytest.approx(25.0), 1.0, pytest.approx(25.0))


def test_route_completion():
    assert scoring.route_completion(197.5, 200.0, "completed") == 100.0  # the end is reached: 100, not 98.75
    assert scoring.route_completion(50.0, 200.0, "running") == 25.0
    assert scoring.route_completion(250.0, 200.0, "timeout") == 100.0  # progress past the end is clamped
    assert scoring.route_completion(-1.0, 200.0, "blocked") == 0.0


def test_infraction_score_agrees_with_the_world_monitor():
    inf = Infractions(collisions={"vehicle": 2, "pedestrian": 1, "static": 1}, red_light=1,
                      off_lane_m=3.0, wrong_way_m=1.0, driven_m=80.0)  # fmt: skip
    counts = {"collision_vehicle": 2, "collision_pedestrian": 1, "collision_static": 1, "red_light": 1}
    by_hand = 0.6**2 * 0.5 * 0.65 * 0.7 * (1 - 0.05)
    assert scoring.infraction_score(counts, scoring.lane_infraction_pct(3.0, 1.0, 80.0)) == pytest.approx(by_hand)
    assert inf.score() == pytest.approx(by_hand)


def test_summary_per_town_and_infractions_per_km():
    recs = [
        record(0, "city", infractions=[hit(1.0)]),  # DS 60
        record(1, "city", length=100.0, progress=100.0),  # DS 100
        record(2, "suburb", length=300.0, progress=150.0, reason="timeout"),  # DS 50
    ]
    s = scoring.summarise(recs, suite_routes=4)
    assert s["towns"]["city"]["DS"] == pytest.approx(80.0) and s["towns"]["city"]["routes"] == 2
    assert s["towns"]["suburb"]["DS"] == pytest.approx(50.0)
    assert s["DS"] == pytest.approx(70.0)
    assert not s["complete"] and s["routes"] == 3
    # Driven along the routes: 200 + 100 + 150 m = 0.45 km, one vehicle collision.
    assert s["km_driven"] == pytest.approx(0.45)
    assert s["infractions_per_km"]["collision_vehicle"] == pytest.approx(1 / 0.45)
    assert [r["index"] for r in s["per_route"]] == [0, 1, 2]


def test_latency_is_the_step_weighted_mean_over_routes():
    a = record(0, latency={"model": {"n": 10, "total_s": 0.1}, "mpc": {"n": 10, "total_s": 0.02},
                           "render": {"n": 10, "total_s": 0.05}})  # fmt: skip
    b = record(1, latency={"model": {"n": 30, "total_s": 0.9}, "mpc": {"n": 30, "total_s": 0.06}})
    lat = scoring.latency([a, b])
    # model: 1.0 s over 40 steps = 25 ms; mpc 0.08 s / 40 = 2 ms; render 5 ms (10 steps).
    assert lat["mean_ms"]["model"] == pytest.approx(25.0)
    assert lat["mean_ms"]["mpc"] == pytest.approx(2.0)
    assert lat["agent_ms"] == pytest.approx(27.0)
    assert lat["fps"] == pytest.approx(1000 / 27.0)
    assert lat["fps_all"] == pytest.approx(1000 / 32.0)
    none = scoring.latency([record(0)])
    assert none == {"mean_ms": {}, "agent_ms": None, "fps": None, "fps_all": None}  # the autopilot times nothing


def test_events_that_carry_no_penalty_are_skipped_not_stopped_at():
    """Records also hold off-lane / wrong-way stretches and the end of the route; they count nothing,
    and what follows them still counts."""
    evs = [{"t": 0.5, "kind": "off_lane", "m": 3.0}, hit(1.0), {"t": 2.0, "kind": "wrong_way", "m": 1.0},
           {"t": 3.0, "kind": "red_light"}, {"t": 4.0, "kind": "deviation"}]  # fmt: skip
    counts = scoring.infraction_counts(evs)
    assert counts == {"collision_pedestrian": 0, "collision_vehicle": 1, "collision_static": 0, "red_light": 1,
                      "stop_sign": 0}  # fmt: skip


def test_a_completed_route_scores_rc_100_short_of_its_last_metres():
    s = scoring.score_route(record(length=200.0, progress=197.5, reason="completed"))
    assert (s["RC"], s["DS"]) == (100.0, 100.0)


def test_routes_and_drives_under_1_m():
    assert scoring.route_completion(0.25, 0.5, "running") == pytest.approx(50.0)
    assert scoring.lane_infraction_pct(0.25, 0.0, 0.5) == pytest.approx(50.0)


def test_infraction_score_without_a_lane_share():
    assert scoring.infraction_score({"red_light": 1}) == pytest.approx(0.70)
    assert scoring.infraction_score({}) == 1.0


def test_latency_under_1_ms_per_step():
    lat = scoring.latency([record(0, latency={"model": {"n": 10, "total_s": 0.005}})])
    assert lat["agent_ms"] == pytest.approx(0.5)
    assert lat["fps"] == pytest.approx(2000.0) and lat["fps_all"] == pytest.approx(2000.0)


def test_summary_of_one_route_gives_every_figure():
    # 200 m, 10 m off-lane + 20 m wrong-way (15 %), one red light: IS 0.70 x 0.85 = 0.595, DS 59.5.
    rec = record(0, "city", off=10.0, wrong=20.0, infractions=[{"t": 4.0, "kind": "red_light"}])
    rec["wall_s"] = 2.5
    del rec["latency"]  # a record of an agent that times nothing may leave it out
    s = scoring.summarise([rec], suite_routes=3)
    assert s["suite_routes"] == 3 and s["routes"] == 1 and not s["complete"]
    assert s["infractions"] == {"collision_pedestrian": 0, "collision_vehicle": 0, "collision_static": 0,
                                "red_light": 1, "stop_sign": 0}  # fmt: skip
    assert s["lane_pct_mean"] == pytest.approx(15.0)
    assert s["latency"] == {"mean_ms": {}, "agent_ms": None, "fps": None, "fps_all": None}
    assert s["wall_s"] == pytest.approx(2.5)
    assert s["per_route"] == [{"index": 0, "id": "r0", "town": "city", "reason": "completed",
                               "DS": pytest.approx(59.5), "RC": 100.0, "IS": pytest.approx(0.595)}]  # fmt: skip


def test_summary_wall_time_and_lane_share_over_routes():
    a = record(0, off=10.0, wrong=20.0)  # 15 %
    a["wall_s"] = 2.5
    b = record(1, wrong=10.0)  # 5 %, no wall time recorded
    s = scoring.summarise([a, b])
    assert s["wall_s"] == pytest.approx(2.5)
    assert s["lane_pct_mean"] == pytest.approx(10.0)


def test_infractions_per_km_when_nothing_was_driven():
    s = scoring.summarise([record(0, progress=0.0, reason="blocked", driven=0.0, infractions=[hit(1.0)])])
    assert s["km_driven"] == 0.0 and s["infractions"]["collision_vehicle"] == 1
    assert s["infractions_per_km"] == dict.fromkeys(scoring.COUNTED_KINDS, 0.0)
