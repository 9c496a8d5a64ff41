"""Why the php agent stands still: a diagnosis of blocked routes, in one run.

    python benchmarks/standing.py --checkpoint runs/small_v3/best.pt --routes 1,4,9
    python benchmarks/standing.py --checkpoint runs/small_v3/best.pt --routes 0:32 --min-score 0.45

Drives the php agent over the chosen routes of a suite (as ``php eval`` does) and prints,
per route, how it ended and the interpreter's stop reason on every step the ego stood
(speed under 0.3 m/s), with the predicted and the true lamp of the light ahead
(none / green / yellow / red); then, over all routes, the signal head's mean probabilities
on the steps where a light governs the route, by the true lamp: a head that reads the
lamp gives green a high P(green) when the lamp is green, a head that cannot gives the
same numbers whatever the lamp shows.
"""

from __future__ import annotations

import argparse
import collections

import numpy as np

from php_cli.drive.agents import make_agent
from php_cli.evaluate.closed_loop import run_route
from php_cli.evaluate.suites import load_suite
from php_cli.world.scene import SIGNAL_NAMES

STANDING = 0.3  # [m/s]


def route_indices(text: str, n: int) -> list[int]:
    """``"1,4,9"`` or ``"i:j"``."""
    if ":" in text:
        a, b = text.split(":")
        return list(range(int(a or 0), min(int(b or n), n)))
    return [int(x) for x in text.split(",")]


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--checkpoint", required=True)
    ap.add_argument("--suite", default="short")
    ap.add_argument("--routes", default="0:32", help="route indices: i:j or a,b,c")
    ap.add_argument("--min-score", type=float, default=None)
    ap.add_argument("--max-steps", type=int, default=None, help="per route; default: to its end")
    args = ap.parse_args()
    suite = load_suite(args.suite)
    by_index = {e.index: e for e in suite.routes}
    agent = make_agent("php", checkpoint=args.checkpoint, min_score=args.min_score)
    probs: dict[int, list[np.ndarray]] = collections.defaultdict(list)
    reasons_all: collections.Counter = collections.Counter()
    for idx in route_indices(args.routes, len(suite.routes)):
        entry = by_index[idx]
        standing: collections.Counter = collections.Counter()

        def on_step(ep, ag, standing=standing) -> None:
            traj, label = ag.last.get("trajectory"), ag.last.get("label")
            if traj is None or label is None:
                return
            true = int(ep.governing_signal())
            if ep.ego.speed < STANDING:
                standing[(traj.reason or "-", SIGNAL_NAMES[int(label.signal)], SIGNAL_NAMES[true])] += 1
            if true != 0:
                probs[true].append(np.asarray(label.signal_prob, float))

        rec = run_route(entry, agent, on_step=on_step, max_steps=args.max_steps)
        still = sum(standing.values())
        top = ", ".join(f"{r} (pred {p}, true {t}) {n}" for (r, p, t), n in standing.most_common(4))
        print(f"{entry.id} {entry.town}: {rec['outcome']['reason']}, RC {rec['scores']['RC']:.1f}, "
              f"{rec['outcome']['steps']} steps, {still} standing: {top}", flush=True)  # fmt: skip
        for (r, _, _), n in standing.items():
            reasons_all[r] += n
    total = sum(reasons_all.values())
    print("standing steps by stop reason, all routes:",
          ", ".join(f"{r} {n} ({100 * n / max(total, 1):.0f} %)" for r, n in reasons_all.most_common()))  # fmt: skip
    for true in sorted(probs):
        p = np.array(probs[true])
        mean = " ".join(f"{name} {v:.3f}" for name, v in zip(SIGNAL_NAMES, p.mean(axis=0), strict=True))
        lo, med, hi = np.percentile(p[:, 3], [5, 50, 95])
        print(
            f"true lamp {SIGNAL_NAMES[true]:6s} {len(p):6d} steps: mean P({mean}); P(red) 5/50/95 % {lo:.3f}/{med:.3f}/{hi:.3f}"
        )


if __name__ == "__main__":
    main()
