"""Route suites: the shipped files, their generator, the schema and the checks of a user's file."""

from __future__ import annotations

import copy
import json
from pathlib import Path

import jsonschema
import pytest

from php_cli.evaluate import suites
from php_cli.evaluate.suites import SuiteError, load_suite
from php_cli.world.towns import get_town, train_towns

ROOT = Path(__file__).resolve().parents[2]


@pytest.fixture(scope="module")
def loaded():
    return {name: load_suite(name) for name in suites.SUITE_NAMES}


@pytest.fixture(scope="module")
def short(loaded):
    return loaded["short"]


def test_short_is_32_routes_of_70_to_300_m_through_city_junctions(short):
    assert len(short.routes) == 32 and short.name == "short"
    city = get_town("city")
    assert city.split == "eval"
    for r in short.routes:
        assert r.town == "city"
        assert 70.0 <= r.length_m <= 300.0
        assert any(city.lane(lid).junction for lid in r.lanes)


def test_long_is_10_routes_of_1_to_2_km(loaded):
    s = loaded["long"]
    assert len(s.routes) == 10
    assert all(r.town == "city" and 1000.0 <= r.length_m <= 2000.0 for r in s.routes)


def test_routes42_is_42_training_routes_under_3_weathers_each(loaded):
    s = loaded["routes42"]
    assert len(s.routes) == 126
    routes: dict[tuple, set] = {}
    for r in s.routes:
        routes.setdefault((r.town, r.seed, r.lanes, r.start_s, r.end_s), set()).add(r.weather)
    assert len(routes) == 42
    assert all(len(w) == 3 for w in routes.values())
    # v1's nine training towns, all of them (downtown came later)
    nine = {"highway", "motorway", "twoway_village", "figure8", "countryside", "suburb", "roundabout_town",
            "tjunctions", "mixed"}  # fmt: skip
    assert {key[0] for key in routes} == nine and nine < set(train_towns())


def test_seeds_are_outside_what_gen_data_uses_by_default(loaded):
    # gen-data simulates seed * 100003 + i: with the default base 0, seeds 0 .. episodes - 1.
    seeds = [r.seed for s in loaded.values() for r in s.routes]
    assert min(seeds) >= 10**9
    assert len({(r.town, r.seed) for name in ("short", "long") for r in loaded[name].routes}) == 42


@pytest.mark.parametrize("name", ["long", "routes42", "town01"])
def test_the_generator_makes_the_shipped_files(name):
    assert suites.generate_suite(name) == json.loads(suites.builtin_path(name).read_text())


def test_schema_file_is_the_schema_in_the_code():
    assert json.loads((ROOT / "schemas" / "route_suite.schema.json").read_text()) == suites.SUITE_SCHEMA


def test_shipped_suites_pass_the_schema_file():
    schema = json.loads((ROOT / "schemas" / "route_suite.schema.json").read_text())
    for name in suites.SUITE_NAMES:
        jsonschema.validate(json.loads(suites.builtin_path(name).read_text()), schema)


def test_a_user_suite_file_loads_and_rebuilds_the_same_route(tmp_path, short):
    data = json.loads(suites.builtin_path("short").read_text())
    data["name"], data["routes"] = "mine", data["routes"][3:5]
    path = tmp_path / "mine.json"
    path.write_text(json.dumps(data))
    mine = load_suite(str(path))
    assert [r.id for r in mine.routes] == [short.routes[3].id, short.routes[4].id]
    assert [r.index for r in mine.routes] == [0, 1]
    assert mine.routes[0].build_route().length == pytest.approx(short.routes[3].length_m, abs=0.1)
    assert mine.digest != short.digest


def _bad(tmp_path, edit) -> str:
    data = json.loads(suites.builtin_path("short").read_text())
    data["routes"] = copy.deepcopy(data["routes"][:2])
    edit(data)
    path = tmp_path / "bad.json"
    path.write_text(json.dumps(data))
    with pytest.raises(SuiteError) as e:
        load_suite(str(path))
    msg = str(e.value)
    assert msg.startswith(str(path)) and "\n" not in msg
    return msg


def test_bad_suite_files_name_the_file_and_the_problem(tmp_path):
    assert "lanes" in _bad(tmp_path, lambda d: d["routes"][1].pop("lanes"))
    assert "routes/0/seed" in _bad(tmp_path, lambda d: d["routes"][0].update(seed=-3))
    assert "format_version" in _bad(tmp_path, lambda d: d.update(format_version=99))
    assert "unknown town 'atlantis'" in _bad(tmp_path, lambda d: d["routes"][0].update(town="atlantis"))
    assert "lane 99999 does not exist" in _bad(tmp_path, lambda d: d["routes"][1]["lanes"].append(99999))
    assert "neither follows nor neighbours" in _bad(tmp_path, lambda d: d["routes"][0]["lanes"].reverse())
    assert "town changed" in _bad(tmp_path, lambda d: d["routes"][0].update(length_m=d["routes"][0]["length_m"] + 9))
    assert "unknown weather" in _bad(tmp_path, lambda d: d["routes"][0].update(weather="Monsoon"))
    assert "appears more than once" in _bad(tmp_path, lambda d: d["routes"][1].update(id=d["routes"][0]["id"]))


def test_unknown_names_and_unreadable_files(tmp_path):
    with pytest.raises(SuiteError, match="no such suite file"):
        load_suite("medium")
    junk = tmp_path / "junk.json"
    junk.write_text("{not json")
    with pytest.raises(SuiteError, match="not a readable JSON file"):
        load_suite(str(junk))


def test_town01_is_32_routes_through_junctions_of_one_training_town(loaded):
    # Table IV's Carla Town01 column: a town the network was trained on, in traffic it has not seen.
    s = loaded["town01"]
    assert len(s.routes) == 32
    assert {r.town for r in s.routes} == {"suburb"} and get_town("suburb").split == "train"
    suburb = get_town("suburb")
    for r in s.routes:
        assert 70.0 <= r.length_m <= 300.0
        assert any(suburb.lane(lid).junction for lid in r.lanes)
    assert len({r.seed for r in s.routes}) == 32 and min(r.seed for r in s.routes) >= 10**9
    assert len({r.weather for r in s.routes}) == 13  # every weather in turn, 32 > 13
