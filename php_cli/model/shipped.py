"""The trained model that ships with the repository, and how a training run becomes one.

``models/php-small.pt`` (beside the package, in the repository) holds the weights and the
configs of a ``small`` network only: no optimiser, scheduler or RNG state, so it stays a
few MB. ``php eval --agent php``, ``php eval --open-loop`` and ``php export`` use it when no
``--checkpoint`` is given. Its model card, with the commands that made it, is in
``docs/model.md``.

    python -m php_cli.model.shipped runs/final/best.pt models/php-small.pt
"""

from __future__ import annotations

import argparse
import os
from pathlib import Path
from typing import Any

from php_cli.model.checkpoint import CheckpointError, load_checkpoint, save_checkpoint

SHIPPED_NAME = "php-small.pt"
KEEP = ("model", "model_config", "label_config", "camera_rig", "train_config", "datasets", "val_dataset", "step",
        "best")  # fmt: skip


def shipped_path() -> Path:
    """Where the shipped model lies: ``models/php-small.pt`` at the repository's root."""
    return Path(__file__).resolve().parents[2] / "models" / SHIPPED_NAME


def default_checkpoint(checkpoint: str | None) -> str:
    """``checkpoint`` as given, else the shipped model's path; CheckpointError when neither is there."""
    if checkpoint:
        return checkpoint
    path = shipped_path()
    if not path.is_file():
        raise CheckpointError(path, "no --checkpoint given and the shipped model is not there; give --checkpoint CKPT")
    return str(path)


def slim(state: dict[str, Any]) -> dict[str, Any]:
    """The entries of a checkpoint that a shipped model keeps (weights, configs, provenance)."""
    return {k: state[k] for k in KEEP if k in state}


def ship(src: str | os.PathLike, dst: str | os.PathLike) -> Path:
    """Write the slim copy of checkpoint ``src`` to ``dst`` (atomically)."""
    return save_checkpoint({k: v for k, v in slim(load_checkpoint(src)).items() if k != "format"}, dst)


def main(argv: list[str] | None = None) -> None:
    ap = argparse.ArgumentParser(description="Write a checkpoint's weights and configs only, as a model to ship.")
    ap.add_argument("src", help="a training run's checkpoint (best.pt)")
    ap.add_argument("dst", help="where the slim copy goes (models/php-small.pt)")
    args = ap.parse_args(argv)
    try:
        out = ship(args.src, args.dst)
    except CheckpointError as e:
        raise SystemExit(f"Error: {e}") from e
    print(f"{out} ({out.stat().st_size / 1e6:.1f} MB)")


if __name__ == "__main__":
    main()
