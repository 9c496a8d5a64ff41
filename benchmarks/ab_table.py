"""One table for an A/B of training recipes: each arm's run folder and its open-loop report.

    python benchmarks/ab_table.py A=runs/ab_A:runs/ol_A/open_loop.json B=runs/ab_B:runs/ol_B/open_loop.json

For each arm ``NAME=RUN[:REPORT]`` (RUN a ``php train`` folder, REPORT the ``open_loop.json``
that ``php eval --open-loop VAL --checkpoint RUN/best.pt -o DIR`` wrote; without it, the
run's own validation at its best step, over ``val_frames``) one markdown row: what differs
in the run's config from the first arm's, the best step, mean Chamfer AP and AP@0.5 m,
occupancy F1, red recall at precision >= 0.9, green recall, the recall of planned lanes
(``recall_by``; '-' in reports made before it), the matched edge error on the
validation frames at the best step and on the last 100 training steps' batches (from
``RUN/metrics.jsonl``), and the median training samples/s.
"""

from __future__ import annotations

import argparse
import json
import statistics
from pathlib import Path
from typing import Any

from php_cli.train.loop import flat_keys


def arm_row(run: Path, report: Path | None) -> dict[str, Any]:
    records = [json.loads(line) for line in (run / "metrics.jsonl").read_text().splitlines() if line.strip()]
    vals = [r for r in records if "val" in r]
    best = max(vals, key=lambda r: r["val"]["map"])
    steps = [r for r in records if "edge_error_m" in r and "val" not in r]
    rep = json.loads(report.read_text()) if report is not None else best["val"]
    signal = rep["signal"]
    green = signal["classes"].index("green")
    config = json.loads((run / "config.json").read_text())
    return {
        "config": flat_keys({"train": config["train_config"], "model": config["model_config"]}),
        "best_step": best["step"],
        "map": rep["map"],
        "ap05": rep["ap"]["0.5"],
        "occ_f1": rep["attributes"]["occ"]["f1"],
        "red_at_p09": signal["red_at_precision"]["recall"],
        "green_recall": signal["recall"][green],
        "planned_recall": rep.get("recall_by", {}).get("planned", {}).get("recall"),  # reports before it: None
        "edge_val": best["val"]["loss"]["edge_error_m"],
        "edge_train": statistics.mean(r["edge_error_m"] for r in steps[-5:]),
        "samples_per_s": statistics.median(r["samples_per_s"] for r in steps if r.get("samples_per_s")),
        "frames": rep["frames"],
    }


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("arms", nargs="+", metavar="NAME=RUN[:REPORT]")
    args = ap.parse_args()
    rows = []
    for arm in args.arms:
        name, paths = arm.split("=", 1)
        run, _, report = paths.partition(":")
        rows.append((name, arm_row(Path(run), Path(report) if report else None)))
    base = rows[0][1]["config"]
    print("| arm | differs from the first | best step | mean AP | AP@0.5 | occ F1 | red R@P0.9 | green R "
          "| planned lane R | edge error val / train [m] | samples/s |")  # fmt: skip
    print("|---|---|---|---|---|---|---|---|---|---|---|")
    ignore = {"train.steps", "train.workers", "train.stop_after", "train.cameras"}  # run length; cameras: model's
    for name, r in rows:
        diff = [f"{k}={v}" for k, v in r["config"].items()
                if base.get(k) != v and k not in ignore and not k.startswith("train.model.")]  # fmt: skip
        print(f"| {name} | {', '.join(diff) or '-'} | {r['best_step']} | {r['map']:.1f} | {r['ap05']:.1f} | "
              f"{r['occ_f1']:.3f} | {r['red_at_p09']:.3f} | {r['green_recall']:.3f} | "
              f"{'-' if r['planned_recall'] is None else format(r['planned_recall'], '.3f')} | {r['edge_val']:.2f} / {r['edge_train']:.2f} | {r['samples_per_s']:.1f} |")  # fmt: skip
    print(f"\n(open loop over {rows[0][1]['frames']} validation frames; val edge error at the best step, "
          "train edge error over the last 100 logged training steps)")  # fmt: skip


if __name__ == "__main__":
    main()
