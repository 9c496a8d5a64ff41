"""``OUT/RESULTS.md`` and ``OUT/figures/``: the paper's tables from a reproduction's own files.

Everything here is read from the run folders :mod:`php_cli.reproduce.steps` wrote (eval
``summary.json``, open-loop ``open_loop.json``, training ``metrics.jsonl``, the step
marks); nothing is computed that a file does not hold. A row driven with several seeds
shows the mean and, in brackets, the lowest and highest seed. A missing file leaves its
cell as ``-`` and is listed under "Missing", so a partial run still reports what it has.

The paper's numbers (PHP, RA-L 2025, Tables II-IV) are printed beside ours for reference.
"""

from __future__ import annotations

import json
import subprocess
import time
from collections import defaultdict
from pathlib import Path
from typing import Any

import numpy as np

from php_cli.reproduce.plan import ROW_ORDER, Plan, Row, Size, Variant
from php_cli.reproduce.steps import all_steps

# The paper's Table IV (ablation): (RC, DS, IS) per column, in percent.
PAPER_TABLE_IV = {
    "A": {"town01": (25.09, 19.86, 72.00), "short": (27.05, 23.82, 88.80), "long": (10.86, 7.99, 58.90),
          "routes42": (32.41, 14.63, 49.40)},
    "B": {"town01": (86.89, 47.02, 51.90), "short": (81.85, 54.85, 67.70), "long": (74.96, 22.99, 26.20),
          "routes42": (86.12, 59.99, 68.70)},
    "C": {"town01": (88.57, 75.64, 83.10), "short": (90.17, 75.85, 84.10), "long": (81.86, 43.63, 51.50),
          "routes42": (90.74, 70.35, 76.90)},
    "D": {"town01": (90.20, 87.48, 96.00), "short": (97.04, 92.46, 95.10), "long": (96.16, 78.27, 81.30),
          "routes42": (94.02, 83.18, 89.00)},
}  # fmt: skip
# Its best end-to-end rows (Tables II and III): the nearest kin of our e2e.
PAPER_E2E = {"short": ("LBC", 30.97, 55.01), "long": ("LBC", 7.05, 32.09), "routes42": ("AIM", 51.25, 70.04)}
SUITE_TITLES = {"town01": "Town01 (suburb)", "short": "Short (city)", "long": "Long (city)",
                "routes42": "42 Routes"}  # fmt: skip
INFRACTIONS = ("collision_vehicle", "collision_pedestrian", "collision_static", "red_light", "stop_sign")


def _read(path: Path) -> Any:
    try:
        return json.loads(path.read_text())
    except (OSError, ValueError):
        return None


def load_plan(out: Path) -> Plan | None:
    doc = _read(out / "plan.json")
    if not isinstance(doc, dict):
        return None
    size = doc["size"]
    size = Size(**{k: tuple(v) if isinstance(v, list) else v for k, v in size.items()})
    return Plan(size, tuple(Variant(**v) for v in doc["variants"]), tuple(Row(**r) for r in doc["rows"]),
                tuple(doc["suites"]))  # fmt: skip


def summaries(plan: Plan, out: Path) -> dict[tuple[str, str], list[dict]]:
    """(row name, suite) -> the eval summaries of that row's seeds that finished."""
    found: dict[tuple[str, str], list[dict]] = defaultdict(list)
    for row in plan.rows:
        for suite in plan.suites:
            doc = _read(out / "eval" / row.key / suite / "summary.json")
            if not isinstance(doc, dict):
                continue
            want = min(plan.size.routes, doc["suite_routes"]) if plan.size.routes else doc["suite_routes"]
            if doc.get("routes") == want:  # every route the plan asks of the suite (a slice at quick size)
                found[(row.name, suite)].append(doc)
    return found


def _cell(values: list, digits: int = 2) -> str:
    """Mean [lowest, highest] of the finite numbers in ``values``; ``-`` when there are none."""
    values = [float(v) for v in values if isinstance(v, (int, float)) and np.isfinite(v)]
    if not values:
        return "-"
    mean = float(np.mean(values))
    if len(values) == 1:
        return f"{mean:.{digits}f}"
    return f"{mean:.{digits}f} [{min(values):.{digits}f}, {max(values):.{digits}f}]"


def _metric(docs: list[dict], key: str, scale: float = 1.0) -> list[float]:
    return [scale * float(d[key]) for d in docs if d.get(key) is not None]


def table_driving(plan: Plan, found: dict, rows: tuple[str, ...]) -> list[str]:
    """A markdown table: per suite, DS / RC / IS of every row (IS in percent, as the paper)."""
    head = "| row | " + " | ".join(f"{SUITE_TITLES.get(s, s)} DS / RC / IS" for s in plan.suites) + " |"
    lines = [head, "|" + "---|" * (len(plan.suites) + 1)]
    for name in rows:
        cells = []
        for suite in plan.suites:
            docs = found.get((name, suite), [])
            if not docs:
                cells.append("-")
                continue
            cells.append(" / ".join((_cell(_metric(docs, "DS")), _cell(_metric(docs, "RC")),
                                     _cell(_metric(docs, "IS", 100.0)))))  # fmt: skip
        lines.append(f"| {name} | " + " | ".join(cells) + " |")
    return lines


def table_paper_iv() -> list[str]:
    suites = ("town01", "short", "long", "routes42")
    lines = ["| row | " + " | ".join(f"{SUITE_TITLES[s]} DS / RC / IS" for s in suites) + " |", "|---|---|---|---|---|"]
    for name, cols in PAPER_TABLE_IV.items():
        lines.append(f"| {name} | " + " | ".join(f"{cols[s][1]:.2f} / {cols[s][0]:.2f} / {cols[s][2]:.2f}"
                                                  for s in suites) + " |")  # fmt: skip
    return lines


def table_latency(plan: Plan, found: dict) -> list[str]:
    """Table V: each agent's mean latency per stage and FPS (render aside), on the first suite it has."""
    lines = [
        "| row | suite | perception ms | interpreter ms | MPC ms | agent ms | FPS |",
        "|---|---|---|---|---|---|---|",
    ]
    for name in ROW_ORDER:
        for suite in plan.suites:
            docs = found.get((name, suite), [])
            if not docs:
                continue
            lat = [d.get("latency") or {} for d in docs]
            ms = [x.get("mean_ms", {}) for x in lat]
            perception = [m.get("model", m.get("label")) for m in ms]
            cells = [_cell(perception, 1), _cell([m.get("interpreter") for m in ms], 2),
                     _cell([m.get("mpc") for m in ms], 2), _cell([x.get("agent_ms") for x in lat], 1),
                     _cell([x.get("fps") for x in lat], 1)]  # fmt: skip
            lines.append(f"| {name} | {suite} | " + " | ".join(cells) + " |")
            break
    return lines


def table_infractions(plan: Plan, found: dict) -> list[str]:
    lines = ["| row | suite | km | " + " | ".join(INFRACTIONS) + " | ends |", "|" + "---|" * (len(INFRACTIONS) + 4)]
    for name in ROW_ORDER:
        for suite in plan.suites:
            docs = found.get((name, suite), [])
            if not docs:
                continue
            km = _cell([d.get("km_driven", 0.0) for d in docs], 2)
            counts = [_cell([float(d["infractions"].get(k, 0)) for d in docs], 1) for k in INFRACTIONS]
            ends: dict[str, list[int]] = defaultdict(list)
            for d in docs:
                for k, v in (d.get("ends") or {}).items():
                    ends[k].append(v)
            end_text = ", ".join(f"{k} {np.mean(v):g}" for k, v in sorted(ends.items()))
            lines.append(f"| {name} | {suite} | {km} | " + " | ".join(counts) + f" | {end_text} |")
    return lines


def table_open_loop(plan: Plan, out: Path) -> list[str]:
    lines = ["| variant | mean AP | AP@0.5 | lane F1 | occ F1 | plan F1 | red recall @P0.9 | green recall | speed MAE |",
             "|---|---|---|---|---|---|---|---|---|"]  # fmt: skip
    for v in plan.variants:
        doc = _read(out / "open_loop" / v.name / "open_loop.json")
        if not isinstance(doc, dict):
            continue
        sig = doc.get("signal") or {}
        green = (sig.get("recall") or [None, None])[1]
        red = (sig.get("red_at_precision") or {}).get("recall")
        f1 = doc.get("f1") or {}

        def num(x: Any, digits: int = 3) -> str:
            return "-" if x is None else f"{x:.{digits}f}"

        lines.append(f"| {v.name} | {num(doc.get('map'), 2)} | {num(doc['ap'].get('0.5'), 2)} | "
                     f"{num(doc['lane'].get('f1'))} | {num(f1.get('occ'))} | {num(f1.get('plan'))} | {num(red)} | "
                     f"{num(green)} | {num(doc.get('speed_mae'), 2)} |")  # fmt: skip
    return lines


def missing(plan: Plan, out: Path) -> list[str]:
    return [s.name for s in all_steps(plan, out) if not (out / "steps" / f"{s.name}.json").exists()]


def _commit() -> str:
    try:
        return subprocess.run(["git", "rev-parse", "--short", "HEAD"], capture_output=True, text=True,
                              cwd=Path(__file__).parent).stdout.strip() or "unknown"  # fmt: skip
    except OSError:
        return "unknown"


def step_times(out: Path) -> dict[str, float]:
    times: dict[str, float] = {}
    for mark in sorted((out / "steps").glob("*.json")):
        doc = _read(mark)
        if isinstance(doc, dict):
            times[doc["step"]] = float(doc.get("wall_s", 0.0))
    return times


def write_results(out: Path) -> Path:
    """Write OUT/RESULTS.md and OUT/figures/*.png from the run folders; the markdown file's path."""
    plan = load_plan(out)
    if plan is None:
        raise FileNotFoundError(f"{out / 'plan.json'}: no reproduction here")
    found = summaries(plan, out)
    figures = draw_figures(plan, out, found)
    times = step_times(out)
    stage = defaultdict(float)
    for name, wall in times.items():
        stage[next(p for p in ("data", "label", "train", "open-loop", "eval", "stills") if name.startswith(p))] += wall
    text = [f"# Results of `examples/reproduce.sh` at size `{plan.size.name}`", "",
            f"Written by `python -m php_cli.reproduce.report {out}` at commit {_commit()} on "
            f"{time.strftime('%Y-%m-%d')}. Every command is in `{out / 'commands.sh'}`; every figure below "
            "comes from the run folders under it. A row driven with several seeds shows the mean and [lowest, "
            "highest] seed. IS is in percent, as in the paper."
            + (f" Each suite is cut to its first {plan.size.routes} route(s) at this size." if plan.size.routes else ""),
            "",
            "## Table IV: the ablation (A: no TGP, HEF or DLF; B: + TGP; C: + HEF; D: + DLF)", "",
            *table_driving(plan, found, ("A", "B", "C", "D")), "",
            "The paper's Table IV (CARLA; Town01, Town05 Short and Long, 42 Routes):", "", *table_paper_iv(), "",
            "## Tables II and III: PHP against the end-to-end baseline and the references", "",
            *table_driving(plan, found, ("D", "e2e", "privileged", "autopilot")), "",
            "The paper's nearest end-to-end rows: " + "; ".join(f"{s}: {n} DS {ds} / RC {rc}"
                                                               for s, (n, ds, rc) in PAPER_E2E.items())
            + "; PHP: short DS 92.46, long 78.27, 42 Routes 83.18.", "",
            "## Infractions (counts over each suite; ends of the routes)", "", *table_infractions(plan, found), "",
            "## Table V: latency on this machine's CPU (render aside)", "", *table_latency(plan, found), "",
            "## Open loop on the held-out city frames", "", *table_open_loop(plan, out), "",
            "## Wall time per stage [s]", "",
            "| stage | s |", "|---|---|", *(f"| {k} | {v:.0f} |" for k, v in sorted(stage.items())),
            f"| total | {sum(stage.values()):.0f} |", "",
            "## Figures", "", *(f"![{p.stem}](figures/{p.name})" for p in figures), ""]  # fmt: skip
    gaps = missing(plan, out)
    if gaps:
        text += ["## Missing", "", f"{len(gaps)} steps have not finished: " + ", ".join(gaps) + ".", ""]
    path = out / "RESULTS.md"
    path.write_text("\n".join(text))
    return path


def _finish(fig, path: Path) -> Path:
    """Lay out, write and close ``fig``; its path."""
    import matplotlib.pyplot as plt

    fig.tight_layout()
    fig.savefig(path, dpi=90)
    plt.close(fig)
    return path


def draw_figures(plan: Plan, out: Path, found: dict) -> list[Path]:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    from php_cli.train.curves import read_metrics

    fig_dir = out / "figures"
    fig_dir.mkdir(parents=True, exist_ok=True)
    paths = []
    names = [n for n in ROW_ORDER if any((n, s) in found for s in plan.suites)]
    if names:
        fig, ax = plt.subplots(figsize=(10, 4))
        width = 0.8 / len(names)
        for i, name in enumerate(names):
            x = np.arange(len(plan.suites)) + i * width
            ds = [_metric(found.get((name, s), []), "DS") for s in plan.suites]
            mean = [np.mean(v) if v else np.nan for v in ds]
            lo = [m - min(v) if v else 0 for m, v in zip(mean, ds, strict=True)]
            hi = [max(v) - m if v else 0 for m, v in zip(mean, ds, strict=True)]
            ax.bar(x, mean, width, yerr=[lo, hi], capsize=3, label=name)
        ax.set_xticks(np.arange(len(plan.suites)) + 0.4 - width / 2, [SUITE_TITLES.get(s, s) for s in plan.suites])
        ax.set_ylabel("driving score")
        ax.set_ylim(0, 105)
        ax.legend(ncol=len(names), fontsize=8)
        ax.set_title("DS per suite and row (bars: mean over seeds; whiskers: lowest and highest seed)")
        paths.append(_finish(fig, fig_dir / "ds_per_suite.png"))

        fig, ax = plt.subplots(figsize=(10, 4))
        width = 0.8 / len(INFRACTIONS)
        for j, kind in enumerate(INFRACTIONS):
            per_km = []
            for name in names:
                docs = [d for s in plan.suites for d in found.get((name, s), [])]
                km = sum(d.get("km_driven", 0.0) for d in docs)
                per_km.append(sum(d["infractions"].get(kind, 0) for d in docs) / km if km > 0 else 0.0)
            ax.bar(np.arange(len(names)) + j * width, per_km, width, label=kind)
        ax.set_xticks(np.arange(len(names)) + 0.4 - width / 2, names)
        ax.set_ylabel("per km driven (all suites)")
        ax.legend(fontsize=8)
        ax.set_title("infractions per kind")
        paths.append(_finish(fig, fig_dir / "infractions.png"))

    runs = [(v.name, out / "train" / v.name / "metrics.jsonl") for v in plan.variants]
    runs = [(n, p) for n, p in runs if p.exists()]
    if runs:
        fig, ax = plt.subplots(figsize=(8, 4))
        for name, path in runs:
            steps, _ = read_metrics(path)
            ax.plot([r["step"] for r in steps], [r["loss"] for r in steps], label=name, lw=1)
        ax.set_yscale("log")
        ax.set_xlabel("step")
        ax.set_ylabel("training loss")
        ax.legend(fontsize=8)
        ax.set_title("training curves of every variant")
        paths.append(_finish(fig, fig_dir / "training_curves.png"))
    grid = draw_stills(out, fig_dir)
    return paths + ([grid] if grid else [])


def draw_stills(out: Path, fig_dir: Path, fractions: tuple[float, ...] = (0.2, 0.5, 0.8)) -> Path | None:
    """Frames at ``fractions`` of each recorded route video under OUT/stills, one row per agent."""
    import cv2
    import matplotlib.pyplot as plt

    videos = sorted((out / "stills").glob("*/videos/*.mp4")) if (out / "stills").exists() else []
    if not videos:
        return None
    fig, axes = plt.subplots(len(videos), len(fractions), figsize=(4 * len(fractions), 3 * len(videos)), squeeze=False)
    for i, video in enumerate(videos):
        cap = cv2.VideoCapture(str(video))
        count = int(cap.get(cv2.CAP_PROP_FRAME_COUNT))
        for j, f in enumerate(fractions):
            cap.set(cv2.CAP_PROP_POS_FRAMES, int(f * max(0, count - 1)))
            ok, frame = cap.read()
            ax = axes[i][j]
            if ok:
                ax.imshow(frame[:, :, ::-1])
            ax.set_axis_off()
            ax.set_title(f"{video.parts[-3]} route {video.stem}, {f:.0%} of the video", fontsize=8)
        cap.release()
    return _finish(fig, fig_dir / "stills.png")


def main(argv: list[str] | None = None) -> None:
    import argparse

    parser = argparse.ArgumentParser(description="Write OUT/RESULTS.md and OUT/figures from a reproduction.")
    parser.add_argument("out", nargs="?", default="runs/reproduce")
    args = parser.parse_args(argv)
    print(write_results(Path(args.out)))


if __name__ == "__main__":
    main()
