"""Labelling speed against generation speed, per frame, on the same small raw dataset.

    python benchmarks/label.py                                  # 3 runs of 8 episodes x 60 frames, 224x224
    python benchmarks/label.py --episodes 4 --frames 30 --repeats 5 --keep runs/bench

The default is 480 frames so that the per-frame rates are measured per frame: a run of
``php label`` has fixed costs (validating the raw dataset, the meta, fsyncs: some 30 ms)
that would be a fifth of a 120-frame run.

Generates a raw dataset with the gen-data library (one process, default image size),
timing generation in frames/s; labels it with the label library (one process, the raw
dataset validated first, as ``php label`` does), timing labelling in frames/s; does both
``--repeats`` times (timings on this machine vary by a third from run to run) and then
reads every labelled frame back with ``LabelledDataset.frame`` (decoded images and
labels). Prints each run, the median rates, the labelling/generation ratio per run and
its median (the goal: at least 10) and a final JSON line with the same figures.
"""

from __future__ import annotations

import argparse
import json
import statistics
import tempfile
import time
from pathlib import Path

from php_cli.gen.config import GenConfig, parse_image_size
from php_cli.gen.run import RunOptions, generate_dataset
from php_cli.label.config import LabelConfig
from php_cli.label.dataset import label_dataset
from php_cli.label.reader import LabelledDataset
from php_cli.sensors.weather import WEATHERS


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--towns", default="suburb,city,highway", help="comma-separated towns, one per episode in turn")
    parser.add_argument("--episodes", type=int, default=8)
    parser.add_argument("--frames", type=int, default=60, help="frames per episode")
    parser.add_argument("--image-size", default="224", help="W or WxH [px]")
    parser.add_argument("--seed", type=int, default=0)
    parser.add_argument("--repeats", type=int, default=3, help="generate and label this many times; medians reported")
    parser.add_argument("--keep", type=Path, help="write the datasets here (default: a temporary folder)")
    args = parser.parse_args()

    cfg = GenConfig(
        towns=[t.strip() for t in args.towns.split(",") if t.strip()],
        episodes=args.episodes,
        frames=args.frames,
        weathers=list(WEATHERS),
        image_size=parse_image_size(args.image_size),
        seed=args.seed,
    )
    runs = []
    with tempfile.TemporaryDirectory() as tmp:
        root = args.keep or Path(tmp)
        for r in range(args.repeats):
            raw, labelled = root / f"raw{r}", root / f"labelled{r}"
            t0 = time.perf_counter()
            gen = generate_dataset(cfg, RunOptions(out=raw, progress=False, overwrite=True))
            gen_s = time.perf_counter() - t0
            t0 = time.perf_counter()
            lab = label_dataset(raw, labelled, LabelConfig(), overwrite=True)
            label_s = time.perf_counter() - t0
            frames = gen["frames"]
            runs.append({"gen_fps": frames / gen_s, "label_fps": frames / label_s, "ratio": gen_s / label_s})
            print(f"run {r + 1}: generation {frames / gen_s:7.1f} frames/s ({gen_s:.2f} s), labelling "
                  f"{frames / label_s:7.1f} frames/s ({label_s:.2f} s, raw validation included): {gen_s / label_s:5.1f}x",
                  flush=True)  # fmt: skip
        t0 = time.perf_counter()
        with LabelledDataset(labelled) as ds:
            for i in range(len(ds)):
                ds.frame(i)
        read_fps = frames / (time.perf_counter() - t0)

    med = {k: statistics.median(run[k] for run in runs) for k in ("gen_fps", "label_fps", "ratio")}
    w, h = cfg.image_size
    print(f"raw dataset:  {gen['episodes']} episodes, {frames} frames, {w}x{h}, towns {','.join(cfg.towns)}")
    print(f"generation:   {med['gen_fps']:8.1f} frames/s  (median of {len(runs)} runs)")
    print(f"labelling:    {med['label_fps']:8.1f} frames/s  (median of {len(runs)} runs, raw validation included)")
    print(f"reading:      {read_fps:8.1f} frames/s  (LabelledDataset.frame: 4 images decoded + labels)")
    ratios = ", ".join(f"{run['ratio']:.1f}" for run in runs)
    print(f"label / gen:  {med['ratio']:8.1f}x  (median; runs {ratios}; goal: >= 10x)")
    print(f"labels:       {lab['mean_lanes_per_frame']:.1f} lanes/frame, plan {lab['plan_fraction']:.3f}, "
          f"occupied {lab['occupied_fraction']:.3f} of valid points")  # fmt: skip
    report = {"frames": frames, "image_size": [w, h], **{k: round(v, 2) for k, v in med.items()},
              "read_fps": round(read_fps, 2), "ratios": [round(run["ratio"], 2) for run in runs]}  # fmt: skip
    print(json.dumps(report))


if __name__ == "__main__":
    main()
