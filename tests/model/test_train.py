"""Training: the tiny preset overfits 8 frames; a resumed run equals an uninterrupted one; DDP."""

from __future__ import annotations

import json
import os
import subprocess
import sys
from dataclasses import replace

import torch

from php_cli.model.checkpoint import load_checkpoint
from php_cli.model.config import preset
from php_cli.train.loop import TrainConfig, train

QUIET = dict(balance=0.0, junction_boost=0.0, device="cpu")


def test_tiny_overfits_eight_frames(labelled8, tmp_path):
    cfg = TrainConfig(
        preset="tiny", steps=600, batch_size=8, lr=3e-3, warmup_steps=20, log_every=1, epoch_size=400, **QUIET
    )
    summary = train([labelled8], tmp_path / "run", preset("tiny"), cfg, progress=False, limit=8)
    assert summary["finished"] and summary["frames"] == 8
    records = [json.loads(line) for line in (tmp_path / "run" / "metrics.jsonl").read_text().splitlines()]
    first = records[0]["loss"]
    last = sum(r["loss"] for r in records[-10:]) / 10
    assert first / last >= 20, (first, last)
    assert sum(r["edge_error_m"] for r in records[-10:]) / 10 < 0.5


def test_stopping_and_resuming_gives_the_same_weights(labelled8, tmp_path):
    cfg = TrainConfig(preset="tiny", steps=6, batch_size=4, lr=1e-3, warmup_steps=2, log_every=1, epoch_size=8, **QUIET)
    train([labelled8], tmp_path / "straight", preset("tiny"), cfg, progress=False)
    train([labelled8], tmp_path / "split", preset("tiny"), replace(cfg, stop_after=3), progress=False)
    assert load_checkpoint(tmp_path / "split" / "last.pt")["step"] == 3
    train([labelled8], tmp_path / "split", preset("tiny"), cfg, progress=False, resume=True)
    a = load_checkpoint(tmp_path / "straight" / "last.pt")
    b = load_checkpoint(tmp_path / "split" / "last.pt")
    assert a["step"] == b["step"] == 6
    for key, value in a["model"].items():
        assert torch.equal(value, b["model"][key]), key


def test_torchrun_trains_two_processes_and_writes_one_checkpoint(labelled8, tmp_path):
    out = tmp_path / "ddp"
    env = {**os.environ, "OMP_NUM_THREADS": "1"}
    cmd = [sys.executable, "-m", "torch.distributed.run", "--nproc-per-node", "2", "--master-port", "29533",
           "-m", "php_cli", "train", labelled8, "--preset", "tiny", "--steps", "2", "--batch-size", "2",
           "--device", "cpu", "-o", str(out)]  # fmt: skip
    r = subprocess.run(cmd, capture_output=True, text=True, env=env, timeout=300)
    assert r.returncode == 0, r.stderr[-2000:]
    state = load_checkpoint(out / "last.pt")
    assert state["step"] == 2
    assert sorted(p.name for p in out.iterdir() if p.suffix == ".pt") == ["best.pt", "last.pt"]
    lines = [line for line in r.stdout.splitlines() if line.startswith("{")]
    assert len(lines) == 1 and json.loads(lines[0])["steps"] == 2  # rank 0 alone prints
