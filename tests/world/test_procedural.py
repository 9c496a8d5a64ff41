"""Generated towns: the hand-made towns' invariants over many seeds, the spec's features, the
registry, determinism, and that the held-out ``city`` never comes out.

The invariants run over ``PHP_PROC_SEEDS`` seeds (default 24, under 30 s of CPU here);
``PHP_PROC_SEEDS=200 pytest tests/world/test_procedural.py`` is the issue's 200-seed check, and
``PHP_PROC_SEEDS=100:200`` runs seeds 100..199 (to split it over processes).
"""

from __future__ import annotations

import hashlib
import math
import os
import subprocess
import sys
from dataclasses import replace

import numpy as np
import pytest
import shapely
from highway_env.road.lane import StraightLane
from scipy.sparse.csgraph import connected_components

from php_cli.world.conflicts import conflicts_of
from php_cli.world.lights import walk_state
from php_cli.world.routes import RoutePlanner
from php_cli.world.sim import Episode, EpisodeConfig
from php_cli.world.towns import TOWN_NAMES, get_town, procedural_seed, procedural_town, summary, train_towns
from php_cli.world.towns.procedural import ProceduralSpec, SpecError, generate
from php_cli.world.traffic import TrafficConfig
from tests.world import test_towns as hand_made

_SPAN = os.environ.get("PHP_PROC_SEEDS", "24").split(":")
SEEDS = list(range(int(_SPAN[0]), int(_SPAN[1])) if len(_SPAN) == 2 else range(int(_SPAN[0])))


@pytest.fixture(scope="module", params=SEEDS, ids=[f"proc-{s}" for s in SEEDS])
def town(request):
    # Module scope: pytest runs every test of one seed together, so each town is built once
    # (get_town keeps only the last few generated towns).
    return get_town(f"proc-{request.param}")


# The hand-made towns' invariants, run on generated towns (the `town` fixture above).
test_successors_exist_and_meet = hand_made.test_successors_exist_and_meet
test_lane_attributes = hand_made.test_lane_attributes
test_roads_do_not_overlap = hand_made.test_roads_do_not_overlap
test_junctions_keep_clear_of_other_roads = hand_made.test_junctions_keep_clear_of_other_roads
test_routes_of_default_length = hand_made.test_routes_of_default_length
test_signalised_junctions_phase_per_approach = hand_made.test_signalised_junctions_phase_per_approach


def test_every_lane_reaches_every_other(town):
    count, _ = connected_components(RoutePlanner(town).graph, directed=True, connection="strong")
    assert count == 1
    assert town.name.startswith("proc-") and town.split == "train"


def test_stop_lines_sit_at_the_ends_of_their_lanes(town):
    assert town.signal_heads, "every generated town has lights"
    for head in town.signal_heads:
        for lane in head.lanes:
            rec = town.lane(lane)
            assert rec.signal == head.id
            assert np.linalg.norm(rec.centre[-1] - head.position) <= head.width / 2 + 0.1
            assert abs(math.remainder(rec.lane.heading_at(rec.length) - head.heading, 2 * math.pi)) < 0.05


def test_touching_junction_lanes_are_conflict_zones(town):
    """Two connectors of a junction whose centre points come within 0.5 m of each other are a
    registered conflict, unless they fork from one lane, merge into one or follow each other."""
    cmap = conflicts_of(town)
    for j in town.junctions:
        if j.kind == "merge":
            continue
        for i, a in enumerate(j.connectors):
            for b in j.connectors[i + 1 :]:
                ra, rb = town.lane(a), town.lane(b)
                if hand_made._related(ra, rb):
                    continue
                gap = np.min(np.linalg.norm(ra.centre[:, None] - rb.centre[None], axis=-1))
                if gap < 0.5:
                    known = [c.other for c in cmap.by_lane.get(a, []) + cmap.separated.get(a, [])]
                    assert b in known, f"{town.name}: {ra.name} and {rb.name} touch but are no conflict"


def test_priority_junctions_have_a_major_road(town):
    """The connectors with way (priority 1) come from the approaches of one road, one or both ways;
    every other approach gives way (0). (A U-turn bulb is a priority junction with no approach.)"""
    for j in town.junctions:
        if j.kind != "priority" or not j.approaches:
            continue
        major = []
        for a in j.approaches:
            rec = town.lane(a)
            (prio,) = {town.lane(c).priority for c in rec.successors}
            if prio == 1:
                major.append(rec.lane.heading_at(rec.length))
            else:
                assert prio == 0
        assert major, f"{town.name}: a priority junction at {j.centre} with no major road"
        for h in major:
            turn = abs(math.remainder(h - major[0], 2 * math.pi))
            assert turn < 0.5 or turn > math.pi - 0.5, "the major approaches are one road's two ways"


def test_speed_limits_are_the_road_classes(town):
    spec = ProceduralSpec()
    classes = {spec.local_speed, spec.one_way_speed, spec.arterial_speed}
    for rec in town.lanes:
        if _straight(rec):  # curves and connectors are slower: builder.curve_speed
            assert rec.speed_limit in classes | {spec.ramp_speed}, rec.name
        assert rec.speed_limit <= max(classes) + 1e-9


def _straight(rec) -> bool:
    """A straight road lane (the builder makes curves ``PolylineLane`` s)."""
    return rec.junction_id is None and isinstance(rec.lane, StraightLane)


def test_traffic_spawns_and_walkers_cross(town):
    ep = Episode(town, 11)
    assert ep.traffic.cars, "traffic finds spawn points"
    quiet = Episode(town, 11, EpisodeConfig(traffic=TrafficConfig(density=0.0)))
    cw = next(c for c in town.crosswalks if c.group is not None)
    plan = quiet.lights._plan(cw.junction)
    slot = plan.green + plan.yellow + plan.all_red
    # The walk phase starts where the vehicle groups' slots end (lights.walk_state).
    cycle = plan.groups * slot + 16.0
    t = (plan.groups * slot - plan.offset) % cycle + 0.05
    assert walk_state(plan, t)[0]
    quiet.lights.update(t)
    quiet.walkers.rate = 20.0  # walkers per crosswalk and phase (Poisson): none with odds 2e-9
    quiet.walkers.update(quiet.lights, (cw.start + cw.end) / 2, 0.1)
    assert any(w.crosswalk is cw for w in quiet.walkers.walkers)


def test_the_held_out_city_never_comes_out(town):
    """Junction centres of a generated town and of ``city`` lie apart (symmetric Hausdorff distance
    of the two point sets over 10 m), and no generated town has city's two roundabouts."""
    city = get_town("city")
    a = np.array([j.centre for j in town.junctions])
    b = np.array([j.centre for j in city.junctions])
    d = np.linalg.norm(a[:, None] - b[None], axis=-1)
    assert max(d.min(axis=1).max(), d.min(axis=0).max()) > 10.0
    assert summary(town)["roundabouts"] <= 1 < summary(city)["roundabouts"]


# -- features -----------------------------------------------------------------------------
PLAIN = ProceduralSpec(columns=(3, 3), rows=(3, 3), block=(150.0, 150.0), jitter=0.0, missing_links=0.0,
                       signalised=1.0, crosswalks=1.0, two_by_two=0.0, one_way_pair=0.0, roundabout=0.0,
                       merge=0.0, bends=0.0, dead_ends=0.0)  # fmt: skip


def test_a_plain_three_by_three_grid():
    """A full 3x3 grid of 1+1 streets, 150 m apart, every junction signalised with crosswalks.

    The corners keep two roads each, so they are bends; the four edge middles are T-junctions
    and the centre is a crossroads. Roads: four corner roads (straight, arc, straight: 3 pieces)
    and four straight ones from the centre, 2 lanes a piece: 4 x 3 x 2 + 4 x 2 = 32 lanes.
    Connectors: the crossroads 4 approaches x 3 ways = 12, each T 3 approaches x 2 ways = 6, so
    12 + 4 x 6 = 36. A light and a crosswalk per approach: 4 + 4 x 3 = 16 of each.
    """
    town = generate(5, PLAIN)
    assert len(town.lanes) == 32 + 36
    assert sum(r.junction for r in town.lanes) == 36
    assert sorted(j.kind for j in town.junctions) == ["signalised"] * 5
    centres = sorted(tuple(np.round(j.centre, 6)) for j in town.junctions)
    assert centres == [(0.0, 150.0), (150.0, 0.0), (150.0, 150.0), (150.0, 300.0), (300.0, 150.0)]
    assert len(town.signal_heads) == 16 and len(town.crosswalks) == 16
    assert all(cw.group is not None for cw in town.crosswalks)
    assert sorted(p.groups for p in town.signal_plans.values()) == [2] * 5
    assert town.two_way_roads == 16
    assert {r.speed_limit for r in town.lanes if _straight(r)} == {11.1}


def test_a_spur_off_every_outward_side():
    """With spurs certain and no link left out, every edge node of the 3x3 grid gets one spur per
    outward side (corners two, edge middles one: 4 x 2 + 4 = 12 U-turn ends), so all nine grid
    nodes are crossroads."""
    town = generate(3, replace(PLAIN, dead_ends=1.0, signalised=0.0))
    bulbs = [j for j in town.junctions if j.kind == "priority" and not j.approaches]
    crossings = [j for j in town.junctions if j.approaches]
    assert len(bulbs) == 12 and len(crossings) == 9
    assert all(len({town.lane(a).road for a in j.approaches}) == 4 for j in crossings)
    # No share of signals asked for: one junction gets them anyway, so the town has lights and walkers.
    assert [j.kind for j in crossings].count("signalised") == 1
    assert any(cw.group is not None for cw in town.crosswalks)


def test_features_when_asked_for():
    base = ProceduralSpec()
    for seed in range(3):
        kinds = [j.kind for j in generate(seed, replace(base, roundabout=1.0)).junctions]
        assert kinds.count("roundabout") == 1
        town = generate(seed, replace(base, merge=1.0))
        assert [j.kind for j in town.junctions].count("merge") == 2  # the exit and the merge
        assert {"merge", "exit"} <= hand_made._features(town)
        # The one-way pair: roads with no road the other way (but the collector), two lanes each.
        town = generate(seed, replace(base, rows=(4, 4), one_way_pair=1.0, merge=0.0))
        roads = {r.road for r in town.lanes if r.junction_id is None}
        one_way = {(a, b) for a, b in roads if (b, a) not in roads}
        lanes = [r for r in town.lanes if r.road in one_way]
        assert lanes and all((r.left_neighbour is None) != (r.right_neighbour is None) for r in lanes)


def test_seeds_cover_the_variety():
    """Over the tested seeds there are T- and X-junctions, 1+1 and 2+2 roads, bends, roundabouts,
    one-way pairs, merges and dead ends."""
    found = set()
    for seed in SEEDS:
        town = get_town(f"proc-{seed}")
        for j in town.junctions:
            roads = {town.lane(a).road for a in j.approaches} | {town.lane(town.lane(c).successors[0]).road
                                                                 for c in j.connectors}  # fmt: skip
            arms = len({frozenset(r) for r in roads})
            found |= {f"{arms}-arm {j.kind}"} if j.approaches else {"dead end"}
        found |= hand_made._features(town)
        widths = {1 + (r.left_neighbour is not None) for r in town.lanes if not r.junction}
        found |= {f"{w} lanes" for w in widths}
        if any(not r.junction and not _straight(r) for r in town.lanes):
            found.add("bend")
    want = {"3-arm priority", "4-arm priority", "3-arm signalised", "4-arm signalised", "roundabout", "merge",
            "exit", "dead end", "1 lanes", "2 lanes", "bend"}  # fmt: skip
    assert want <= found, want - found


# -- registry, spec, determinism ------------------------------------------------------------
def test_registry():
    town = get_town("proc-7")
    assert town is get_town("proc-7") and town.name == "proc-7" and town.split == "train"
    assert procedural_seed("proc-7") == 7 and procedural_seed("proc-0") == 0
    for bad in ("proc-x", "proc-07", "proc--1", "proc-", "proc-1.5", "city-7", " proc-7"):
        assert procedural_seed(bad) is None
        with pytest.raises(KeyError, match=f"unknown town {bad!r}; known towns: highway, .*, proc-<seed>"):
            get_town(bad)
    assert "proc-7" not in TOWN_NAMES and len(TOWN_NAMES) == 11
    assert all(not n.startswith("proc-") for n in train_towns())


def test_another_spec_is_another_town_of_the_same_name():
    spec = replace(ProceduralSpec(), two_by_two=1.0)
    other = procedural_town(7, spec)
    assert other.name == "proc-7" and other is procedural_town(7, spec)
    assert other is not get_town("proc-7") and procedural_town(7) is get_town("proc-7")
    assert all(r.left_neighbour is not None or r.right_neighbour is not None for r in other.lanes if not r.junction
               and r.junction_id is None and r.road[0][0] != "C")  # fmt: skip


@pytest.mark.parametrize(
    ("change", "key"),
    [({"columns": (1, 3)}, "columns"), ({"rows": (4, 3)}, "rows"), ({"block": (50.0, 100.0)}, "block"),
     ({"jitter": -1.0}, "jitter"), ({"signalised": 1.5}, "signalised"), ({"local_speed": 0.0}, "local_speed")],
)  # fmt: skip
def test_spec_out_of_range(change, key):
    with pytest.raises(SpecError) as err:
        generate(1, replace(ProceduralSpec(), **change))
    assert err.value.key == key
    with pytest.raises(ValueError, match="a town seed is a whole number >= 0"):
        generate(-1)


def _digest(town) -> str:
    h = hashlib.sha256()
    for r in town.lanes:
        h.update(repr((r.index, r.successors, r.speed_limit, r.junction_id)).encode())
        h.update(np.ascontiguousarray(r.centre).tobytes())
    return h.hexdigest()


def test_same_seed_same_town_other_seed_other_town():
    again = generate(7)
    assert _digest(again) == _digest(get_town("proc-7"))
    assert len({_digest(get_town(f"proc-{s}")) for s in range(8)}) == 8
    code = "from php_cli.world.towns import get_town; from tests.world.test_procedural import _digest; " \
           "print(_digest(get_town('proc-7')))"  # fmt: skip
    fresh = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True)
    assert fresh.stdout.strip() == _digest(again)


def test_road_centre_lines_do_not_cross_themselves():
    town = get_town("proc-3")
    assert all(shapely.LineString(r.centre).is_simple for r in town.lanes if not r.junction)
