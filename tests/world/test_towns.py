"""Every town: builds, lanes chain up, ids are stable, roads do not overlap; feature coverage."""

from __future__ import annotations

import math

import numpy as np
import pytest
import shapely

from php_cli.world import geometry as geo
from php_cli.world.routes import RoutePlanner
from php_cli.world.towns import BUILDERS, TOWN_NAMES, eval_towns, get_town, summary, train_towns
from php_cli.world.towns.kit import bulb, rounded


@pytest.fixture(params=TOWN_NAMES)
def town(request):
    return get_town(request.param)


def _turn(rec) -> float:
    """Heading change from a lane's start to its end [deg], in [0, 180]."""
    d = rec.lane.heading_at(rec.length) - rec.lane.heading_at(0.0)
    return abs(math.degrees(math.atan2(math.sin(d), math.cos(d))))


def test_registry():
    assert len(train_towns()) >= 8
    assert eval_towns() == ["city"]
    assert set(train_towns()) | set(eval_towns()) == set(TOWN_NAMES)
    assert get_town("city") is get_town("city")
    with pytest.raises(KeyError, match="known towns: highway"):
        get_town("atlantis")


def test_rounded_pieces_are_tangent_continuous():
    corners = [(0.0, 0.0), (100.0, 0.0), (150.0, 80.0), (60.0, 120.0)]
    for closed in (False, True):
        pieces = rounded(corners, [20.0, 30.0, 10.0, 15.0], closed=closed)
        for a, b in zip(pieces, pieces[1:] + (pieces[:1] if closed else []), strict=False):
            np.testing.assert_allclose(a[-1], b[0], atol=1e-9)
            ha, hb = geo.headings(a)[-1], geo.headings(b)[0]
            assert abs(geo.wrap_to_pi(ha - hb)) < 0.03
    open_pieces = rounded(corners, 20.0)
    np.testing.assert_allclose(open_pieces[0][0], corners[0])
    np.testing.assert_allclose(open_pieces[-1][-1], corners[-1])
    with pytest.raises(AssertionError, match="radius too large"):
        rounded([(0.0, 0.0), (10.0, 0.0), (10.0, 10.0)], 50.0)


def test_bulb_turns_round():
    pts = bulb(1.75, 9.0, 12.0)
    np.testing.assert_allclose(pts[0], (0.0, -1.75))
    np.testing.assert_allclose(pts[-1], (0.0, 1.75))
    h = geo.headings(pts)
    assert abs(geo.wrap_to_pi(h[0])) < 0.1 and abs(geo.wrap_to_pi(h[-1] - np.pi)) < 0.1
    assert np.linalg.norm(np.diff(pts, axis=0), axis=1).max() < 0.6


def test_successors_exist_and_meet(town):
    for rec in town.lanes:
        assert rec.successors, f"{town.name}: lane {rec.id} {rec.name} is a dead end"
        for s in rec.successors:
            gap = np.linalg.norm(rec.centre[-1] - town.lane(s).centre[0])
            assert gap < 0.6, f"{town.name}: {rec.id}->{s} {gap:.2f} m apart"
            assert rec.id in town.lane(s).predecessors


def test_ids_stable_and_deterministic(town):
    assert [r.id for r in town.lanes] == list(range(len(town.lanes)))
    again = BUILDERS[town.name]()
    assert len(again.lanes) == len(town.lanes)
    for a, b in zip(town.lanes, again.lanes, strict=True):
        assert a.index == b.index and a.successors == b.successors
        np.testing.assert_array_equal(a.centre, b.centre)
    assert town.network.by_index[town.lanes[-1].index] == len(town.lanes) - 1


def test_lane_attributes(town):
    assert len(town.lanes) <= 1500
    for rec in town.lanes:
        assert 3.0 <= rec.speed_limit <= 30.0
        assert rec.junction == (rec.junction_id is not None and town.junctions[rec.junction_id].kind != "merge")
        assert rec.roundabout == (rec.junction_id is not None and town.junctions[rec.junction_id].kind == "roundabout")
        if rec.roundabout:
            assert _turn(rec) < 90.0, "ring pieces and roundabout connectors turn under 90 degrees"
    for j in town.junctions:
        for c in j.connectors:
            assert town.lane(c).junction_id == j.id


def _polygons(recs):
    return [shapely.make_valid(shapely.Polygon(np.concatenate([r.left, r.right[::-1]]))) for r in recs]


def _related(a, b) -> bool:
    """Lanes that meet on purpose: one follows the other, or they fork from / merge into one lane."""
    return (
        b.id in a.successors
        or a.id in b.successors
        or bool(set(a.successors) & set(b.successors))
        or bool(set(a.predecessors) & set(b.predecessors))
    )


def test_roads_do_not_overlap(town):
    """Lanes outside junctions (no junction id) of different roads at most touch."""
    recs = [r for r in town.lanes if r.junction_id is None]
    polys = _polygons(recs)
    for i, k in zip(*shapely.STRtree(polys).query(polys, predicate="intersects"), strict=True):
        a, b = recs[i], recs[k]
        if i >= k or a.road == b.road or _related(a, b):
            continue
        area = polys[i].intersection(polys[k]).area
        assert area < 0.5, f"{town.name}: lanes {a.name} and {b.name} overlap by {area:.2f} m^2"


def test_junctions_keep_clear_of_other_roads(town):
    """Junction lanes overlap no road lane except the ones they join."""
    roads = [r for r in town.lanes if r.junction_id is None]
    inner = [r for r in town.lanes if r.junction_id is not None]
    if not inner:
        return
    road_polys, inner_polys = _polygons(roads), _polygons(inner)
    for i, k in zip(*shapely.STRtree(road_polys).query(inner_polys, predicate="intersects"), strict=True):
        a, b = inner[i], roads[k]
        if _related(a, b):
            continue
        area = inner_polys[i].intersection(road_polys[k]).area
        assert area < 0.5, f"{town.name}: junction lane {a.name} overlaps {b.name} by {area:.2f} m^2"


def test_routes_of_default_length(town):
    planner = RoutePlanner(town)
    rng = np.random.default_rng(0)
    lo, hi = town.route_length
    for _ in range(3):
        route = planner.sample(rng)
        assert lo <= route.length <= hi + town.lane(route.lanes[-1]).length


def test_signalised_junctions_phase_per_approach(town):
    """Opposite approaches share a phase; crossing movements green together are known conflicts."""
    from php_cli.world.conflicts import conflicts_of

    cmap = conflicts_of(town)
    for j in town.junctions:
        if j.kind != "signalised":
            continue
        heads = [h for h in town.signal_heads if h.junction == j.id]
        groups = sorted({h.group for h in heads})
        assert groups == list(range(town.signal_plans[j.id].groups))
        for g in groups:
            same = [h for h in heads if h.group == g]
            assert len(same) <= 2
            if len(same) == 2:
                dh = abs((same[0].heading - same[1].heading + np.pi) % (2 * np.pi) - np.pi)
                assert dh > np.radians(150), "a shared phase is for opposite approaches"
        # Connectors that cross while both green must be registered conflicts (left turns yield).
        for a in j.connectors:
            for b in j.connectors:
                ra, rb = town.lane(a), town.lane(b)
                if a >= b or set(ra.predecessors) & set(rb.predecessors) or set(ra.successors) & set(rb.successors):
                    continue
                ga = town.signal_heads[town.lane(ra.predecessors[0]).signal].group
                gb = town.signal_heads[town.lane(rb.predecessors[0]).signal].group
                if ga == gb and shapely.LineString(ra.centre).intersects(shapely.LineString(rb.centre)):
                    assert any(c.other == b for c in cmap.by_lane[a])
        governed = {lane for h in heads for lane in h.lanes}
        starts = {town.lane(c).predecessors[0] for c in j.connectors}
        assert starts == governed, "every approach lane has a light"


def test_eval_town():
    city = get_town("city")
    s = summary(city)
    assert city.split == "eval"
    assert s["signalised_junctions"] >= 9 and s["roundabouts"] >= 1
    assert s["max_route_km"] >= 1.5
    assert city.route_length == (300.0, 900.0)
    assert max(r.speed_limit for r in city.lanes) <= 50.0 / 3.6 + 0.05  # an urban 50 km/h
    two_lane = [r for r in city.lanes if not r.junction and r.left_neighbour is not None]
    assert two_lane, "city roads have two lanes per direction"
    for j in city.junctions:
        if j.kind == "signalised":
            walks = [c for c in city.crosswalks if c.junction == j.id]
            heads = [h for h in city.signal_heads if h.junction == j.id]
            assert len(walks) == 4
            for cw in walks:
                assert cw.group in {h.group for h in heads}
                # Each crossing spans the approach lanes of one arm of its signal group.
                assert any(h.group == cw.group and set(h.lanes) <= set(cw.lanes) for h in heads)
                assert np.linalg.norm(cw.end - cw.start) == pytest.approx(4 * 3.5)


def test_a_training_town_has_crosswalks():
    assert any(get_town(n).crosswalks for n in train_towns())


def _features(town) -> set[str]:
    found = set()
    if town.two_way_roads:
        found.add("two-way")
    for j in town.junctions:
        lanes = [town.lane(c) for c in j.connectors]
        if j.kind == "merge":
            for rec in lanes:
                if any(len(town.lane(s).predecessors) > 1 for s in rec.successors) and rec.priority == 0:
                    found.add("merge")
                if any(len(town.lane(p).successors) > 1 for p in rec.predecessors):
                    found.add("exit")
        elif j.kind == "priority" and {r.priority for r in lanes} >= {0, 1}:
            found.add("priority")
        elif j.kind == "signalised" and j.id in town.signal_plans:
            found.add("signalised")
        elif j.kind == "roundabout" and any(r.priority == 2 for r in lanes):
            found.add("roundabout")
        if any(r.junction and _turn(r) > 150 for r in lanes):
            found.add("u-turn")
    if any(
        not r.junction and r.speed_limit < 24.0 and r.left_neighbour is not None and r.priority == 1 for r in town.lanes
    ):
        found.add("curved-highway")
    return found


def test_coverage():
    found = set().union(*(_features(get_town(n)) for n in train_towns()))
    want = {"merge", "exit", "two-way", "priority", "signalised", "roundabout", "u-turn", "curved-highway"}
    assert want <= found, want - found
