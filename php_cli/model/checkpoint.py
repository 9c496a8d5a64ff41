"""Checkpoint files: what they hold, atomic writes, and loading with one-line errors.

A checkpoint is a ``torch.save`` dict: ``format`` (``php-checkpoint/1``), ``model`` (state
dict), ``model_config`` (``ModelConfig.to_dict``), ``label_config``, ``camera_rig`` (the
training data's rig, for live rendering), and for training runs ``optimizer``,
``scheduler``, ``rng`` (torch / numpy / python states), ``step``, ``epoch``,
``train_config``, ``datasets`` (paths and content fingerprints) and ``best``. Everything
in it loads with ``torch.load(weights_only=True)``: no pickled objects.
"""

from __future__ import annotations

import io
import os
from pathlib import Path
from typing import TYPE_CHECKING, Any

from php_cli.dataset.format import DatasetError, atomic_file

if TYPE_CHECKING:
    import torch

FORMAT = "php-checkpoint/1"


class CheckpointError(DatasetError):
    """A checkpoint is missing, unreadable, truncated or of another kind; ``str`` is ``"<path>: <problem>"``."""


def save_checkpoint(state: dict[str, Any], path: str | os.PathLike) -> Path:
    """Write ``state`` to ``path`` atomically (``dataset.format.atomic_file``: a temporary file in the
    same folder, then a rename)."""
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    import torch  # here, not at the top: the agents without a network (privileged, autopilot) never load it

    with atomic_file(path) as f:
        torch.save({"format": FORMAT, **state}, f)
    return path


def load_checkpoint(path: str | os.PathLike, map_location: str | torch.device = "cpu") -> dict[str, Any]:
    """The checkpoint dict at ``path``; :class:`CheckpointError` when it is not a whole php checkpoint."""
    return checkpoint_from_bytes(read_checkpoint_bytes(path), path, map_location)


def read_checkpoint_bytes(path: str | os.PathLike) -> bytes:
    """The bytes of the checkpoint file at ``path`` (:class:`CheckpointError` when there is none)."""
    path = Path(path)
    if not path.exists():
        raise CheckpointError(path, "no such checkpoint file")
    if not path.is_file():
        raise CheckpointError(path, "is not a file (expected a .pt checkpoint)")
    try:
        return path.read_bytes()
    except OSError as e:
        raise CheckpointError(path, f"cannot read the checkpoint ({e.strerror or e})") from e


def checkpoint_from_bytes(
    data: bytes, path: str | os.PathLike, map_location: str | torch.device = "cpu"
) -> dict[str, Any]:
    """The checkpoint dict of a file's ``data`` (read from ``path``, which messages name), checked as
    :func:`load_checkpoint` checks it."""
    path = Path(path)
    import torch

    try:
        state = torch.load(io.BytesIO(data), map_location=map_location, weights_only=True)
    except Exception as e:  # torch raises RuntimeError, EOFError, UnpicklingError, ... for bad files
        raise CheckpointError(path, f"not a readable checkpoint (corrupt or truncated: {type(e).__name__})") from e
    if not isinstance(state, dict) or state.get("format") != FORMAT:
        found = state.get("format") if isinstance(state, dict) else type(state).__name__
        raise CheckpointError(path, f"is not a php checkpoint (format {found!r}, expected {FORMAT!r})")
    for key in ("model", "model_config", "label_config"):
        if key not in state:
            raise CheckpointError(path, f"has no {key!r} entry")
    return state
