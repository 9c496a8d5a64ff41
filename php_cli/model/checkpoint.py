"""Checkpoint files: what they hold, atomic writes, and loading with one-line errors.

A checkpoint is a ``torch.save`` dict: ``format`` (``php-checkpoint/1``), ``model`` (state
dict), ``model_config`` (``ModelConfig.to_dict``), ``label_config``, ``camera_rig`` (the
training data's rig, for live rendering), and for training runs ``optimizer``,
``scheduler``, ``rng`` (torch / numpy / python states), ``step``, ``epoch``,
``train_config``, ``datasets`` (paths and content fingerprints) and ``best``. Everything
in it loads with ``torch.load(weights_only=True)``: no pickled objects.
"""

from __future__ import annotations

import os
import tempfile
from pathlib import Path
from typing import Any

import torch

from php_cli.dataset.format import DatasetError, new_file_mode

FORMAT = "php-checkpoint/1"


class CheckpointError(DatasetError):
    """A checkpoint is missing, unreadable, truncated or of another kind; ``str`` is ``"<path>: <problem>"``."""


def save_checkpoint(state: dict[str, Any], path: str | os.PathLike) -> Path:
    """Write ``state`` to ``path`` atomically (temporary file in the same folder, then rename)."""
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    fd, tmp = tempfile.mkstemp(prefix=f".{path.name}.", suffix=".tmp", dir=path.parent)
    os.fchmod(fd, new_file_mode())  # mkstemp's 0600 -> the user's umask, as open() gives
    try:
        with os.fdopen(fd, "wb") as f:
            torch.save({"format": FORMAT, **state}, f)
            f.flush()
            os.fsync(f.fileno())
        os.replace(tmp, path)
    except BaseException:
        Path(tmp).unlink(missing_ok=True)
        raise
    return path


def load_checkpoint(path: str | os.PathLike, map_location: str | torch.device = "cpu") -> dict[str, Any]:
    """The checkpoint dict at ``path``; :class:`CheckpointError` when it is not a whole php checkpoint."""
    path = Path(path)
    if not path.exists():
        raise CheckpointError(path, "no such checkpoint file")
    if not path.is_file():
        raise CheckpointError(path, "is not a file (expected a .pt checkpoint)")
    try:
        state = torch.load(path, map_location=map_location, weights_only=True)
    except Exception as e:  # torch raises RuntimeError, EOFError, UnpicklingError, ... for bad files
        raise CheckpointError(path, f"not a readable checkpoint (corrupt or truncated: {type(e).__name__})") from e
    if not isinstance(state, dict) or state.get("format") != FORMAT:
        found = state.get("format") if isinstance(state, dict) else type(state).__name__
        raise CheckpointError(path, f"is not a php checkpoint (format {found!r}, expected {FORMAT!r})")
    for key in ("model", "model_config", "label_config"):
        if key not in state:
            raise CheckpointError(path, f"has no {key!r} entry")
    return state
