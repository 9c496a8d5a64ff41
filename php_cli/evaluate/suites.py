"""Route suites: versioned JSON files of explicit routes, their schema, generation and checks.

A suite is a list of route runs. Each run names its town, the episode seed (traffic,
lights, walkers), the weather the cameras render and the route itself as explicit lane
ids with start and end offsets, so a suite does not change when the route sampler does.
``length_m`` is stored too: :func:`load_suite` rebuilds every route and refuses a file
whose lengths no longer match (the town's geometry changed since the suite was made).

The package ships three suites, made by :func:`generate_suite` (deterministic; rerun
``python -m php_cli.evaluate.suites`` after a town changes, and bump ``SUITE_VERSIONS``):

- ``short``: 32 routes of 70-300 m through junctions of the held-out ``city``;
- ``long``: 10 routes of 1-2 km in ``city``;
- ``routes42``: 42 routes over the nine training towns of v1 (``ROUTES42_TOWNS``), each under 3 weathers, stored
  as 126 route runs (the suite's DS is the mean over the 126);
- ``town01``: 32 routes of 70-300 m through junctions of one training town, ``suburb`` (``TOWN01_TOWN``), under
  seeds gen-data never simulates and every weather in turn: the paper's Carla Town01 column of Table IV, a town
  the network has seen, in traffic it has not.

Seeds are ``SEED_BASE[name] + k`` (10**9 and up). ``php gen-data`` simulates episode i
with seed ``base * 100003 + i`` (base 0 by default: seeds 0, 1, ...), so none of these
is ever simulated by gen-data unless a user picks a base seed of 9,999 or more.

The JSON Schema is :data:`SUITE_SCHEMA`; ``schemas/route_suite.schema.json`` is written
from it by the same command.
"""

from __future__ import annotations

import argparse
import json
import zlib
from dataclasses import dataclass
from functools import lru_cache
from importlib import resources
from pathlib import Path
from typing import Any

import jsonschema
import numpy as np

from php_cli.sensors.weather import WEATHERS
from php_cli.world.routes import Route, RoutePlanner
from php_cli.world.towns import eval_towns, get_town, is_town, unknown_town

FORMAT = "php-route-suite"
FORMAT_VERSION = 1  # of the file layout (SUITE_SCHEMA); a suite's own version is its "version"
SUITE_NAMES = ("short", "long", "routes42", "town01")
SUITE_VERSIONS = {"short": 1, "long": 1, "routes42": 1, "town01": 1}
SEED_BASE = {"short": 1_000_000_000, "long": 1_000_001_000, "routes42": 1_000_002_000, "town01": 1_000_003_000}
LENGTH_TOLERANCE = 1.0  # rebuilt route length may differ from length_m by this much [m]

_NUMBER = {"type": "number"}
SUITE_SCHEMA: dict[str, Any] = {
    "$schema": "https://json-schema.org/draft/2020-12/schema",
    "$id": "https://php-cli/schemas/route_suite.schema.json",
    "title": "php route suite",
    "description": "Route runs for closed-loop evaluation (php eval --suite FILE).",
    "type": "object",
    "required": ["format", "format_version", "name", "version", "routes"],
    "additionalProperties": False,
    "properties": {
        "format": {"const": FORMAT},
        "format_version": {"const": FORMAT_VERSION},
        "name": {"type": "string", "minLength": 1},
        "version": {"type": "integer", "minimum": 1},
        "description": {"type": "string"},
        "generator": {"type": "object", "description": "how the routes were made (free form)"},
        "routes": {
            "type": "array",
            "minItems": 1,
            "items": {
                "type": "object",
                "required": ["id", "town", "seed", "weather", "lanes", "start_s", "end_s", "length_m"],
                "additionalProperties": False,
                "properties": {
                    "id": {"type": "string", "minLength": 1},
                    "town": {"type": "string"},
                    "seed": {"type": "integer", "minimum": 0},
                    "weather": {"type": "string"},
                    "lanes": {"type": "array", "minItems": 1, "items": {"type": "integer", "minimum": 0}},
                    "start_s": {**_NUMBER, "minimum": 0, "description": "start on lanes[0] [m]"},
                    "end_s": {**_NUMBER, "minimum": 0, "description": "destination on lanes[-1] [m]"},
                    "length_m": {**_NUMBER, "exclusiveMinimum": 0, "description": "dense route length [m]"},
                },
            },
        },
    },
}


class SuiteError(ValueError):
    """A suite name or file is unknown or invalid; ``str`` is ``"<file>: <problem>"``."""


@dataclass(frozen=True)
class RouteEntry:
    """One route run of a suite (``index`` is its position in the suite)."""

    index: int
    id: str
    town: str
    seed: int
    weather: str
    lanes: tuple[int, ...]
    start_s: float  # [m]
    end_s: float  # [m]
    length_m: float  # [m]

    def build_route(self) -> Route:
        """The dense :class:`Route` of this entry in its town."""
        return planner(self.town).build(list(self.lanes), self.start_s, self.end_s)

    def to_dict(self) -> dict[str, Any]:
        return {"id": self.id, "town": self.town, "seed": self.seed, "weather": self.weather,
                "lanes": list(self.lanes), "start_s": self.start_s, "end_s": self.end_s,
                "length_m": self.length_m}  # fmt: skip


@lru_cache(maxsize=32)
def planner(town: str) -> RoutePlanner:
    """The route planner of town ``town`` (built once per process)."""
    return RoutePlanner(get_town(town))


@dataclass(frozen=True)
class Suite:
    name: str
    version: int
    description: str
    routes: tuple[RouteEntry, ...]
    source: str  # the package suite's name or the file's path
    digest: str  # crc32 of the routes, to tell two suites of one name apart

    def identity(self) -> dict[str, Any]:
        """What a run records of its suite (and what resume and merge compare)."""
        return {"name": self.name, "version": self.version, "source": self.source, "digest": self.digest,
                "routes": len(self.routes)}  # fmt: skip


def builtin_path(name: str) -> Path:
    return Path(str(resources.files("php_cli.evaluate") / "suites" / f"{name}.json"))


def load_suite(name_or_path: str) -> Suite:
    """The package suite ``name_or_path`` or the suite file at that path, checked.

    :raises SuiteError: unknown name, unreadable file, schema failure, a town, lane or
        weather that does not exist, lanes that do not connect, or a length mismatch
    """
    if name_or_path in SUITE_NAMES:
        path, source = builtin_path(name_or_path), name_or_path
    else:
        path, source = Path(name_or_path), str(name_or_path)
        if not path.is_file():
            raise SuiteError(f"{name_or_path}: no such suite file (and not a suite name: {', '.join(SUITE_NAMES)})")
    try:
        data = json.loads(path.read_text())
    except (OSError, UnicodeDecodeError, json.JSONDecodeError) as e:
        raise SuiteError(f"{source}: not a readable JSON file ({e})") from None
    return parse_suite(data, source)


def parse_suite(data: Any, source: str) -> Suite:
    """Check ``data`` (a suite file's JSON) against the schema and the towns; the Suite."""
    error = jsonschema.exceptions.best_match(jsonschema.Draft202012Validator(SUITE_SCHEMA).iter_errors(data))
    if error is not None:
        where = "/".join(str(p) for p in error.absolute_path) or "(top level)"
        raise SuiteError(f"{source}: {where}: {error.message}")
    entries = []
    for i, r in enumerate(data["routes"]):
        entry = RouteEntry(index=i, id=r["id"], town=r["town"], seed=r["seed"], weather=r["weather"],
                           lanes=tuple(r["lanes"]), start_s=float(r["start_s"]), end_s=float(r["end_s"]),
                           length_m=float(r["length_m"]))  # fmt: skip
        problem = check_entry(entry)
        if problem:
            raise SuiteError(f"{source}: routes/{i} ({entry.id}): {problem}")
        entries.append(entry)
    ids = [e.id for e in entries]
    if len(set(ids)) != len(ids):
        dup = next(x for x in ids if ids.count(x) > 1)
        raise SuiteError(f"{source}: route id {dup!r} appears more than once")
    digest = f"{zlib.crc32(json.dumps(data['routes'], sort_keys=True).encode()):08x}"
    return Suite(data["name"], data["version"], data.get("description", ""), tuple(entries), source, digest)


def check_entry(e: RouteEntry) -> str:
    """The first problem of ``e`` against its town ("" if none)."""
    if not is_town(e.town):
        return unknown_town(e.town)
    if e.weather not in WEATHERS:
        return f"unknown weather {e.weather!r}; known weathers: {', '.join(WEATHERS)}"
    town = get_town(e.town)
    missing = [lid for lid in e.lanes if lid >= len(town.lanes)]
    if missing:
        return f"lane {missing[0]} does not exist in town {e.town} ({len(town.lanes)} lanes)"
    for a, b in zip(e.lanes[:-1], e.lanes[1:], strict=True):
        rec = town.lane(a)
        if b not in rec.successors and b not in (rec.left_neighbour, rec.right_neighbour):
            return f"lane {b} neither follows nor neighbours lane {a} in town {e.town}"
    for name, lid, s in (("start_s", e.lanes[0], e.start_s), ("end_s", e.lanes[-1], e.end_s)):
        if s > town.lane(lid).length + 1e-6:
            return f"{name} {s} m is beyond the end of lane {lid} ({town.lane(lid).length:.1f} m)"
    if len(e.lanes) == 1 and e.end_s <= e.start_s:
        return "end_s must lie after start_s on a one-lane route"
    length = e.build_route().length
    if abs(length - e.length_m) > LENGTH_TOLERANCE:
        return (f"route is {length:.1f} m in town {e.town}, the file says {e.length_m:.1f} m "
                "(the town changed since the suite was made)")  # fmt: skip
    return ""


# -- generation -------------------------------------------------------------------


@dataclass(frozen=True)
class SuiteSpec:
    """How :func:`generate_suite` makes one suite."""

    name: str
    towns: tuple[str, ...]  # route k drives towns[k % len(towns)]
    routes: int
    length: tuple[float, float] | None  # [m]; None: each town's default range
    weathers_per_route: int
    junction: bool  # every route passes at least one junction lane
    description: str


# The training towns routes42 v1 was made over: a town added later joins a new version of the
# suite, never silently changes the published one.
ROUTES42_TOWNS = ("highway", "motorway", "twoway_village", "figure8", "countryside", "suburb",
                  "roundabout_town", "tjunctions", "mixed")  # fmt: skip


# Table IV's Carla Town01 is a training town with signalised junctions; of ours, suburb is the one built
# around signalised junctions (four of its four).
TOWN01_TOWN = "suburb"


def suite_specs() -> dict[str, SuiteSpec]:
    city = tuple(eval_towns())
    return {
        "short": SuiteSpec("short", city, 32, (70.0, 300.0), 1, True,
                           "32 routes of 70-300 m through junctions of the held-out town (Town05 Short)"),
        "long": SuiteSpec("long", city, 10, (1000.0, 2000.0), 1, True,
                          "10 routes of 1-2 km in the held-out town (Town05 Long)"),
        "routes42": SuiteSpec("routes42", ROUTES42_TOWNS, 42, None, 3, False,
                              "42 routes over the training towns, each under 3 weathers: 126 route runs "
                              "(CARLA 42 Routes)"),
        "town01": SuiteSpec("town01", (TOWN01_TOWN,), 32, (70.0, 300.0), 1, True,
                            f"32 routes of 70-300 m through junctions of the training town {TOWN01_TOWN}, unseen "
                            "seeds (Carla Town01 of Table IV)"),
    }  # fmt: skip


def _sample(plan: RoutePlanner, spec: SuiteSpec, town_name: str, seed: int) -> Route:
    """A route within the spec's length range (and through a junction if asked), from ``seed``."""
    town = get_town(town_name)
    lo, hi = spec.length or town.route_length
    rng = np.random.default_rng([seed, zlib.crc32(town_name.encode()), 0x5017E])
    for _ in range(500):
        route = plan.sample(rng, (lo, hi), tries=50)
        if not lo <= route.length <= hi:
            continue
        if spec.junction and not any(town.lane(lid).junction for lid in route.lanes):
            continue
        return route
    raise RuntimeError(f"{spec.name}: no {lo:.0f}-{hi:.0f} m route in {town_name} from seed {seed}")


def generate_suite(name: str) -> dict[str, Any]:
    """The JSON of package suite ``name``, made afresh (the same output on every call)."""
    spec = suite_specs()[name]
    weathers = list(WEATHERS)
    routes = []
    for k in range(spec.routes):
        town = spec.towns[k % len(spec.towns)]
        seed = SEED_BASE[name] + k
        route = _sample(planner(town), spec, town, seed)
        start_s, end_s = round(route.start_s, 2), round(route.end_s, 2)
        length = planner(town).build(route.lanes, start_s, end_s).length
        for j in range(spec.weathers_per_route):
            weather = weathers[(spec.weathers_per_route * k + j) % len(weathers)]
            suffix = f"-{weather}" if spec.weathers_per_route > 1 else ""
            routes.append({"id": f"{name}-{k:03d}{suffix}", "town": town, "seed": seed, "weather": weather,
                           "lanes": [int(v) for v in route.lanes], "start_s": start_s, "end_s": end_s,
                           "length_m": round(length, 1)})  # fmt: skip
    return {
        "format": FORMAT,
        "format_version": FORMAT_VERSION,
        "name": name,
        "version": SUITE_VERSIONS[name],
        "description": spec.description,
        "generator": {"function": "php_cli.evaluate.suites.generate_suite", "seed_base": SEED_BASE[name],
                      "towns": list(spec.towns), "routes": spec.routes,
                      "length_m": list(spec.length) if spec.length else "town default",
                      "weathers_per_route": spec.weathers_per_route, "through_junction": spec.junction},
        "routes": routes,
    }  # fmt: skip


def dumps(obj: dict[str, Any]) -> str:
    """Suite JSON with one route per line (diffs stay readable)."""
    head = {k: v for k, v in obj.items() if k != "routes"}
    text = json.dumps(head, indent=2)[:-2]
    lines = ",\n".join("    " + json.dumps(r) for r in obj["routes"])
    return f'{text},\n  "routes": [\n{lines}\n  ]\n}}\n'


def main(argv: list[str] | None = None) -> None:
    """Regenerate the package suites and the schema file."""
    parser = argparse.ArgumentParser(description=main.__doc__)
    parser.add_argument("--names", default=",".join(SUITE_NAMES))
    parser.add_argument("--schema", default="schemas/route_suite.schema.json")
    args = parser.parse_args(argv)
    for name in args.names.split(","):
        builtin_path(name).write_text(dumps(generate_suite(name)))
        print(f"wrote {builtin_path(name)}")
    Path(args.schema).write_text(json.dumps(SUITE_SCHEMA, indent=2) + "\n")
    print(f"wrote {args.schema}")


if __name__ == "__main__":
    main()
