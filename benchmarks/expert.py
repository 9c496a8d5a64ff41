"""Drive the expert over random routes in every town, on several seeds, and print how well it drives.

    python benchmarks/expert.py --routes 12 --seeds 5      # seeds 2..6, all towns, 2 processes
    python benchmarks/expert.py --routes 5 --towns city,suburb --seed 7 --workers 1
    python benchmarks/expert.py --routes 5 --towns procedural:20   # the generated towns proc-0 .. proc-19

Route ``i`` of seed ``s`` is episode ``s * 100000 + i`` of its town. The default first seed
is 2: seeds 0 and 1 are the ones the world was tuned on while it was built.

Per town and seed: routes, % completed, ego collisions by kind (and % of routes with
one), red-light infractions, wrong-way and off-lane metres, NPC-NPC crashes per 100
vehicle-minutes, simulation steps per second (per process), mean DS, and the km the ego
actually drove (its odometer, so a blocked route counts what it drove, not its plan).
With several seeds, each town's spread follows (min / median / max over the seeds), then
the totals per seed and over everything, and one line per goal of issue 11, met or not:
on every seed, in every town, >= 98 % of routes completed, ego collisions on <= 1 % of
routes, no red-light or wrong-way infraction, under 1 NPC-NPC crash per 100 vehicle-minutes.
"""

from __future__ import annotations

import argparse
import json
import multiprocessing as mp
import statistics
import sys
import time
from collections import defaultdict

from php_cli.world.sim import Episode
from php_cli.world.towns import TOWN_NAMES, get_town, is_town

SEED_STRIDE = 100_000  # episode seeds of one benchmark seed: seed * SEED_STRIDE + route index

# (goal, figure, test) checked on every (town, seed)
GOALS = [
    (">= 98 % of routes completed", "completed_pct", lambda x: x >= 98.0),
    ("ego collisions on <= 1 % of routes", "routes_with_collision_pct", lambda x: x <= 1.0),
    ("0 red-light infractions", "red_light", lambda x: x == 0),
    ("0 m wrong-way", "wrong_way_m", lambda x: x == 0.0),
    ("< 1 NPC-NPC crash per 100 vehicle-minutes", "npc_crashes_per_100_veh_min", lambda x: x < 1.0),
]
SPREAD = [
    ("completed %", "completed_pct", "{:.1f}"),
    ("routes with collision %", "routes_with_collision_pct", "{:.1f}"),
    ("red", "red_light", "{:.0f}"),
    ("wrong-way m", "wrong_way_m", "{:.1f}"),
    ("npc-crash/100veh-min", "npc_crashes_per_100_veh_min", "{:.2f}"),
    ("DS", "mean_DS", "{:.1f}"),
]


def run_one(job: tuple[str, int]) -> dict:
    town_name, seed = job
    ep = Episode(get_town(town_name), seed)
    t0 = time.perf_counter()
    out = ep.run()
    out["wall_s"] = time.perf_counter() - t0
    out["events"] = ep.monitor.inf.events
    return out


def expand(entries: list[str]) -> list[str]:
    """Town names of the ``--towns`` entries: ``procedural:N`` is the generated towns proc-0 .. proc-(N-1)."""
    out = []
    for entry in entries:
        head, _, n = entry.partition(":")
        if head == "procedural" and n.isdigit() and int(n) >= 1:
            out += [f"proc-{k}" for k in range(int(n))]
        else:
            out.append(entry)
    return out


def summarise(rows: list[dict]) -> dict:
    n = len(rows)
    coll = defaultdict(int)
    for r in rows:
        for k, v in r["collisions"].items():
            coll[k] += v
    car_min = sum(r["car_seconds"] for r in rows) / 60.0
    return {
        "routes": n,
        "completed_pct": 100.0 * sum(r["completed"] for r in rows) / max(n, 1),
        "collisions": dict(coll),
        "routes_with_collision_pct": 100.0 * sum(any(r["collisions"].values()) for r in rows) / max(n, 1),
        "red_light": sum(r["red_light"] for r in rows),
        "wrong_way_m": round(sum(r["wrong_way_m"] for r in rows), 1),
        "off_lane_m": round(sum(r["off_lane_m"] for r in rows), 1),
        "npc_crashes": sum(r["npc_crashes"] for r in rows),
        "npc_crashes_per_100_veh_min": 100.0 * sum(r["npc_crashes"] for r in rows) / max(car_min, 1e-9),
        "steps_per_s": sum(r["steps"] for r in rows) / max(sum(r["wall_s"] for r in rows), 1e-9),
        "mean_DS": sum(r["DS"] for r in rows) / max(n, 1),
        "km": round(sum(r["driven_m"] for r in rows) / 1000.0, 1),
    }


def fmt(name: str, s: dict) -> str:
    c = s["collisions"]
    return (
        f"{name:24s} routes {s['routes']:4d}  completed {s['completed_pct']:5.1f}%  "
        f"collisions veh/ped/static {c.get('vehicle', 0)}/{c.get('pedestrian', 0)}/{c.get('static', 0)} "
        f"({s['routes_with_collision_pct']:.1f}% of routes)  red {s['red_light']}  "
        f"wrong-way {s['wrong_way_m']:.1f} m  off-lane {s['off_lane_m']:.1f} m  "
        f"npc-crash/100veh-min {s['npc_crashes_per_100_veh_min']:.2f} ({s['npc_crashes']})  "
        f"steps/s {s['steps_per_s']:.0f}  DS {s['mean_DS']:.1f}  km driven {s['km']}"
    )


def spread(name: str, per_seed: list[dict]) -> str:
    parts = []
    for label, key, form in SPREAD:
        xs = [float(s[key]) for s in per_seed]
        lo, med, hi = (form.format(x) for x in (min(xs), statistics.median(xs), max(xs)))
        parts.append(f"{label} {lo}/{med}/{hi}")
    return f"{name:24s} spread over {len(per_seed)} seeds (min/median/max): " + "  ".join(parts)


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--routes", type=int, default=10, help="routes per town and seed")
    ap.add_argument("--seed", type=int, default=2, help="first seed")
    ap.add_argument("--seeds", type=int, default=1, help="number of seeds, from --seed on")
    ap.add_argument("--towns", default=",".join(TOWN_NAMES), help="towns, proc-<seed> or procedural:N, comma-separated")
    ap.add_argument("--workers", type=int, default=2)
    ap.add_argument("--json", help="also write every route's outcome to this file")
    ap.add_argument("--verbose", action="store_true", help="print each failed or unclean route (stderr)")
    args = ap.parse_args()
    towns = expand([t for t in args.towns.split(",") if t])
    unknown = [t for t in towns if not is_town(t)]
    if unknown or args.routes < 1 or args.seeds < 1:
        ap.error(f"unknown town {unknown[0]!r}" if unknown else "--routes and --seeds must be at least 1")
    seeds = list(range(args.seed, args.seed + args.seeds))
    jobs = [(t, s * SEED_STRIDE + i) for s in seeds for t in towns for i in range(args.routes)]
    t0 = time.perf_counter()
    rows = []
    with mp.get_context("fork").Pool(args.workers) as pool:
        for r in pool.imap_unordered(run_one, jobs, chunksize=1):
            rows.append(r)
            unclean = not r["completed"] or any(r["collisions"].values()) or r["red_light"] or r["wrong_way_m"] > 0
            if args.verbose and (unclean or r["npc_crashes"]):
                print(
                    f"  {r['town']} episode {r['seed']}: {r['reason']} RC {r['RC']:.1f} "
                    f"npc crashes {r['npc_crashes']} {r['events'][:4]}",
                    file=sys.stderr,
                    flush=True,
                )
            print(f"# {len(rows)}/{len(jobs)} routes, {time.perf_counter() - t0:.0f} s", file=sys.stderr, flush=True)
    rows.sort(key=lambda r: (towns.index(r["town"]), r["seed"]))
    cell = defaultdict(list)
    for r in rows:
        cell[(r["town"], r["seed"] // SEED_STRIDE)].append(r)
    print(
        f"# python benchmarks/expert.py --routes {args.routes} --seed {args.seed} --seeds {args.seeds} "
        f"--towns {args.towns}  (seeds {', '.join(map(str, seeds))})"
    )
    failures = defaultdict(list)
    for t in towns:
        per_seed = []
        for s in seeds:
            summary = summarise(cell[(t, s)])
            per_seed.append(summary)
            print(fmt(f"{t} seed {s}" if len(seeds) > 1 else t, summary))
            for goal, key, ok in GOALS:
                if not ok(summary[key]):
                    failures[goal].append(f"{t} seed {s}: {summary[key]:.2f}")
        if len(seeds) > 1:
            print(spread(t, per_seed))
            print(fmt(f"{t} all seeds", summarise([r for s in seeds for r in cell[(t, s)]])))
    if len(seeds) > 1:
        for s in seeds:
            print(fmt(f"TOTAL seed {s}", summarise([r for t in towns for r in cell[(t, s)]])))
    print(f"# wall time {time.perf_counter() - t0:.0f} s with {args.workers} workers")
    print(fmt("TOTAL", summarise(rows)))
    for goal, _, _ in GOALS:
        missed = failures[goal]
        print(f"goal {goal}: " + ("met in every town on every seed" if not missed else "NOT met: " + "; ".join(missed)))
    if args.json:
        with open(args.json, "w") as f:
            json.dump(rows, f, indent=1)


if __name__ == "__main__":
    main()
