"""Where raw-data generation spends its time, on one process; and the README's main job, timed whole.

    nice -n 15 python benchmarks/gen_data.py               # php gen-data's default: 9 episodes x 20 frames, 224x224
    nice -n 15 python benchmarks/gen_data.py --towns city --episodes 2 --frames 40
    nice -n 15 python benchmarks/gen_data.py --main-job    # `php gen-data -o raw | php label - -o labelled`, wall

By default the work plan is ``php gen-data``'s own default (every training town, one
episode each, 20 frames, all 13 weathers). Generates episodes with
``php_cli.gen.episode.generate_episode`` (the code ``php gen-data`` runs), writes them
with ``DatasetWriter`` to a temporary folder and prints: frames per second of the whole
generation (wall and this process's CPU time); per recorded frame the time of simulating
(every physics step of the episode spread over its recorded frames: the warm-up before
the first frame, the steps between frames and the plan tail after the last one, which
lets the expert's future path be known; plus the scene-state snapshot and a share of the
episode's setup), of rendering the four views (each episode's first frame, which fills the
render caches, included), of encoding them and of writing; the render-to-simulation ratio
and the time per view. The last line is a one-line summary.

``--main-job`` instead runs the README's first command's main job as two processes in a
pipe, into a temporary folder, and prints each one's wall time (interpreter start and
imports included) and the seconds its JSON summary reports.

Stage times are wall-clock: on a machine loaded by other work they stretch, and the
ratios between stages measured in one run are the figures to compare.
"""

from __future__ import annotations

import argparse
import json
import os
import subprocess
import sys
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
    parser.add_argument("--main-job", action="store_true", help="time `php gen-data -o raw | php label - -o labelled`")
    args = parser.parse_args()
    if args.main_job:
        main_job()
        return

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
    frames = steps = warm_steps = span_steps = 0
    start, cpu_start = time.perf_counter(), time.process_time()
    with tempfile.TemporaryDirectory() as tmp:
        out = Path(tmp) / "raw"
        writer = DatasetWriter(out, "raw", RAW_FRAME_SCHEMA, dataset_info(cfg, RunOptions(out)), key_fields=KEY_FIELDS)
        for unit in work_plan(cfg):
            result = generate_episode(unit, cfg)
            for stage, seconds in result.timings.items():
                totals[stage] += seconds
            steps += result.steps
            if result.frames:
                warm_steps += cfg.warmup_steps
                span_steps += cfg.steps_per_frame * (result.frames - 1) + 1  # up to the step after the last frame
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
    wall, cpu = time.perf_counter() - start, time.process_time() - cpu_start

    per_step = totals["simulate"] / max(steps, 1)
    stepping = 1e3 * (totals["simulate"] + totals["scene"]) / frames  # every physics step and the snapshot [ms]
    setup = 1e3 * totals["setup"] / frames  # each episode's setup, spread over its frames [ms]
    tail_steps = steps - warm_steps - span_steps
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
    print(f"whole generation: {frames / wall:.2f} frames/s ({wall:.2f} s wall, {cpu:.2f} s CPU of this process, "
          f"load average {os.getloadavg()[0]:.1f})")  # fmt: skip
    print(f"per physics step: {1e3 * per_step:.2f} ms; {steps / frames:.2f} steps per recorded frame = warm-up "
          f"{warm_steps / frames:.2f} + between frames {span_steps / frames:.2f} + plan tail {tail_steps / frames:.2f}")  # fmt: skip
    print("per recorded frame: " + ", ".join(f"{k} {v:.1f} ms" for k, v in ms.items())
          + " (write: table, IMU/GPS and Parquet)")  # fmt: skip
    print(f"  simulate = {steps / frames:.2f} physics steps and the scene-state snapshot {stepping:.1f} ms + a share "
          f"of the episode's setup (town, route, traffic; {1e3 * totals['setup'] / episodes:.1f} ms per episode) "
          f"{setup:.1f} ms")  # fmt: skip
    ratio = ms["render"] / ms["simulate"]
    print(f"render / simulate per recorded frame: {ratio:.2f}; {ms['render'] / views:.2f} ms per view")
    rest = 1e3 * (totals["render"] - totals["render_first"]) / max(frames - episodes, 1)
    print(f"  render = each episode's first frame (render caches filling) {1e3 * totals['render_first'] / episodes:.1f} ms,"
          f" later frames {rest:.1f} ms ({rest / views:.2f} ms per view, {rest / stepping:.2f}x the steps and snapshot)")  # fmt: skip
    print(f"SUMMARY gen-data: {frames / wall:.1f} frames/s; per frame simulate {ms['simulate']:.1f} ms, "
          f"render {ms['render']:.1f} ms ({ms['render'] / views:.1f} ms/view, {ratio:.2f}x simulate), "
          f"encode {ms['encode']:.1f} ms, write {ms['write']:.1f} ms")  # fmt: skip


def main_job() -> None:
    """Wall time of ``php gen-data -o raw | php label - -o labelled`` (defaults), each side of the pipe."""
    php = [sys.executable, "-m", "php_cli"]
    with tempfile.TemporaryDirectory() as tmp:
        raw, labelled = Path(tmp) / "raw", Path(tmp) / "labelled"
        t0 = time.perf_counter()
        gen = subprocess.Popen([*php, "gen-data", "-o", str(raw)], stdout=subprocess.PIPE, stderr=subprocess.DEVNULL)
        label = subprocess.Popen([*php, "label", "-", "-o", str(labelled)], stdin=gen.stdout, stdout=subprocess.PIPE,
                                 stderr=subprocess.DEVNULL)  # fmt: skip
        gen.stdout.close()
        gen.wait()
        t_gen = time.perf_counter() - t0
        out, _ = label.communicate()
        t_all = time.perf_counter() - t0
        if gen.returncode or label.returncode:
            raise SystemExit(f"main job failed: gen-data exit {gen.returncode}, label exit {label.returncode}")
        summary = json.loads(out.decode().splitlines()[-1])
    print(
        f"php gen-data -o raw: {summary['frames']} frames, {t_gen:.2f} s wall (interpreter start and imports included)"
    )
    print(f"php label - -o labelled: done {t_all - t_gen:.2f} s after gen-data ended; its summary: "
          f"{summary['seconds']:.2f} s of labelling")  # fmt: skip
    print(f"SUMMARY main job: {t_all:.2f} s wall for both (load average {os.getloadavg()[0]:.1f})")


if __name__ == "__main__":
    main()
