"""``php eval``: closed-loop driving over a route suite (DS / RC / IS), merging slices, open loop."""

from __future__ import annotations

import shutil
from pathlib import Path
from typing import Any

import click

from php_cli.cli.common import (
    AtLeast,
    BadInput,
    OpenUnit,
    device_option,
    echo_warnings,
    emit,
    names_from_stdin,
    output_option,
    overwrite_option,
    resume_option,
    workers_option,
)
from php_cli.cli.config import config_options, resolve_config
from php_cli.dataset.format import DatasetError, atomic_write_json
from php_cli.drive.agents import AGENT_KINDS, NETWORK_AGENTS
from php_cli.evaluate import closed_loop as cl
from php_cli.evaluate import run_folder as rf
from php_cli.evaluate.run_folder import RunFolderError
from php_cli.evaluate.suites import SuiteError, load_suite
from php_cli.model.shipped import default_checkpoint


def _checkpoint_path(value: str) -> str:
    return names_from_stdin("best", "a checkpoint path", "php train")[0] if value == "-" else value


def run_merge(dirs: tuple[str, ...], output: str | None, overwrite: bool) -> None:
    if not output:
        raise BadInput("--merge: name the merged run's folder with -o/--output")
    if len(dirs) < 1:
        raise BadInput("--merge: name the run folders to join (php eval --merge OUT1 OUT2 -o OUT)")
    out = Path(output)
    try:
        summary = rf.merge_runs([Path(d) for d in dirs], out, overwrite)
    except RunFolderError as e:
        raise BadInput(str(e)) from None
    click.echo(rf.table(summary, f"merged {len(dirs)} runs: {summary['suite']['name']}"), err=True)
    emit(rf.result_line(out, summary))


OPEN_LOOP_REPORT = "open_loop.json"


def run_open_loop_cli(
    labelled: str,
    checkpoint: str | None,
    device: str,
    frames: int | None,
    min_score: float | None = None,
    output: str | None = None,
    overwrite: bool = False,
) -> None:
    """The open-loop metrics on stderr (a table) and stdout (a JSON line); with ``output``, also
    written to OUTPUT/open_loop.json (the line then starts with ``out`` and ``report``)."""
    from php_cli.evaluate.open_loop import format_table, run_open_loop
    from php_cli.label.reader import LabelledDataset
    from php_cli.model.checkpoint import load_checkpoint
    from php_cli.model.inference import Predictor, model_kind

    out = Path(output) if output else None
    if out is not None and out.exists() and not out.is_dir():
        raise BadInput(f"-o/--output {out}: exists and is not a folder")
    if out is not None and not rf.is_empty(out) and not overwrite:
        raise BadInput(f"{out}: not empty; use --overwrite to replace it")
    try:
        path = _checkpoint_path(default_checkpoint(checkpoint))
        state = load_checkpoint(path)
        if model_kind(state) == "e2e":
            raise BadInput(f"{path}: holds an e2e network (model.kind = e2e); --open-loop measures a php network's "
                           "perception (an e2e run's waypoint L1 / ADE / FDE are its php train --val validation, "
                           "RUN/metrics.jsonl)")  # fmt: skip
        predictor = Predictor.from_state(state, path, device=device, min_score=min_score)
        dataset = LabelledDataset(labelled)
        result = run_open_loop(predictor, dataset, frames=frames)
    except DatasetError as e:
        raise BadInput(str(e)) from None
    click.echo(format_table(result), err=True)
    if out is not None:
        report = out / OPEN_LOOP_REPORT
        try:
            if overwrite and out.exists():
                shutil.rmtree(out)
            out.mkdir(parents=True, exist_ok=True)
            atomic_write_json(report, result)
        except OSError as e:
            raise BadInput(f"{e.filename or out}: cannot write the report ({e.strerror or e})") from None
        result = {"out": str(out), "report": str(report), **result}
    emit(result)


@click.command(name="eval")
@click.argument("merge_dirs", nargs=-1, type=str, metavar="[RUN]...")
@click.option(
    "--agent",
    "agent_kind",
    type=str,
    default=None,
    metavar="php|e2e|privileged|autopilot",
    help="Who drives: the network (php), the end-to-end baseline's waypoints (e2e, php train --model e2e), the "
    "ground-truth double-edge (privileged), the expert (autopilot).  [required but with --open-loop or --merge]",
)
@click.option("--checkpoint", type=str, default=None, show_default=False,
              help="The php or e2e agent's (and --open-loop's) checkpoint; - reads php train's line. [default "
              "for php and --open-loop: the shipped model, models/php-small.pt; e2e: required]")  # fmt: skip
@click.option("--suite", type=str, default=None, help="Route suite: short, long, routes42, town01, or a suite JSON file.  "
              "[required but with --open-loop or --merge]")  # fmt: skip
@output_option(required=False, what="run folder", help=f"The run folder (--open-loop: {OPEN_LOOP_REPORT} goes there).")
@click.option("--routes", "routes_slice", type=str, default=None, help="Evaluate only routes i:j of the suite.")
@click.option("--record", is_flag=True, help="Write OUT/videos/NNN.mp4 per route.")
@click.option(
    "--agent-hz", type=float, default=None, help="Agent steps per simulated second (default: every 0.1 s physics step)."
)
@click.option("--no-dlf", is_flag=True, help="Interpreter without double-edge late fusion (Table IV row C).")
@device_option("the php agent's (and --open-loop's) network")
@click.option("--merge", is_flag=True, help="Join the run folders RUN... (slices of one suite) into -o OUT.")
@click.option(
    "--open-loop",
    "open_loop",
    type=str,
    default=None,
    metavar="LABELLED",
    help="Open-loop perception metrics of --checkpoint on a labelled dataset instead.",
)
@click.option("--frames", type=AtLeast(1), default=None, help="--open-loop: frames spread over the dataset.")
@click.option(
    "--min-score",
    type=OpenUnit(),
    default=None,
    help="php agent and --open-loop: existence score from which a predicted lane counts (default: the "
    "checkpoint's model.min_score; --open-loop on a validation set prints the cut-off of the best F1).",
)
@click.option(
    "--plan-fallback",
    type=OpenUnit(),
    default=None,
    help="php agent: when the predicted plan = 1 points chain to one point or none, read plan again as "
    "plan probability >= this (default: off, the paper's interpreter; see docs/deviations.md).",
)
@config_options(cl.EvalConfig, only=("timeout_per_m", "pedestrians"))
@workers_option
@resume_option
@overwrite_option
@click.pass_context
def eval_cmd(ctx: click.Context, merge_dirs: tuple[str, ...], agent_kind: str, checkpoint: str | None,
             suite: str | None, output: str | None, routes_slice: str | None, record: bool, agent_hz: float | None,
             no_dlf: bool, device: str, merge: bool, open_loop: str | None, frames: int | None,
             min_score: float | None, plan_fallback: float | None, workers: int, resume: bool, overwrite: bool,
             **params: Any) -> None:  # fmt: skip
    """Drive an agent over a route suite and score it by the CARLA leaderboard 1.0 rules.

    Writes OUT/run.json (agent, suite, config), OUT/routes/NNN.json per route (outcome,
    every infraction with time and place, latency per stage), OUT/summary.json (suite
    DS / RC / IS, per town, infractions, latency) and OUT/summary.png (routes coloured by
    DS, infractions marked); prints a table on stderr and one JSON line on stdout.
    --routes i:j drives a slice, --merge joins slices; --resume skips finished routes.

    \b
    Example:
      php eval --agent autopilot --suite short -o runs/eval-autopilot
      php eval --agent php --checkpoint runs/model/best.pt --suite short -o runs/eval-php --workers 2
      php eval --agent privileged --suite routes42 --routes 0:63 -o part1
      php eval --merge part1 part2 -o routes42-all
      php eval --agent e2e --checkpoint runs/e2e/best.pt --suite short -o runs/eval-e2e
      php eval --open-loop labelled --checkpoint runs/model/best.pt -o runs/open-loop

    --open-loop measures a php network's perception; an e2e checkpoint is refused there
    (its waypoint L1 / ADE / FDE are its run's --val validation, RUN/metrics.jsonl).
    """
    with echo_warnings():
        if open_loop is not None:
            return run_open_loop_cli(open_loop, checkpoint, device, frames, min_score, output, overwrite)
        if merge:
            return run_merge(merge_dirs, output, overwrite)
        if merge_dirs:
            raise BadInput(f"unexpected argument {merge_dirs[0]!r} (run folders go with --merge)")
        _closed_loop(ctx, agent_kind, checkpoint, suite, output, routes_slice, record, agent_hz, no_dlf, device,
                     min_score, plan_fallback, workers, resume, overwrite, params)  # fmt: skip


def _closed_loop(ctx, agent_kind, checkpoint, suite_name, output, routes_slice, record, agent_hz, no_dlf, device,
                 min_score, plan_fallback, workers, resume, overwrite, params) -> None:  # fmt: skip
    if agent_kind not in AGENT_KINDS:
        what = "missing" if agent_kind is None else f"unknown agent {agent_kind!r}"
        raise BadInput(f"--agent: {what}; choose one of {', '.join(AGENT_KINDS)}")
    if agent_hz is not None and not agent_hz > 0:
        raise BadInput(f"--agent-hz: must be positive, not {agent_hz}")
    if not suite_name:
        raise BadInput("--suite: missing; name a suite (short, long, routes42, town01) or a suite file")
    if not output:
        raise BadInput("-o/--output: missing; name the run folder")
    if resume and overwrite:
        raise BadInput("--resume and --overwrite: choose one")
    config = resolve_config(cl.EvalConfig, params, ctx)
    try:
        suite = load_suite(suite_name)
    except SuiteError as e:
        raise BadInput(str(e)) from None
    try:
        indices = cl.parse_slice(routes_slice, len(suite.routes)) if routes_slice else list(range(len(suite.routes)))
    except ValueError as e:
        raise BadInput(str(e)) from None
    ckpt_id = state = None
    if agent_kind == "e2e" and not checkpoint:
        raise BadInput("--checkpoint: the e2e agent needs one (php train --model e2e writes it); no e2e model ships")
    if agent_kind in NETWORK_AGENTS:
        try:  # read once: a missing, truncated or foreign file fails here, before anything is written
            checkpoint = _checkpoint_path(default_checkpoint(checkpoint))
            state, ckpt_id = rf.read_checkpoint(checkpoint)
        except DatasetError as e:
            raise BadInput(str(e)) from None
    elif checkpoint:
        raise BadInput(f"--checkpoint: only the php and e2e agents take one, not {agent_kind}")
    if agent_kind != "php" and (min_score is not None or plan_fallback is not None):
        flag = "--min-score" if min_score is not None else "--plan-fallback"
        raise BadInput(f"{flag}: only the php agent takes one, not {agent_kind}")
    spec = cl.AgentSpec(kind=agent_kind, checkpoint=checkpoint, device=device, hz=agent_hz, dlf=not no_dlf,
                        min_score=min_score, plan_fallback=plan_fallback or 0.0)  # fmt: skip
    identity = rf.run_identity(suite, spec, config, ckpt_id)
    out = Path(output)
    try:
        replace = rf.check_output(out, identity, resume, overwrite)
    except RunFolderError as e:
        raise BadInput(str(e)) from None
    try:
        agent = spec.make(state)
    except (DatasetError, ValueError) as e:  # a checkpoint the agent cannot use, or no such agent here
        raise BadInput(str(e)) from None
    try:
        rf.start_run(out, identity, replace)
    except OSError as e:  # what check_output_place cannot foresee (a full disk, a read-only file system)
        raise BadInput(f"{e.filename or out}: cannot write the run folder ({e.strerror or e})") from None
    click.echo(f"eval: {agent_kind} on {suite.name} v{suite.version}, {len(indices)} routes -> {out}", err=True)
    cl.evaluate(suite, indices, out, spec=spec, config=config, agent=agent if workers == 1 else None,
                workers=workers, record=record)  # fmt: skip
    summary = rf.write_summary(out, identity, rf.load_records(out))
    click.echo(rf.table(summary, f"{agent_kind} on {suite.name} (v{suite.version})"), err=True)
    emit(rf.result_line(out, summary))
