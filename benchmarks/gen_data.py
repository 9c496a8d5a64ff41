"""Where raw-data generation spends its time, on one process.

    python benchmarks/gen_data.py                       # php gen-data's default: 9 episodes x 20 frames, 224x224
    python benchmarks/gen_data.py --towns city --episodes 2 --frames 40

By default the work plan is ``php gen-data``'s own default (every training town, one
episode each, 20 frames, all 13 weathers). Generates episodes with
``php_cli.gen.episode.generate_episode`` (the code ``php gen-data`` runs), writes them
with ``DatasetWriter`` to a temporary folder and prints: frames per second of the whole
generation; per recorded frame the time of simulating (the physics steps between two
frames, the scene-state snapshot and a share of the episode's setup), of rendering the
four views (each episode's first frame, which fills the render caches, included), of
encoding them and of writing; the render-to-simulation ratio and the time per view.
The last line is a one-line summary.
"""

from __future__ import annotations

import argparse
import tempfile
import time
from collections import defaultdict
from pathlib import Path

from php_cli.dataset.writer import DatasetWriter
from php_cli.gen.config import GenConfig, parse_image_size
from php_cli.gen.episode import generate_episode, work_plan
from php_cli.gen.run import KEY_FIELDS, RunOptions, dataset_info
from php_cli.gen.schema import RAW_FRAME_SCHEMA
from php_cli.sensors.weather import WEATHERS
from php_cli.world.towns import train_towns


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    defaults = GenConfig()
    parser.add_argument("--towns", default=",".join(train_towns()), help="comma-separated towns [all training towns]")
    parser.add_argument("--episodes", type=int, default=defaults.episodes)
    parser.add_argument("--frames", type=int, default=defaults.frames)
    parser.add_argument("--image-size", default="224")
    parser.add_argument("--seed", type=int, default=0)
    args = parser.parse_args()

    cfg = GenConfig(
        towns=args.towns.split(","),
        episodes=args.episodes,
        frames=args.frames,
        weathers=list(WEATHERS),
        image_size=parse_image_size(args.image_size),
        seed=args.seed,
    )
    cfg.check()
    totals: dict[str, float] = defaultdict(float)
    frames = steps = 0
    start = time.perf_counter()
    with tempfile.TemporaryDirectory() as tmp:
        out = Path(tmp) / "raw"
        writer = DatasetWriter(out, "raw", RAW_FRAME_SCHEMA, dataset_info(cfg, RunOptions(out)), key_fields=KEY_FIELDS)
        for unit in work_plan(cfg):
            result = generate_episode(unit, cfg)
            for stage, seconds in result.timings.items():
                totals[stage] += seconds
            steps += result.steps
            if result.table is not None:
                t0 = time.perf_counter()
                writer.write_episode(result.key, result.table)
                totals["write"] += time.perf_counter() - t0
                frames += result.frames
            print(f"  {unit.town:<16} seed {unit.seed:<4} {unit.weather:<15} {result.frames:3d} frames "
                  f"{result.steps:4d} steps", flush=True)  # fmt: skip
        t0 = time.perf_counter()
        writer.finalize()
        totals["write"] += time.perf_counter() - t0
        size = sum(p.stat().st_size for p in (out / "data").glob("*.parquet"))
    wall = time.perf_counter() - start

    per_step = totals["simulate"] / max(steps, 1)
    stepping = 1e3 * (per_step * cfg.steps_per_frame + totals["scene"] / frames)  # steps and snapshot [ms]
    setup = 1e3 * totals["setup"] / frames  # each episode's setup, spread over its frames [ms]
    ms = {
        "simulate": stepping + setup,
        "render": 1e3 * totals["render"] / frames,
        "encode": 1e3 * totals["encode"] / frames,
        "write": 1e3 * (totals["write"] + totals["table"] + totals["sensors"]) / frames,
    }
    views = 4
    episodes = max(len(work_plan(cfg)), 1)
    print(f"episodes {cfg.episodes}, frames {frames}, physics steps {steps} (dt {cfg.dt} s), "
          f"images {cfg.image_size[0]}x{cfg.image_size[1]} x {views}, {size / frames / 1e3:.1f} kB per frame on disk")  # fmt: skip
    print(f"whole generation: {frames / wall:.2f} frames/s ({wall:.2f} s wall, setup and warm-up/tail steps included)")
    print(f"per physics step: {1e3 * per_step:.2f} ms")
    print("per recorded frame: " + ", ".join(f"{k} {v:.1f} ms" for k, v in ms.items())
          + " (write: table, IMU/GPS and Parquet)")  # fmt: skip
    print(f"  simulate = {cfg.steps_per_frame} physics steps and the scene-state snapshot {stepping:.1f} ms + a share of "
          f"the episode's setup (town, route, traffic; {1e3 * totals['setup'] / episodes:.1f} ms per episode) "
          f"{setup:.1f} ms")  # fmt: skip
    ratio = ms["render"] / ms["simulate"]
    print(f"render / simulate per recorded frame: {ratio:.2f}; {ms['render'] / views:.2f} ms per view")
    rest = 1e3 * (totals["render"] - totals["render_first"]) / max(frames - episodes, 1)
    print(f"  render = each episode's first frame (render caches filling) {1e3 * totals['render_first'] / episodes:.1f} ms,"
          f" later frames {rest:.1f} ms ({rest / views:.2f} ms per view, {rest / stepping:.2f}x the steps and snapshot)")  # fmt: skip
    print(f"SUMMARY gen-data: {frames / wall:.1f} frames/s; per frame simulate {ms['simulate']:.1f} ms, "
          f"render {ms['render']:.1f} ms ({ms['render'] / views:.1f} ms/view, {ratio:.2f}x simulate), "
          f"encode {ms['encode']:.1f} ms, write {ms['write']:.1f} ms")  # fmt: skip


if __name__ == "__main__":
    main()
