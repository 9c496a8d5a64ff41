"""A two-route suite file cut from the shipped ``short`` suite (its two shortest routes), for fast runs."""

from __future__ import annotations

import json
from pathlib import Path

from php_cli.evaluate.suites import builtin_path


def write_tiny_suite(path: Path, n: int = 2) -> Path:
    data = json.loads(builtin_path("short").read_text())
    data["name"] = "tiny"
    data["routes"] = sorted(data["routes"], key=lambda r: r["length_m"])[:n]
    Path(path).write_text(json.dumps(data))
    return Path(path)
