"""Shared CLI pieces: the bad-input error (exit 2), JSON output, recurring options."""

from __future__ import annotations

import json
import sys
from typing import Any

import click


class BadInput(click.ClickException):
    """Bad usage or bad input: one line ``Error: ...`` on stderr, exit code 2."""

    exit_code = 2


def emit(obj: Any) -> None:
    """One JSON line on stdout (results go to stdout, everything else to stderr)."""
    sys.stdout.write(json.dumps(obj, sort_keys=False) + "\n")
    sys.stdout.flush()


def parse_list(value: str | None) -> list[str]:
    """``"a,b, c"`` -> ``["a", "b", "c"]``; empty or None -> ``[]``."""
    if not value:
        return []
    return [v.strip() for v in value.split(",") if v.strip()]


seed_option = click.option("--seed", type=int, default=0, show_default=True, help="Base random seed.")
overwrite_option = click.option("--overwrite", is_flag=True, help="Replace a non-empty output folder.")
resume_option = click.option("--resume", is_flag=True, help="Continue a run that stopped; keep what it finished.")
workers_option = click.option("--workers", type=click.IntRange(min=1), default=1, show_default=True,
                              help="Worker processes.")
