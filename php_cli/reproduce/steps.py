"""The reproduction as ``php`` commands, run one after the other, each skipped once it has finished.

Folder layout under ``OUT`` (default ``runs/reproduce``)::

    plan.json                  the Plan (sizes, variants, rows); another plan in the same OUT is refused
    commands.sh                every command as it was run, in order (rerun any one by hand)
    steps/NAME.json            a finished step: its command, its JSON line, its wall time
    data/{raw,lab,val_raw,val_lab}
    train/VARIANT/             php train run folders (best.pt, metrics.jsonl)
    open_loop/VARIANT/         php eval --open-loop of each PHP variant on the held-out frames
    eval/ROW/SUITE/            php eval run folders (summary.json, routes/)
    stills/ROW/                the recorded route where D and e2e differ most
    RESULTS.md, figures/       written by :mod:`php_cli.reproduce.report`

A step is done when ``steps/NAME.json`` exists; it is written only after the command
exited 0. A step that stopped half-way is continued where the command can (``php train
--resume``, ``php eval --resume``) and redone otherwise (``--overwrite``).
"""

from __future__ import annotations

import json
import shlex
import subprocess
import sys
import time
from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path
from typing import TextIO

from php_cli.progress import progress_bar
from php_cli.reproduce.plan import RECIPE_SETTINGS, Plan, Row, Variant

# How the end-to-end baseline is asked of php train (php_cli/model/e2e.py).
E2E_TRAIN_FLAGS = ("--model", "e2e")


class ReproduceError(Exception):
    """An OUT folder that cannot take this plan, or a step that failed (the message names it)."""


@dataclass(frozen=True)
class Step:
    name: str
    argv: tuple[str, ...]  # starts with "php"
    output: Path  # the folder the command writes
    resume: str = "overwrite"  # what an unfinished output gets: overwrite | train | eval

    def command(self) -> list[str]:
        """``argv`` with the flag that continues (or redoes) an output left half-made."""
        argv = list(self.argv)
        if not self.output.exists() or not any(self.output.iterdir()):
            return argv
        if self.resume == "train" and (self.output / "last.pt").exists():
            return [*argv, "--resume"]
        if self.resume == "eval" and (self.output / "run.json").exists():
            return [*argv, "--resume"]
        return [*argv, "--overwrite"]


def data_steps(plan: Plan, out: Path) -> list[Step]:
    s = plan.size
    d = out / "data"
    common = ("--frames", str(s.frames), "--image-size", str(s.image_size), "--workers", str(s.workers),
              "--set", "focus_camera=true")  # fmt: skip
    return [
        Step("data-train", ("php", "gen-data", "--towns", ",".join(s.towns), "--episodes", str(s.episodes),
                            "--seed", str(s.data_seed), *common, "-o", str(d / "raw")), d / "raw"),
        Step("label-train", ("php", "label", str(d / "raw"), "-o", str(d / "lab")), d / "lab"),
        Step("data-val", ("php", "gen-data", "--towns", "city", "--episodes", str(s.val_episodes),
                          "--seed", str(s.val_seed), *common, "-o", str(d / "val_raw")), d / "val_raw"),
        Step("label-val", ("php", "label", str(d / "val_raw"), "-o", str(d / "val_lab")), d / "val_lab"),
    ]  # fmt: skip


def train_step(plan: Plan, v: Variant, out: Path) -> Step:
    s = plan.size
    d = out / "data"
    argv = ["php", "train", str(d / "lab"), "--val", str(d / "val_lab"), "--preset", s.preset,
            "--steps", str(s.steps), "--epoch-size", str(s.epoch_size), "--set", f"val_frames={s.val_frames}",
            "--batch-size", str(s.batch_size), "--lr", str(s.lr), "--warmup-steps", str(s.warmup_steps),
            "--checkpoint-every", "100", "--workers", str(s.workers), "--seed", str(v.seed), "--device", "cpu"]  # fmt: skip
    if v.kind == "e2e":
        argv += E2E_TRAIN_FLAGS
    else:
        for setting in RECIPE_SETTINGS:
            argv += ["--set", setting]
        argv += ["--tgp" if v.tgp else "--no-tgp", "--hef" if v.hef else "--no-hef"]
    run = out / "train" / v.name
    return Step(f"train-{v.name}", (*argv, "-o", str(run)), run, resume="train")


def checkpoint(out: Path, variant: str) -> Path:
    return out / "train" / variant / "best.pt"


def open_loop_step(plan: Plan, v: Variant, out: Path) -> Step:
    target = out / "open_loop" / v.name
    argv = ["php", "eval", "--open-loop", str(out / "data" / "val_lab"), "--checkpoint", str(checkpoint(out, v.name)),
            "--device", "cpu", "-o", str(target)]  # fmt: skip
    if plan.size.open_loop_frames:
        argv[4:4] = ["--frames", str(plan.size.open_loop_frames)]
    return Step(f"open-loop-{v.name}", tuple(argv), target)


def eval_argv(plan: Plan, row: Row, suite: str, out: Path, target: Path, routes: str | None = None) -> list[str]:
    s = plan.size
    argv = ["php", "eval", "--agent", row.agent, "--suite", suite, "--timeout-per-m", str(s.timeout_per_m),
            "--workers", str(s.workers)]  # fmt: skip
    if row.variant is not None:
        argv += ["--checkpoint", str(checkpoint(out, row.variant)), "--device", "cpu"]
    if not row.dlf:
        argv.append("--no-dlf")
    if routes or s.routes:
        argv += ["--routes", routes or f"0:{s.routes}"]
    return [*argv, "-o", str(target)]


def eval_step(plan: Plan, row: Row, suite: str, out: Path) -> Step:
    target = out / "eval" / row.key / suite
    return Step(f"eval-{row.key}-{suite}", tuple(eval_argv(plan, row, suite, out, target)), target, resume="eval")


def all_steps(plan: Plan, out: Path) -> list[Step]:
    """Every step of the plan, in the order they run (data, training, open loop, closed loop)."""
    steps = data_steps(plan, out)
    steps += [train_step(plan, v, out) for v in plan.variants]
    steps += [open_loop_step(plan, v, out) for v in plan.variants if v.kind == "php"]
    steps += [eval_step(plan, row, suite, out) for suite in plan.suites for row in plan.rows]
    return steps


STILLS_SUITE = "short"
STILLS_ROWS = ("D-s1", "e2e-s1")  # the two rows whose videos the figure of stills sets side by side


def stills_route(out: Path) -> int | None:
    """The route of ``short`` where the two STILLS_ROWS' driving scores differ most (None: not both driven)."""
    per_route = []
    for key in STILLS_ROWS:
        try:
            doc = json.loads((out / "eval" / key / STILLS_SUITE / "summary.json").read_text())
        except (OSError, ValueError):
            return None
        per_route.append({r["index"]: r["DS"] for r in doc.get("per_route", [])})
    common = sorted(set(per_route[0]) & set(per_route[1]))
    if not common:
        return None
    return max(common, key=lambda i: (abs(per_route[0][i] - per_route[1][i]), -i))


def stills_steps(plan: Plan, out: Path) -> list[Step]:
    """Record that route for both rows (``php eval --record``); nothing when the plan has no stills."""
    k = stills_route(out) if plan.size.stills else None
    if k is None:
        return []
    rows = {r.key: r for r in plan.rows}
    steps = []
    for key in STILLS_ROWS:
        target = out / "stills" / key
        argv = eval_argv(plan, rows[key], STILLS_SUITE, out, target, routes=f"{k}:{k + 1}")
        steps.append(Step(f"stills-{key}", (*argv[:-2], "--record", *argv[-2:]), target, resume="eval"))
    return steps


def check_plan_file(plan: Plan, out: Path) -> None:
    """Write OUT/plan.json, or refuse an OUT made for another plan (a ReproduceError)."""
    path = out / "plan.json"
    want = plan.to_dict()
    if path.exists():
        try:
            have = json.loads(path.read_text())
        except (OSError, ValueError) as e:
            raise ReproduceError(f"{path}: not a readable plan ({e})") from None
        if have != json.loads(json.dumps(want)):
            size = have.get("size", {}).get("name", "?") if isinstance(have, dict) else "?"
            raise ReproduceError(f"{path}: made for another plan (size {size!r}, this run: {plan.size.name!r}); "
                                 "use another -o")  # fmt: skip
        return
    out.mkdir(parents=True, exist_ok=True)
    path.write_text(json.dumps(want, indent=2) + "\n")


def run_command(argv: list[str], log: TextIO) -> str:
    """Run a ``php ...`` argv with this interpreter; its stdout (the JSON line), or a ReproduceError."""
    exe = [sys.executable, "-m", "php_cli", *argv[1:]]
    proc = subprocess.run(exe, stdout=subprocess.PIPE, stderr=log, text=True)
    if proc.returncode != 0:
        raise ReproduceError(f"{shlex.join(argv)}: exit code {proc.returncode} (its messages are above)")
    return proc.stdout


def run_in_process(argv: list[str], log: TextIO) -> str:
    """Run a ``php ...`` argv in this process (no interpreter start, towns built once); its stdout."""
    import contextlib
    import io

    import click

    from php_cli.cli.main import cli

    out = io.StringIO()
    with contextlib.redirect_stdout(out):
        try:
            cli.main(args=argv[1:], prog_name="php", standalone_mode=False)
            code = 0
        except SystemExit as e:
            code = e.code if isinstance(e.code, int) else (0 if e.code is None else 1)
        except click.ClickException as e:
            e.show()
            code = e.exit_code
    if code != 0:
        raise ReproduceError(f"{shlex.join(argv)}: exit code {code} (its messages are above)")
    return out.getvalue()


def run_steps(
    steps: list[Step], out: Path, *, log: TextIO | None = None, runner: Callable[[list[str], TextIO], str] = run_command
) -> dict[str, int]:
    """Run every step that has not finished; counts of ``ran`` and ``skipped`` steps."""
    log = sys.stderr if log is None else log
    marks = out / "steps"
    marks.mkdir(parents=True, exist_ok=True)
    counts = {"ran": 0, "skipped": 0}
    with progress_bar(len(steps), "reproduce", "step", stream=log) as bar:
        for step in steps:
            mark = marks / f"{step.name}.json"
            if mark.exists():
                counts["skipped"] += 1
                bar.update(1)
                continue
            argv = step.command()
            with open(out / "commands.sh", "a") as f:
                f.write(shlex.join(argv) + "\n")
            t0 = time.perf_counter()
            stdout = runner(argv, log)
            lines = [line for line in stdout.splitlines() if line.strip()]
            try:
                result = json.loads(lines[-1]) if lines else None
            except ValueError:
                result = lines[-1]
            doc = {"step": step.name, "command": argv, "result": result, "wall_s": round(time.perf_counter() - t0, 1),
                   "finished": time.strftime("%Y-%m-%dT%H:%M:%S")}  # fmt: skip
            tmp = mark.with_suffix(".tmp")
            tmp.write_text(json.dumps(doc, indent=2) + "\n")
            tmp.replace(mark)
            counts["ran"] += 1
            bar.update(1)
    return counts
