"""Cost of one simulation step with default traffic in each town, in one run.

    python benchmarks/step_cost.py                 # all towns, 3 seeds x 300 steps each, 3 rounds
    python benchmarks/step_cost.py --steps 100 --seeds 1 --rounds 1

Prints per town the mean CPU time (process time, so other load on the machine matters less) of ``Episode.step`` [ms] (expert ego, traffic,
lights, walkers, infraction checks), the mean number of cars stepped, and the lanes
in the town; then the ratio of the held-out town's cost to the cheapest town's.
Goal: at most 2x (traffic lives in a radius around the ego, lanes are found through a
spatial index, so a big town should cost about what a small one does).

The sweep over the towns runs ``--rounds`` times, interleaved (every town once per round,
the same episodes each time), so that a change in the machine's load falls on every town
of a round alike: a town's figure is the median of its rounds, and the ratio's spread over
the rounds (min / median / max) is printed beside it, so that it is never one lucky draw.
"""

from __future__ import annotations

import argparse
import time

import numpy as np

from php_cli.world.sim import Episode
from php_cli.world.towns import TOWN_NAMES, get_town


def measure(town_name: str, seeds: int, steps: int, warmup: int) -> tuple[float, float]:
    town = get_town(town_name)
    times, cars = [], []
    for seed in range(seeds):
        ep = Episode(town, 1000 + seed)
        for _ in range(warmup):
            ep.step()
        for _ in range(steps):
            if ep.done:
                break
            t0 = time.process_time()
            ep.step()
            times.append(time.process_time() - t0)
            cars.append(len(ep.traffic.cars))
    return 1000.0 * float(np.mean(times)), float(np.mean(cars))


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
        rounds.append({})
        for name in TOWN_NAMES:
            rounds[-1][name], cars[name] = measure(name, args.seeds, args.steps, args.warmup)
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
