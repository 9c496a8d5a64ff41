"""Memory and per-step cost of the two training image caches, side by side on one dataset.

    python benchmarks/image_cache.py runs/ab_lab                      # 800 frames, the small preset's input
    python benchmarks/image_cache.py runs/ab_lab --frames 2000 --batches 50 --batch-size 16

Loads the first ``--frames`` frames of a labelled dataset twice with ``load_frames`` (the
cameras of the dataset, resized to ``--size``): ``decoded`` (pixels kept, as ``php
train`` always did) and ``jpeg`` (the stored bytes kept, decoded per batch). For each it
prints the image bytes held per frame, the load time, and the time to draw ``--batches``
random batches (the decoded cache's draw is an index; the jpeg cache's decodes and
resizes), with the same batches for both; then the projected memory for 100,000 frames and
the draw time as a share of a training step (``--step-s``, the measured ``small`` step
on this 2-core machine). The last line is the same figures as JSON.
"""

from __future__ import annotations

import argparse
import json
import time

import numpy as np
import torch

from php_cli.train.data import load_frames, open_datasets


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("labelled", help="a labelled dataset")
    ap.add_argument("--frames", type=int, default=800)
    ap.add_argument("--size", type=int, nargs=2, default=(128, 128), metavar=("W", "H"))
    ap.add_argument("--batches", type=int, default=30)
    ap.add_argument("--batch-size", type=int, default=16)
    ap.add_argument("--step-s", type=float, default=0.85, help="a training step's time, for the overhead share [s]")
    ap.add_argument("--threads", type=int, default=1, help="torch threads while timing")
    args = ap.parse_args()
    torch.set_num_threads(args.threads)
    datasets = open_datasets([args.labelled])
    cameras = datasets[0].camera_names
    rng = np.random.default_rng(0)
    draws = [torch.from_numpy(rng.integers(0, args.frames, args.batch_size)) for _ in range(args.batches)]
    out: dict[str, dict] = {}
    batches: dict[str, list[torch.Tensor]] = {}
    for mode in ("decoded", "jpeg"):
        t0 = time.perf_counter()
        cache = load_frames(datasets, cameras, tuple(args.size), progress=False, limit=args.frames, image_cache=mode)
        load_s = time.perf_counter() - t0
        nbytes = cache.images.nbytes if mode == "jpeg" else cache.images.numel()
        t0 = time.perf_counter()
        batches[mode] = [cache.batch(idx)[0] for idx in draws]
        draw_s = (time.perf_counter() - t0) / args.batches
        out[mode] = {"bytes_per_frame": nbytes / len(cache), "load_s": load_s, "draw_ms": draw_s * 1e3,
                     "gb_per_100k_frames": nbytes / len(cache) * 1e5 / 1e9}  # fmt: skip
        del cache
    same = all(torch.equal(a, b) for a, b in zip(batches["decoded"], batches["jpeg"], strict=True))
    print(f"{args.frames} frames of {args.labelled}, cameras {','.join(cameras)}, input {args.size[0]}x{args.size[1]}, "
          f"batch {args.batch_size}")  # fmt: skip
    print(f"{'cache':8s} {'bytes/frame':>12s} {'GB/100k frames':>15s} {'load [s]':>9s} {'draw [ms]':>10s}")
    for mode, f in out.items():
        print(f"{mode:8s} {f['bytes_per_frame']:12.0f} {f['gb_per_100k_frames']:15.2f} {f['load_s']:9.1f} "
              f"{f['draw_ms']:10.1f}")  # fmt: skip
    extra = out["jpeg"]["draw_ms"] - out["decoded"]["draw_ms"]
    share = extra / (args.step_s * 1e3)
    print(f"jpeg: {out['decoded']['bytes_per_frame'] / out['jpeg']['bytes_per_frame']:.1f}x less memory, "
          f"+{extra:.1f} ms per batch ({share:.1%} of a {args.step_s} s step); same pixels: {same}")  # fmt: skip
    print(json.dumps({"frames": args.frames, "size": list(args.size), "batch_size": args.batch_size, **out,
                      "extra_ms_per_batch": extra, "step_share": share, "same_pixels": same}))  # fmt: skip


if __name__ == "__main__":
    main()
