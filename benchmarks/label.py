"""Labelling speed against generation speed, per frame, on the same small raw dataset.

    python benchmarks/label.py                                  # 4 episodes x 30 frames, 224x224
    python benchmarks/label.py --towns city,suburb --episodes 4 --frames 30 --keep runs/bench

Generates a raw dataset with the gen-data library (one process, default image size),
timing generation in frames/s; labels it with the label library (one process, the raw
dataset validated first, as ``php label`` does), timing labelling in frames/s; then reads
every labelled frame back with ``LabelledDataset.frame`` (decoded images and labels).
Prints the three rates, the labelling/generation ratio (the goal: at least 10) and a
final JSON line with the same figures.
"""

from __future__ import annotations

import argparse
import json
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
    parser.add_argument("--episodes", type=int, default=4)
    parser.add_argument("--frames", type=int, default=30, help="frames per episode")
    parser.add_argument("--image-size", default="224", help="W or WxH [px]")
    parser.add_argument("--seed", type=int, default=0)
    parser.add_argument("--keep", type=Path, help="write the datasets here (default: a temporary folder)")
    args = parser.parse_args()

    with tempfile.TemporaryDirectory() as tmp:
        root = args.keep or Path(tmp)
        raw, labelled = root / "raw", root / "labelled"
        cfg = GenConfig(
            towns=[t.strip() for t in args.towns.split(",") if t.strip()],
            episodes=args.episodes,
            frames=args.frames,
            weathers=list(WEATHERS),
            image_size=parse_image_size(args.image_size),
            seed=args.seed,
        )
        t0 = time.perf_counter()
        gen = generate_dataset(cfg, RunOptions(out=raw, progress=False))
        gen_s = time.perf_counter() - t0
        frames = gen["frames"]

        t0 = time.perf_counter()
        lab = label_dataset(raw, labelled, LabelConfig())
        label_s = time.perf_counter() - t0

        t0 = time.perf_counter()
        with LabelledDataset(labelled) as ds:
            for i in range(len(ds)):
                ds.frame(i)
        read_s = time.perf_counter() - t0

    gen_fps, label_fps, read_fps = frames / gen_s, frames / label_s, frames / read_s
    w, h = cfg.image_size
    print(f"raw dataset:  {gen['episodes']} episodes, {frames} frames, {w}x{h}, towns {','.join(cfg.towns)}")
    print(f"generation:   {gen_fps:8.1f} frames/s  ({gen_s:.2f} s)")
    print(f"labelling:    {label_fps:8.1f} frames/s  ({label_s:.2f} s, raw validation included)")
    print(f"reading:      {read_fps:8.1f} frames/s  (LabelledDataset.frame: 4 images decoded + labels)")
    print(f"label / gen:  {label_fps / gen_fps:8.1f}x  (goal: >= 10x)")
    print(f"labels:       {lab['mean_lanes_per_frame']:.1f} lanes/frame, plan {lab['plan_fraction']:.3f}, "
          f"occupied {lab['occupied_fraction']:.3f} of valid points")  # fmt: skip
    report = {"frames": frames, "image_size": [w, h], "gen_fps": round(gen_fps, 2), "label_fps": round(label_fps, 2),
              "read_fps": round(read_fps, 2), "ratio": round(label_fps / gen_fps, 2)}  # fmt: skip
    print(json.dumps(report))


if __name__ == "__main__":
    main()
