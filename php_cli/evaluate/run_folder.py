"""A ``php eval`` run folder: the route records first, every figure derived from them.

As in the CARLA leaderboard's statistics manager, each finished route leaves one record
and the suite's figures are computed from the records alone, so that slices of a suite run
on other machines merge into the same summary. A run folder holds:

- ``run.json``: the run's identity (:func:`run_identity`: suite, agent, checkpoint, config),
  which ``--resume`` and ``--merge`` compare (:func:`comparable`);
- ``routes/NNN.json``: one record per finished route (:func:`write_record`, :func:`load_records`);
- ``summary.json`` and ``summary.png``: the figures of the records
  (:func:`php_cli.evaluate.scoring.summarise`, :func:`write_summary`), and :func:`table`, the
  text of them that ``php eval`` prints.

Every file goes through :func:`php_cli.dataset.format.atomic_write_json`. A folder that
cannot be used as asked is a :class:`RunFolderError`, one line naming the file.
"""

from __future__ import annotations

import hashlib
import json
import shutil
from collections.abc import Sequence
from dataclasses import asdict
from pathlib import Path
from typing import Any

from php_cli.dataset.format import atomic_write_json
from php_cli.evaluate.scoring import COUNTED_KINDS, summarise

RUN_FORMAT = "php-eval-run"
ROUTE_FORMAT = "php-eval-route"
FORMAT_VERSION = 1
SUMMARY_KEYS = ("DS", "RC", "IS", "routes", "suite_routes", "complete")  # first in summary.json and the JSON line


class RunFolderError(ValueError):
    """A run folder that cannot be used as asked (another run, a damaged record, an occupied output)."""


# -- identity -------------------------------------------------------------------------


def read_checkpoint(path: str) -> tuple[dict[str, Any], dict[str, Any]]:
    """The php agent's checkpoint, read once: its dict (``load_checkpoint``'s checks; CheckpointError)
    and its identity (resolved path, size in bytes, the first 16 hex digits of its SHA-256)."""
    from php_cli.model.checkpoint import checkpoint_from_bytes, read_checkpoint_bytes  # torch, for the php agent only

    data = read_checkpoint_bytes(path)
    identity = {"path": str(Path(path).resolve()), "bytes": len(data), "sha256": hashlib.sha256(data).hexdigest()[:16]}
    return checkpoint_from_bytes(data, path), identity


def run_identity(suite: Any, agent: Any, config: Any, checkpoint_id: dict | None) -> dict[str, Any]:
    """``run.json``: what every slice of one evaluation shares.

    :param suite: a :class:`~php_cli.evaluate.suites.Suite`
    :param agent: the ``AgentSpec`` (a dataclass) that drives
    :param config: the ``EvalConfig``
    :param checkpoint_id: :func:`read_checkpoint`'s identity, None for an agent without one
    """
    return {"format": RUN_FORMAT, "format_version": FORMAT_VERSION, "suite": suite.identity(),
            "agent": asdict(agent), "checkpoint": checkpoint_id, "config": config.to_dict()}  # fmt: skip


def comparable(run: dict[str, Any]) -> dict[str, Any]:
    """What two slices of one evaluation share (the suite's source path and the checkpoint's path
    may differ between machines, and so may the device)."""
    suite = {k: v for k, v in run["suite"].items() if k != "source"}
    ckpt = {k: v for k, v in (run.get("checkpoint") or {}).items() if k != "path"}
    agent = {k: v for k, v in run["agent"].items() if k not in ("checkpoint", "device")}
    return {"suite": suite, "agent": agent, "checkpoint": ckpt, "config": run["config"]}


def read_run(out: Path) -> dict[str, Any]:
    """The ``run.json`` of ``out`` (RunFolderError when it is missing or not a php eval run)."""
    try:
        run = json.loads((out / "run.json").read_text())
    except (OSError, json.JSONDecodeError) as e:
        raise RunFolderError(f"{out / 'run.json'}: not a php eval run ({e.__class__.__name__}: {e})") from None
    if not isinstance(run, dict) or run.get("format") != RUN_FORMAT:
        raise RunFolderError(f"{out / 'run.json'}: not a php eval run")
    return run


# -- records --------------------------------------------------------------------------


def route_path(out: Path, index: int) -> Path:
    return Path(out) / "routes" / f"{index:03d}.json"


def write_record(out: Path, record: dict[str, Any]) -> None:
    """A finished route's record as ``out/routes/NNN.json``, atomically."""
    path = route_path(out, int(record["index"]))
    path.parent.mkdir(parents=True, exist_ok=True)
    atomic_write_json(path, record)


def load_records(out: Path) -> dict[int, dict[str, Any]]:
    """The route records in ``out/routes`` by index (RunFolderError, a ValueError, naming a record that does not parse)."""
    records = {}
    for p in sorted((Path(out) / "routes").glob("[0-9]*.json")):
        try:
            rec = json.loads(p.read_text())
        except (OSError, json.JSONDecodeError) as e:
            raise RunFolderError(f"{p}: not a readable route record ({e})") from None
        if not isinstance(rec, dict) or rec.get("format") != ROUTE_FORMAT or "index" not in rec:
            raise RunFolderError(f"{p}: not a php eval route record")
        records[int(rec["index"])] = rec
    return records


def clean_temporaries(out: Path) -> None:
    """Drop the half-written records a killed run left behind (``.NNN.json.tmp-PID``, and the
    ``.NNN.json.*.tmp`` of earlier versions)."""
    for pattern in (".*.tmp-*", ".*.tmp"):
        for p in (Path(out) / "routes").glob(pattern):
            p.unlink(missing_ok=True)


# -- the output folder ----------------------------------------------------------------


def is_empty(out: Path) -> bool:
    return not out.exists() or (out.is_dir() and not any(out.iterdir()))


def check_output(out: Path, identity: dict[str, Any], resume: bool, overwrite: bool) -> bool:
    """Check ``out`` against the run about to be driven; True when it must be replaced (nothing is changed here).

    With ``resume`` it must hold the same run (:func:`comparable`) and every record in it must read.
    """
    if out.exists() and not out.is_dir():
        raise RunFolderError(f"-o/--output {out}: exists and is not a folder")
    if is_empty(out):
        return False
    if resume:
        if comparable(read_run(out)) != comparable(identity):
            raise RunFolderError(f"{out}: holds a run of another suite, agent, checkpoint or config; --resume "
                                 "continues only the same run (use another folder or --overwrite)")  # fmt: skip
        try:  # every record kept must read, before any route is driven
            load_records(out)
        except RunFolderError as e:
            raise RunFolderError(f"{e}; delete it to drive that route again, or start over with --overwrite") from None
        return False
    if overwrite:
        return True
    raise RunFolderError(f"{out}: not empty; use --resume to continue its run or --overwrite to replace it")


def start_run(out: Path, identity: dict[str, Any], replace: bool) -> None:
    """Make the run folder (emptied first when ``replace``) and its ``run.json``, unless it has one."""
    if replace:
        shutil.rmtree(out)
    out.mkdir(parents=True, exist_ok=True)
    if not (out / "run.json").exists():
        atomic_write_json(out / "run.json", identity)


# -- figures --------------------------------------------------------------------------


def summary_of(run: dict[str, Any], records: dict[int, dict[str, Any]]) -> dict[str, Any]:
    """``summary.json``: the suite's figures of ``records`` (DS, RC, IS first), with the run's identity."""
    figures = summarise(list(records.values()), run["suite"]["routes"])
    return {**{k: figures[k] for k in SUMMARY_KEYS}, "suite": run["suite"], "agent": run["agent"],
            "checkpoint": run["checkpoint"], "config": run["config"],
            **{k: v for k, v in figures.items() if k not in SUMMARY_KEYS}}  # fmt: skip


def write_summary(out: Path, run: dict[str, Any], records: dict[int, dict[str, Any]]) -> dict[str, Any]:
    """``summary.json`` and ``summary.png`` of ``records`` in ``out``; the summary."""
    from php_cli.evaluate.summary import save_summary_png

    summary = summary_of(run, records)
    atomic_write_json(out / "summary.json", summary)
    save_summary_png(list(records.values()), out / "summary.png")
    return summary


def table(summary: dict[str, Any], title: str) -> str:
    """The results table (per town and overall) and the infraction, end and latency lines."""
    lines = [title, f"{'town':<16s} {'routes':>6s} {'DS':>7s} {'RC':>7s} {'IS':>6s}"]
    for town, s in summary["towns"].items():
        lines.append(f"{town:<16s} {s['routes']:6d} {s['DS']:7.2f} {s['RC']:7.2f} {s['IS']:6.3f}")
    lines.append(f"{'all':<16s} {summary['routes']:6d} {summary['DS']:7.2f} {summary['RC']:7.2f} {summary['IS']:6.3f}")
    inf = summary["infractions"]
    lines.append("infractions: " + ", ".join(f"{k} {inf[k]}" for k in COUNTED_KINDS)
                 + f"; off-lane/wrong-way {summary['lane_pct_mean']:.2f} % of distance (mean)")  # fmt: skip
    lines.append("ends: " + ", ".join(f"{k} {v}" for k, v in summary["ends"].items()))
    lat = summary["latency"]
    if lat["mean_ms"]:
        stages = ", ".join(f"{k} {v:.1f} ms" for k, v in lat["mean_ms"].items())
        fps = f"{lat['fps']:.1f}" if lat["fps"] else "-"
        lines.append(f"latency per agent step: {stages}; agent FPS {fps} (perception + interpreter + MPC)")
    if not summary["complete"]:
        lines.append(f"partial: {summary['routes']} of {summary['suite_routes']} routes")
    return "\n".join(lines)


def result_line(out: Path, summary: dict[str, Any]) -> dict[str, Any]:
    """The JSON line ``php eval`` prints: where the run is and its figures."""
    lat = summary["latency"]
    return {"out": str(out), "summary": str(out / "summary.json"), "suite": summary["suite"]["name"],
            "agent": summary["agent"]["kind"], **{k: summary[k] for k in SUMMARY_KEYS}, "fps": lat["fps"],
            "wall_s": round(summary["wall_s"], 1)}  # fmt: skip


# -- merging slices -------------------------------------------------------------------


def merge_runs(dirs: Sequence[Path], out: Path, overwrite: bool) -> dict[str, Any]:
    """Join the run folders ``dirs`` (slices of one evaluation) into ``out``; the merged summary.

    The slices must be one run (:func:`comparable`) and agree on every route they share.
    """
    runs = [(Path(d), read_run(Path(d))) for d in dirs]
    first = runs[0][1]
    records: dict[int, dict[str, Any]] = {}
    for d, run in runs:
        if comparable(run) != comparable(first):
            raise RunFolderError(f"{d}: another suite, agent, checkpoint or config than {runs[0][0]}; cannot merge")
        for i, rec in load_records(d).items():
            if i in records and (records[i]["outcome"], records[i]["scores"]) != (rec["outcome"], rec["scores"]):
                raise RunFolderError(f"{d}: route {i} differs from the same route in another folder")
            records.setdefault(i, rec)
    if out.resolve() in [d.resolve() for d, _ in runs]:
        raise RunFolderError(f"-o/--output {out}: must not be one of the folders merged")
    if not is_empty(out) and not overwrite:
        raise RunFolderError(f"{out}: not empty; use --overwrite to replace it")
    start_run(out, first, replace=not is_empty(out))
    for rec in records.values():
        write_record(out, rec)
    return write_summary(out, first, records)
