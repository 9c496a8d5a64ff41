"""Closed loop: one route's record, each early end, infraction places and actors, latency, resume."""

from __future__ import annotations

import json

import numpy as np
import pytest

from php_cli.evaluate import closed_loop as cl
from php_cli.evaluate.scoring import score_route
from php_cli.evaluate.suites import load_suite
from php_cli.world import infractions
from php_cli.world.sim import Episode
from php_cli.world.towns import get_town
from php_cli.world.traffic import TrafficConfig
from tests.evaluate.suite_helpers import write_tiny_suite

QUIET = cl.EvalConfig(traffic=TrafficConfig(density=0.0), pedestrians=False)  # no traffic: cheap steps
SHORT = cl.EvalConfig(timeout_per_m=0.001)  # the timeout ends a route after about 5 s (50 steps)
AUTOPILOT = cl.AgentSpec("autopilot")
FAST = cl.EvalConfig(timeout_per_m=0.001, traffic=QUIET.traffic, pedestrians=False)


@pytest.fixture(scope="module")
def tiny(tmp_path_factory):
    return load_suite(str(write_tiny_suite(tmp_path_factory.mktemp("suite") / "tiny.json")))


class Fixed:
    """Always the same action; times a fake model stage at 10 ms per step."""

    def __init__(self, steering: float = 0.0, acceleration: float = 0.0) -> None:
        self.action = {"steering": steering, "acceleration": acceleration}
        self.timings: dict[str, list[float]] = {"model": []}
        self.last: dict = {}

    def reset(self, episode, weather=None) -> None:
        self.timings = {"model": []}

    def act(self, episode):
        self.timings["model"].append(0.010)
        return dict(self.action)


def test_a_record_holds_outcome_route_and_scores(tiny):
    rec = cl.run_route(tiny.routes[0], AUTOPILOT.make(), QUIET, max_steps=20)
    entry = tiny.routes[0]
    assert rec["outcome"]["reason"] == "running" and rec["outcome"]["steps"] == 20
    assert rec["outcome"]["seconds"] == pytest.approx(2.0)
    assert rec["route"] == {"lanes": list(entry.lanes), "start_s": entry.start_s, "end_s": entry.end_s}
    assert rec["length_m"] == pytest.approx(entry.length_m, abs=0.1)
    assert 0.0 < rec["outcome"]["progress_m"] < 30.0  # from standstill, 2 s cannot cover more
    assert rec["scores"]["RC"] == pytest.approx(100 * rec["outcome"]["progress_m"] / rec["length_m"])
    assert {k: v for k, v in score_route(rec).items() if k in rec["scores"]} == rec["scores"]
    assert rec["latency"] == {}  # the expert times nothing
    json.dumps(rec)  # a record is plain JSON


def test_timeout_ends_the_route_at_0_8_s_per_m_plus_5_s(tiny):
    entry = tiny.routes[0]
    rec = cl.run_route(entry, AUTOPILOT.make(), cl.EvalConfig(timeout_per_m=0.01, traffic=QUIET.traffic,
                                                          pedestrians=False))  # fmt: skip
    timeout = 0.01 * entry.length_m + 5.0
    assert rec["outcome"]["reason"] == "timeout"
    assert rec["outcome"]["seconds"] == pytest.approx(timeout, abs=0.11)
    last = rec["infractions"][-1]
    assert last["kind"] == "timeout" and len(last["xy"]) == 2
    assert rec["scores"]["IS"] == 1.0 and rec["scores"]["RC"] < 100.0


def test_blocked_ends_the_route(tiny, monkeypatch):
    monkeypatch.setattr(infractions, "BLOCKED_TIME", 1.0)  # 90 s in the rules; 1 s keeps the test short
    rec = cl.run_route(tiny.routes[0], Fixed(acceleration=-3.0), QUIET)
    assert rec["outcome"]["reason"] == "blocked"
    assert rec["outcome"]["seconds"] == pytest.approx(1.1, abs=0.11)  # standing from the first step
    assert rec["infractions"][-1]["kind"] == "blocked"
    assert rec["scores"]["RC"] == pytest.approx(0.0, abs=1.0)


def test_deviation_ends_the_route_and_lane_stretches_add_up(tiny, monkeypatch):
    monkeypatch.setattr(infractions, "DEVIATION", 4.0)  # 30 m in the rules
    rec = cl.run_route(tiny.routes[0], Fixed(steering=0.35, acceleration=3.0), QUIET)
    assert rec["outcome"]["reason"] == "deviation"
    assert rec["infractions"][-1]["kind"] == "deviation"
    stretches = [e for e in rec["infractions"] if e["kind"] in ("off_lane", "wrong_way")]
    for kind in ("off_lane", "wrong_way"):
        assert sum(e["m"] for e in stretches if e["kind"] == kind) == pytest.approx(rec[f"{kind}_m"], abs=0.05)
    assert all(e["t_end"] >= e["t"] for e in stretches)


def test_latency_per_stage_comes_from_the_agent_timings(tiny):
    rec = cl.run_route(tiny.routes[0], Fixed(acceleration=1.0), QUIET, max_steps=15)
    assert rec["latency"]["model"]["n"] == 15
    assert rec["latency"]["model"]["mean_ms"] == pytest.approx(10.0)
    assert rec["latency"]["model"]["total_s"] == pytest.approx(0.15)


def test_a_collision_is_logged_with_place_and_actor_and_counted_once(tiny):
    entry = tiny.routes[0]
    ep = Episode(get_town(entry.town), entry.seed, SHORT.episode_config(), route=entry.build_route())
    assert ep.traffic.cars, "the route's start should have traffic"
    log = cl.InfractionLog(ep)
    car = ep.traffic.cars[0]
    for _ in range(3):  # the car sits on the ego for three steps: one collision
        car.position = ep.ego.position.copy()
        car.heading = ep.ego.heading
        log.update(ep.step(None)["lane"])
    hits = [e for e in log.finish() if e["kind"] == "collision_vehicle"]
    assert len(hits) == 1
    assert hits[0]["actor"] == "vehicle-0"
    assert np.allclose(hits[0]["xy"], ep.ego.position, atol=3.0)


class Dies:
    """Lets the expert drive, then raises (a process killed mid-route) on step ``at`` of the route with seed ``seed``."""

    def __init__(self, seed: int, at: int) -> None:
        self.seed, self.at, self.steps = seed, at, 0
        self.timings: dict = {}
        self.last: dict = {}

    def reset(self, episode, weather=None) -> None:
        self.steps = 0

    def act(self, episode):
        self.steps += 1
        if episode.seed == self.seed and self.steps == self.at:
            raise KeyboardInterrupt
        return None


def _without_timing(recs: dict) -> dict:
    return {i: {k: v for k, v in r.items() if k not in ("wall_s", "latency")} for i, r in recs.items()}


def test_an_interrupted_run_resumes_to_the_same_records(tiny, tmp_path):
    spec = cl.AgentSpec("autopilot")
    whole = cl.evaluate(tiny, [0, 1], tmp_path / "whole", spec=spec, config=FAST, progress=False)
    out = tmp_path / "cut"
    with pytest.raises(KeyboardInterrupt):
        cl.evaluate(tiny, [0, 1], out, spec=spec, config=FAST, agent=Dies(tiny.routes[1].seed, 20), progress=False)
    assert sorted(p.name for p in (out / "routes").iterdir()) == ["000.json"]  # route 1 left nothing
    (out / "routes" / ".001.json.x.tmp").write_text("{half")  # what a kill during the rename would leave
    again = cl.evaluate(tiny, [0, 1], out, spec=spec, config=FAST, progress=False)
    assert _without_timing(again) == _without_timing(whole)
    assert not list((out / "routes").glob(".*"))


def test_parse_slice():
    assert cl.parse_slice("2:5", 10) == [2, 3, 4]
    assert cl.parse_slice(":2", 10) == [0, 1]
    assert cl.parse_slice("8:", 10) == [8, 9]
    for bad in ("5:3", "a:b", "3", "20:30"):
        with pytest.raises(ValueError, match="--routes"):
            cl.parse_slice(bad, 10)
