"""Latency of the driving agents per stage and the whole agent's FPS (the paper's Table V).

    python benchmarks/agent.py                          # privileged, php small, php paper
    python benchmarks/agent.py --steps 100 --town city --seed 3
    python benchmarks/agent.py --checkpoint runs/small/best.pt   # also a trained checkpoint

Each agent drives the same episode (``--town``, ``--seed``) for ``--steps`` simulation
steps from a fresh start, planning on every step, with torch on ``--threads`` threads.
Per agent: mean milliseconds per call of each stage (``render`` is reported but, as in the
paper, left out of the agent's latency: ``model`` or ``label`` + ``interpreter`` + ``mpc``)
and the agent's FPS. The php agents run ``Predictor.untrained("small")`` and
``Predictor.untrained("paper")``: latency does not depend on the weights. The first
``--warmup`` steps of each agent are not counted (caches, allocator, OSQP setup).
"""

from __future__ import annotations

import argparse
import json
import sys
import time

import torch

from php_cli.drive.agents import latency, make_agent
from php_cli.world.sim import Episode
from php_cli.world.towns import get_town


def run(agent, town: str, seed: int, steps: int, warmup: int) -> dict:
    ep = Episode(get_town(town), seed)
    agent.reset(ep)
    t0 = time.perf_counter()
    for k in range(warmup + steps):
        if k == warmup:
            agent.timings.clear()
        if ep.done:
            break
        ep.step(agent.act(ep))
    out = {k: round(v, 3) for k, v in latency(agent.timings).items()}
    out["steps"] = len(agent.timings.get("mpc", []))
    out["wall_s"] = round(time.perf_counter() - t0, 2)
    return out


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--town", default="highway")
    ap.add_argument("--seed", type=int, default=1)
    ap.add_argument("--steps", type=int, default=60)
    ap.add_argument("--warmup", type=int, default=5)
    ap.add_argument("--threads", type=int, default=2, help="torch threads (this machine has 2 cores)")
    ap.add_argument("--checkpoint", default=None, help="also time the php agent with this checkpoint")
    ap.add_argument("--presets", default="small,paper", help="untrained php presets to time ('' for none)")
    args = ap.parse_args()
    torch.set_num_threads(args.threads)

    agents = [("privileged", lambda: make_agent("privileged"))]
    try:
        from php_cli.model.inference import Predictor
    except ImportError as e:  # the model package is another helper's and may not be there yet
        print(f"skipping the php agents: php_cli.model.inference is not importable ({e})", file=sys.stderr)
        Predictor = None
    if Predictor is not None:
        for name in [p for p in args.presets.split(",") if p]:
            agents.append((f"php[{name}]", lambda name=name: make_agent("php", predictor=Predictor.untrained(name))))
        if args.checkpoint:
            agents.append(("php[checkpoint]", lambda: make_agent("php", checkpoint=args.checkpoint)))

    results = {}
    for label, build in agents:
        print(f"{label}: {args.steps} steps of {args.town} seed {args.seed} ...", file=sys.stderr)
        results[label] = run(build(), args.town, args.seed, args.steps, args.warmup)
        print(f"{label}: {json.dumps(results[label])}", file=sys.stderr, flush=True)
    header = f"{'agent':<18}" + "".join(
        f"{k:>9}" for k in ("render", "model", "label", "interp", "mpc", "agent", "FPS")
    )
    print(header, file=sys.stderr)
    for label, r in results.items():
        cells = [r.get(f"{k}_ms") for k in ("render", "model", "label", "interpreter", "mpc", "agent")] + [r["fps"]]
        print(f"{label:<18}" + "".join(f"{'-' if c is None else f'{c:.2f}':>9}" for c in cells), file=sys.stderr)
    print("(ms per call; agent = model or label + interpreter + mpc, rendering aside as in Table V)", file=sys.stderr)
    print(json.dumps({"town": args.town, "seed": args.seed, "threads": args.threads, "agents": results}))


if __name__ == "__main__":
    main()
