"""The towns: ten training maps and the held-out ``city``, built on demand and cached,
and the generated towns ``proc-<seed>``.

Each hand-made town is a module-level ``build`` function (one module per town or a few
related ones) returning a :class:`~php_cli.world.town.Town`; :func:`get_town` builds a
town once per process. ``TOWN_NAMES`` is the stable order every listing uses (the
hand-made towns only); :func:`summary` gives the facts ``php towns`` prints. A name
``proc-<seed>`` (the seed a whole number >= 0, written without leading zeros) is the
town :func:`~php_cli.world.towns.procedural.generate` draws from that seed with the
default spec; :func:`procedural_town` takes another spec.
"""

from __future__ import annotations

import re
from collections.abc import Callable
from functools import lru_cache

from php_cli.world.routes import RoutePlanner
from php_cli.world.town import Town
from php_cli.world.towns import city, highways, procedural, rural, urban
from php_cli.world.towns.procedural import ProceduralSpec

BUILDERS: dict[str, Callable[[], Town]] = {
    "highway": highways.highway,
    "motorway": highways.motorway,
    "twoway_village": rural.twoway_village,
    "figure8": rural.figure8,
    "countryside": rural.countryside,
    "suburb": urban.suburb,
    "roundabout_town": urban.roundabout_town,
    "tjunctions": urban.tjunctions,
    "mixed": urban.mixed,
    "city": city.build,
    "downtown": urban.downtown,
}

TOWN_NAMES: list[str] = list(BUILDERS)
GENERATED = "proc-<seed>"  # how listings name the generated towns
_PROC_NAME = re.compile(r"proc-(0|[1-9][0-9]*)")


def procedural_seed(name: str) -> int | None:
    """The seed of a generated town's name (``"proc-7"`` -> 7); None for any other name."""
    match = _PROC_NAME.fullmatch(name) if isinstance(name, str) else None
    return int(match.group(1)) if match else None


def is_town(name: str) -> bool:
    """Whether ``name`` names a town: a hand-made one or ``proc-<seed>``."""
    return name in BUILDERS or procedural_seed(name) is not None


def unknown_town(name: str) -> str:
    """The message for a name that is no town."""
    return f"unknown town {name!r}; known towns: {', '.join(TOWN_NAMES)}, {GENERATED}"


def get_town(name: str) -> Town:
    """The town called ``name`` (built on first use, then shared; treat it as read-only)."""
    if name in BUILDERS:
        return _hand_made(name)
    seed = procedural_seed(name)
    if seed is None:
        raise KeyError(unknown_town(name))
    return procedural_town(seed)


def procedural_town(seed: int, spec: ProceduralSpec | None = None) -> Town:
    """The generated town ``proc-<seed>`` drawn with ``spec`` (the default spec: :func:`get_town`'s)."""
    spec = spec or ProceduralSpec()
    return _generated(int(seed), spec)


@lru_cache(maxsize=32)
def _hand_made(name: str) -> Town:
    return BUILDERS[name]()


@lru_cache(maxsize=8)  # a run of fresh towns (php gen-data --towns procedural) must not keep them all
def _generated(seed: int, spec: ProceduralSpec) -> Town:
    return procedural.generate(seed, spec)


def train_towns() -> list[str]:
    """Names of the training towns, in ``TOWN_NAMES`` order."""
    return [n for n in TOWN_NAMES if get_town(n).split == "train"]


def eval_towns() -> list[str]:
    """Names of the held-out evaluation towns."""
    return [n for n in TOWN_NAMES if get_town(n).split == "eval"]


def summary(town: Town) -> dict:
    """The facts ``php towns`` prints about ``town`` (lengths in km)."""
    kinds = [j.kind for j in town.junctions]
    return {
        "name": town.name,
        "split": town.split,
        "lanes": len(town.lanes),
        "lane_km": round(sum(r.length for r in town.lanes) / 1000.0, 2),
        "junctions": sum(k != "merge" for k in kinds),
        "signalised_junctions": kinds.count("signalised"),
        "roundabouts": kinds.count("roundabout"),
        "two_way_roads": town.two_way_roads,
        "max_route_km": round(RoutePlanner(town).longest_route_length() / 1000.0, 2),
        "description": town.description,
    }


__all__ = [
    "GENERATED",
    "TOWN_NAMES",
    "ProceduralSpec",
    "eval_towns",
    "get_town",
    "is_town",
    "procedural_seed",
    "procedural_town",
    "summary",
    "train_towns",
    "unknown_town",
]
