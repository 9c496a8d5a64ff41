"""``RUN/curves.png``: the training losses and the validation metrics of a run, from its metrics.jsonl."""

from __future__ import annotations

import json
import os
from pathlib import Path

from php_cli.model.loss import TERMS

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
    for key in ("loss", *TERMS):
        ys = [r.get(key) for r in steps]
        if any(y is not None for y in ys):
            ax.plot(xs, ys, label=key, lw=1.5 if key == "loss" else 0.8)
    ax.set_yscale("log")
    ax.set_xlabel("step")
    ax.set_title("training loss terms (unweighted; loss = weighted sum)")
    ax.legend(fontsize=7, ncol=2)
    ax = axes[1]
    if vals:
        vx = [r["step"] for r in vals]
        ax.plot(vx, [r["val"]["loss"]["loss"] for r in vals], "o-", label="val loss")
        ax.plot(vx, [r["val"]["loss"]["edge_error_m"] for r in vals], "s-", label="val edge error [m]")
    ax.plot(xs, [r.get("edge_error_m") for r in steps], lw=0.8, label="train edge error [m]")
    ax.set_xlabel("step")
    ax.set_title("loss and matched edge error")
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
