"""CARLA leaderboard 1.0 scores, computed from per-route records only (pure functions).

Driving (:mod:`~php_cli.evaluate.closed_loop`) writes one record per route with its
outcome and every infraction; everything here reads those records and nothing else,
so a resumed run or merged slices score exactly like one uninterrupted run. The rules
(the leaderboard's; ``docs/evaluation.md``, Scoring):

- **RC** [%]: the share of the dense route's length driven (progress is monotone
  along the route polyline); a completed route counts 100, as the leaderboard's
  route-completion test does once the last waypoint is reached.
- **IS**: the product of a penalty per infraction: pedestrian collision 0.50, vehicle
  0.60, static 0.65, red light 0.70, stop sign 0.80, times ``1 - pct/100`` for the
  percentage of the distance driven that was off-lane or wrong-way.
- **DS** = RC x IS per route; a suite's DS, RC and IS are each the mean over its routes.
- Collisions with the same actor count once within ``REPEAT_WINDOW`` s of the last
  one counted (the leaderboard's rule). The world's ``InfractionMonitor`` already
  drops such repeats while it drives; applying the rule again here is a no-op on its
  output and makes any record (hand-made, or from another detector) score by the rules.
- Early ends (deviation 30 m from the route, blocked 90 s, timeout 0.8 s/m + 5 s) are
  the world's; they carry no penalty of their own, they stop RC where the route ended.
"""

from __future__ import annotations

from collections import Counter, defaultdict
from collections.abc import Iterable, Mapping, Sequence
from typing import Any

from php_cli.world.infractions import PENALTY, REPEAT_WINDOW

COLLISION_KINDS = ("pedestrian", "vehicle", "static")
COUNTED_KINDS = ("collision_pedestrian", "collision_vehicle", "collision_static", "red_light", "stop_sign")
END_REASONS = ("completed", "deviation", "blocked", "timeout", "collision", "running")
# The world has no stop signs (docs/deviations.md), but a record that holds one scores by the leaderboard.
PENALTIES = {**PENALTY, "stop_sign": 0.80}
# The agent's stages that count towards its FPS, rendering aside (Table V): perception (the php agent's
# network, or the privileged agent's live labeller), the interpreter, the MPC.
STAGES = ("model", "label", "interpreter", "mpc")


def route_completion(progress_m: float, length_m: float, reason: str) -> float:
    """RC [%] of a route driven ``progress_m`` of ``length_m`` [m] that ended for ``reason``."""
    if reason == "completed":
        return 100.0
    return 100.0 * min(1.0, max(0.0, progress_m) / max(length_m, 1e-9))


def infraction_counts(infractions: Iterable[Mapping[str, Any]], window: float = REPEAT_WINDOW) -> dict[str, int]:
    """How many of each penalised kind (``COUNTED_KINDS``) the events count.

    A collision with an actor hit before counts again only ``window`` s or more after
    the last counted one; a collision without an ``actor`` always counts.
    """
    counts = dict.fromkeys(COUNTED_KINDS, 0)
    last: dict[str, float] = {}
    for ev in sorted(infractions, key=lambda e: float(e["t"])):
        kind = ev["kind"]
        if kind not in counts:
            continue
        actor = ev.get("actor")
        if kind.startswith("collision_") and actor is not None:
            if actor in last and float(ev["t"]) - last[actor] < window:
                continue
            last[actor] = float(ev["t"])
        counts[kind] += 1
    return counts


def lane_infraction_pct(off_lane_m: float, wrong_way_m: float, driven_m: float) -> float:
    """Percentage [%] of the distance driven that was off-lane or wrong-way."""
    if driven_m <= 0:
        return 0.0
    return 100.0 * min(1.0, (off_lane_m + wrong_way_m) / driven_m)


def infraction_score(counts: Mapping[str, int], lane_pct: float = 0.0) -> float:
    """IS: the product of the penalties of ``counts`` (by ``COUNTED_KINDS``), times ``1 - lane_pct/100``."""
    score = 1.0
    for kind, n in counts.items():
        score *= PENALTIES[kind.removeprefix("collision_")] ** int(n)
    return score * (1.0 - lane_pct / 100.0)


def score_route(record: Mapping[str, Any]) -> dict[str, Any]:
    """``{"RC", "IS", "DS", "counts", "lane_pct"}`` of one route record (RC, DS in %, IS in 0..1)."""
    out = record["outcome"]
    rc = route_completion(out["progress_m"], record["length_m"], out["reason"])
    counts = infraction_counts(record["infractions"])
    pct = lane_infraction_pct(record["off_lane_m"], record["wrong_way_m"], record["driven_m"])
    score = infraction_score(counts, pct)
    return {"RC": rc, "IS": score, "DS": rc * score, "counts": counts, "lane_pct": pct}


def _means(scores: Sequence[Mapping[str, Any]]) -> dict[str, float]:
    n = max(len(scores), 1)
    return {k: sum(s[k] for s in scores) / n for k in ("DS", "RC", "IS")}


def latency(records: Sequence[Mapping[str, Any]]) -> dict[str, Any]:
    """Mean time per agent step of each stage over all routes [ms], and the agent's FPS.

    ``fps`` counts ``STAGES`` (perception, interpreter, MPC: the paper's Table V); ``fps_all``
    every stage timed, rendering included. Both None when nothing was timed.
    """
    n: Counter[str] = Counter()
    total: defaultdict[str, float] = defaultdict(float)
    for r in records:
        for stage, t in r.get("latency", {}).items():
            n[stage] += t["n"]
            total[stage] += t["total_s"]
    mean_ms = {s: 1000.0 * total[s] / n[s] for s in n if n[s]}
    agent_ms = sum(mean_ms.get(s, 0.0) for s in STAGES)
    all_ms = sum(mean_ms.values())
    return {
        "mean_ms": mean_ms,
        "agent_ms": agent_ms if any(s in mean_ms for s in STAGES) else None,
        "fps": 1000.0 / agent_ms if agent_ms > 0 else None,
        "fps_all": 1000.0 / all_ms if all_ms > 0 else None,
    }


def summarise(records: Sequence[Mapping[str, Any]], suite_routes: int | None = None) -> dict[str, Any]:
    """Suite figures from route records: DS / RC / IS means, per town, ends, infractions, latency.

    :param suite_routes: routes in the whole suite; ``complete`` says whether every one
        of them has a record
    """
    records = sorted(records, key=lambda r: r["index"])
    scores = [score_route(r) for r in records]
    towns: dict[str, list] = defaultdict(list)
    for r, s in zip(records, scores, strict=True):
        towns[r["town"]].append(s)
    km = sum(min(r["outcome"]["progress_m"], r["length_m"]) for r in records) / 1000.0
    totals = {k: sum(s["counts"][k] for s in scores) for k in COUNTED_KINDS}
    ends = Counter(r["outcome"]["reason"] for r in records)
    return {
        **_means(scores),
        "routes": len(records),
        "suite_routes": suite_routes,
        "complete": suite_routes is not None and len(records) == suite_routes,
        "towns": {t: {**_means(v), "routes": len(v)} for t, v in sorted(towns.items())},
        "ends": {k: ends[k] for k in END_REASONS if ends[k]},
        "infractions": totals,
        "infractions_per_km": {k: (v / km if km > 0 else 0.0) for k, v in totals.items()},
        "lane_pct_mean": sum(s["lane_pct"] for s in scores) / max(len(scores), 1),
        "km_driven": km,
        "latency": latency(records),
        "wall_s": sum(r.get("wall_s", 0.0) for r in records),
        "per_route": [{"index": r["index"], "id": r["id"], "town": r["town"], "reason": r["outcome"]["reason"],
                       "DS": s["DS"], "RC": s["RC"], "IS": s["IS"]}
                      for r, s in zip(records, scores, strict=True)],
    }  # fmt: skip
