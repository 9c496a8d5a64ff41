"""The towns: ten training maps and the held-out ``city``, built on demand and cached.

Each town is a module-level ``build`` function (one module per town or a few related
ones) returning a :class:`~php_cli.world.town.Town`; :func:`get_town` builds a town once
per process. ``TOWN_NAMES`` is the stable order every listing uses; :func:`summary` gives
the facts ``php towns`` prints.
"""

from __future__ import annotations

from collections.abc import Callable
from functools import lru_cache

from php_cli.world.routes import RoutePlanner
from php_cli.world.town import Town
from php_cli.world.towns import city, highways, rural, urban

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


@lru_cache(maxsize=32)
def get_town(name: str) -> Town:
    """The town called ``name`` (built on first use, then shared; treat it as read-only)."""
    if name not in BUILDERS:
        raise KeyError(f"unknown town {name!r}; known towns: {', '.join(TOWN_NAMES)}")
    return BUILDERS[name]()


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


__all__ = ["TOWN_NAMES", "get_town", "train_towns", "eval_towns", "summary"]
