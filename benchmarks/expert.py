"""Drive the expert over random routes in every town and print how well it drives.

    python benchmarks/expert.py --routes 50              # all towns, 2 processes
    python benchmarks/expert.py --routes 5 --towns city,suburb --workers 1

Per town and in total: routes, % completed, ego collisions by kind (and % of routes with
one), red-light infractions, wrong-way and off-lane metres, NPC-NPC crashes per 100
vehicle-minutes, and simulation steps per second (per process). The last line is the total.
"""

from __future__ import annotations

import argparse
import json
import multiprocessing as mp
import sys
import time
from collections import defaultdict

from php_cli.world.sim import Episode
from php_cli.world.towns import TOWN_NAMES, get_town


def run_one(job: tuple[str, int]) -> dict:
    town_name, seed = job
    ep = Episode(get_town(town_name), seed)
    t0 = time.perf_counter()
    out = ep.run()
    out["wall_s"] = time.perf_counter() - t0
    out["events"] = ep.monitor.inf.events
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
        "npc_crashes_per_100_veh_min": 100.0 * sum(r["npc_crashes"] for r in rows) / max(car_min, 1e-9),
        "steps_per_s": sum(r["steps"] for r in rows) / max(sum(r["wall_s"] for r in rows), 1e-9),
        "mean_DS": sum(r["DS"] for r in rows) / max(n, 1),
        "km": round(sum(r["route_m"] for r in rows) / 1000.0, 1),
    }


def fmt(name: str, s: dict) -> str:
    c = s["collisions"]
    return (
        f"{name:16s} routes {s['routes']:4d}  completed {s['completed_pct']:5.1f}%  "
        f"collisions veh/ped/static {c.get('vehicle', 0)}/{c.get('pedestrian', 0)}/{c.get('static', 0)} "
        f"({s['routes_with_collision_pct']:.1f}% of routes)  red {s['red_light']}  "
        f"wrong-way {s['wrong_way_m']:.1f} m  off-lane {s['off_lane_m']:.1f} m  "
        f"npc-crash/100veh-min {s['npc_crashes_per_100_veh_min']:.2f}  steps/s {s['steps_per_s']:.0f}  "
        f"DS {s['mean_DS']:.1f}  km {s['km']}"
    )


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--routes", type=int, default=10, help="routes per town")
    ap.add_argument("--seed", type=int, default=0)
    ap.add_argument("--towns", default=",".join(TOWN_NAMES))
    ap.add_argument("--workers", type=int, default=2)
    ap.add_argument("--json", help="also write every route's outcome to this file")
    ap.add_argument("--verbose", action="store_true", help="print each failed or unclean route")
    args = ap.parse_args()
    towns = [t for t in args.towns.split(",") if t]
    jobs = [(t, args.seed * 100_000 + i) for t in towns for i in range(args.routes)]
    t0 = time.perf_counter()
    if args.workers > 1:
        with mp.get_context("fork").Pool(args.workers) as pool:
            rows = pool.map(run_one, jobs, chunksize=1)
    else:
        rows = [run_one(j) for j in jobs]
    by_town = defaultdict(list)
    for r in rows:
        by_town[r["town"]].append(r)
        unclean = not r["completed"] or any(r["collisions"].values()) or r["red_light"] or r["wrong_way_m"] > 0
        if args.verbose and unclean:
            print(f"  {r['town']} seed {r['seed']}: {r['reason']} RC {r['RC']:.1f} {r['events'][:4]}", file=sys.stderr)
    for t in towns:
        print(fmt(t, summarise(by_town[t])))
    if args.json:
        with open(args.json, "w") as f:
            json.dump(rows, f, indent=1)
    total = summarise(rows)
    print(f"# wall time {time.perf_counter() - t0:.0f} s with {args.workers} workers")
    print(fmt("TOTAL", total))


if __name__ == "__main__":
    main()
