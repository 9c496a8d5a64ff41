"""``python -m php_cli.reproduce [--quick] [-o DIR] [--dry-run]`` (what examples/reproduce.sh runs)."""

from __future__ import annotations

import json
import shlex
import sys
from pathlib import Path

import click

from php_cli.reproduce.plan import FULL, QUICK, make_plan
from php_cli.reproduce.report import write_results
from php_cli.reproduce.steps import (
    ReproduceError,
    all_steps,
    check_plan_file,
    run_command,
    run_in_process,
    run_steps,
    stills_steps,
)


@click.command(context_settings={"help_option_names": ["-h", "--help"]})
@click.option("--quick", is_flag=True, help="A toy size that runs end to end in minutes (plumbing, not results).")
@click.option("-o", "--output", "out", type=click.Path(file_okay=False, path_type=Path),
              default=Path("runs/reproduce"), show_default=True, help="Where everything goes.")  # fmt: skip
@click.option("--dry-run", is_flag=True, help="Print the commands that would run, one per line, and stop.")
def main(quick: bool, out: Path, dry_run: bool) -> None:
    """Reproduce the paper's comparison: data, training of every variant (Table IV's A, B, D and the
    end-to-end baseline e2e, D and e2e with two seeds), the open-loop metrics, every agent on the
    suites town01, short, long and routes42, then OUT/RESULTS.md and OUT/figures.

    Every step is skipped when its output is complete (OUT/steps/NAME.json), continued when it can be
    (training, route suites), so rerunning the command after a stop picks up where it was.
    """
    plan = make_plan(QUICK if quick else FULL)
    steps = all_steps(plan, out)
    if dry_run:
        for step in steps:
            click.echo(shlex.join(step.command()))
        return
    try:
        check_plan_file(plan, out)
        runner = run_in_process if plan.size.in_process else run_command
        counts = run_steps(steps, out, runner=runner)
        extra = run_steps(stills_steps(plan, out), out, runner=runner)
        counts = {k: counts[k] + extra[k] for k in counts}
    except ReproduceError as e:
        click.echo(f"Error: {e}", err=True)
        sys.exit(2)
    path = write_results(out)
    click.echo(json.dumps({"out": str(out), "results": str(path), **counts}))


if __name__ == "__main__":
    main()
