"""``RUN/curves.png``: the training losses and the validation metrics of a run, from its metrics.jsonl.

A PHP network's run shows its loss terms, the matched edge error and the open-loop metrics;
an end-to-end run (``model.kind = e2e``) its terms and the waypoints' ADE / FDE [m]. Each
panel draws the keys the records hold.
"""

from __future__ import annotations

import json
import os
from pathlib import Path

from php_cli.model.e2e import E2E_TERMS
from php_cli.model.loss import TERMS

ERRORS_M = (("edge_error_m", "edge error"), ("ade_m", "waypoint ADE"), ("fde_m", "waypoint FDE"))  # [m]
VAL_KEYS = ("map", "f1.int", "f1.dir", "f1.occ", "f1.plan", "signal.accuracy", "signal.red.recall")


def read_metrics(path: str | os.PathLike) -> tuple[list[dict], list[dict]]:
    """(step records, validation records) of a metrics.jsonl."""
    steps, vals = [], []
    for line in Path(path).read_text().splitlines():
        if not line.strip():
            continue
        rec = json.loads(line)
        (vals if "val" in rec else steps).append(rec)
    return steps, vals


def _flat(val: dict, key: str):
    """The number at dotted ``key`` of a validation record (``f1.plan``), or None."""
    v = val
    for part in key.split("."):
        v = v.get(part) if isinstance(v, dict) else None
    return v if isinstance(v, (int, float)) else None


def draw_curves(metrics: str | os.PathLike, out: str | os.PathLike) -> Path:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    steps, vals = read_metrics(metrics)
    fig, axes = plt.subplots(1, 3, figsize=(16, 4.5))
    ax = axes[0]
    xs = [r["step"] for r in steps]
    for key in ("loss", *TERMS, *(k for k in E2E_TERMS if k not in TERMS)):
        ys = [r.get(key) for r in steps]
        if any(y is not None for y in ys):
            ax.plot(xs, ys, label=key, lw=1.5 if key == "loss" else 0.8)
    ax.set_yscale("log")
    ax.set_xlabel("step")
    ax.set_title("training loss terms (unweighted; loss = weighted sum)")
    ax.legend(fontsize=7, ncol=2)
    ax = axes[1]
    errors = [
        (k, name) for k, name in ERRORS_M if any(k in r for r in steps) or any(k in r["val"]["loss"] for r in vals)
    ]
    if vals:
        vx = [r["step"] for r in vals]
        ax.plot(vx, [r["val"]["loss"]["loss"] for r in vals], "o-", label="val loss")
        for key, name in errors:
            ax.plot(vx, [r["val"]["loss"].get(key) for r in vals], "s-", label=f"val {name} [m]")
    for key, name in errors:
        ax.plot(xs, [r.get(key) for r in steps], lw=0.8, label=f"train {name} [m]")
    ax.set_xlabel("step")
    ax.set_title("loss and " + ", ".join(name for _, name in errors))
    ax.legend(fontsize=8)
    ax = axes[2]
    for key in VAL_KEYS:
        ys = [_flat(r["val"], key) for r in vals]
        if vals and any(y is not None for y in ys):
            ys = [y / 100.0 if key == "map" and y is not None else y for y in ys]
            ax.plot([r["step"] for r in vals], ys, "o-", label=key + (" / 100" if key == "map" else ""))
    ax.set_ylim(0, 1)
    ax.set_xlabel("step")
    ax.set_title("validation (open loop)")
    if ax.get_legend_handles_labels()[0]:
        ax.legend(fontsize=8)
    fig.tight_layout()
    out = Path(out)
    fig.savefig(out, dpi=90)
    plt.close(fig)
    return out
