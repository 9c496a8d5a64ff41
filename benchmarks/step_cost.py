"""Cost of one simulation step with default traffic in each town, in one run.

    python benchmarks/step_cost.py                 # all towns, 3 seeds x 300 steps each, 3 rounds
    python benchmarks/step_cost.py --steps 100 --seeds 1 --rounds 1

Prints per town the mean CPU time (process time, so other load on the machine matters less) of ``Episode.step`` [ms] (expert ego, traffic,
lights, walkers, infraction checks), the mean number of cars stepped, and the lanes
in the town; then the ratio of the held-out town's cost to the cheapest town's.
Goal: at most 2x (traffic lives in a radius around the ego, lanes are found through a
spatial index, so a big town should cost about what a small one does).

The towns are stepped in turn, one step each (every town's episodes live side by side), so
that a change in the machine's speed, which on a shared machine comes and goes within
seconds, falls on every town alike; a sweep of ``--seeds`` episodes per town is one round,
and ``--rounds`` rounds (the same episodes each time) give each town's figure as the median
of its rounds, and the ratio's spread over the rounds (min / median / max), so that it is
never one lucky draw.
"""

from __future__ import annotations

import argparse
import time

import numpy as np

from php_cli.world.sim import Episode
from php_cli.world.towns import TOWN_NAMES, get_town


def measure(names: list[str], seeds: int, steps: int, warmup: int) -> tuple[dict[str, float], dict[str, float]]:
    """One round: mean CPU time of a step [ms] and mean cars stepped, per town, stepping the towns in turn."""
    times: dict[str, list[float]] = {n: [] for n in names}
    cars: dict[str, list[int]] = {n: [] for n in names}
    for seed in range(seeds):
        episodes = {n: Episode(get_town(n), 1000 + seed) for n in names}
        for ep in episodes.values():
            for _ in range(warmup):
                ep.step()
        for _ in range(steps):
            for n, ep in episodes.items():
                if ep.done:
                    continue
                t0 = time.process_time()
                ep.step()
                times[n].append(time.process_time() - t0)
                cars[n].append(len(ep.traffic.cars))
    return (
        {n: 1000.0 * float(np.mean(times[n])) for n in names},
        {n: float(np.mean(cars[n])) for n in names},
    )


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--steps", type=int, default=300)
    ap.add_argument("--seeds", type=int, default=3)
    ap.add_argument("--warmup", type=int, default=50)
    ap.add_argument("--rounds", type=int, default=3, help="interleaved sweeps over the towns")
    args = ap.parse_args()
    rounds: list[dict[str, float]] = []
    cars: dict[str, float] = {}
    for _ in range(args.rounds):
        row, cars = measure(list(TOWN_NAMES), args.seeds, args.steps, args.warmup)
        rounds.append(row)
    rows = {name: float(np.median([r[name] for r in rounds])) for name in TOWN_NAMES}
    for name in TOWN_NAMES:
        town = get_town(name)
        spread = "/".join(f"{r[name]:.2f}" for r in rounds)
        print(f"{name:16s} split {town.split:5s} lanes {len(town.lanes):4d}  step {rows[name]:6.2f} ms "
              f"(rounds {spread})  cars {cars[name]:5.1f}")  # fmt: skip
    evals = [n for n in TOWN_NAMES if get_town(n).split == "eval"]
    cheapest = min(rows, key=rows.get)
    for e in evals:
        per_round = sorted(r[e] / min(r.values()) for r in rounds)
        spread = f"{per_round[0]:.2f}/{float(np.median(per_round)):.2f}/{per_round[-1]:.2f}"
        print(f"ratio {e} / cheapest ({cheapest}): {rows[e] / rows[cheapest]:.2f}x  (goal <= 2x; "
              f"per round min/median/max {spread})")  # fmt: skip


if __name__ == "__main__":
    main()
