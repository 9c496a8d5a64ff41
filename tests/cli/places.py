"""An output folder the user cannot write, for the tests of ``-o`` in such a place."""

from __future__ import annotations

import os
from pathlib import Path

import pytest


def unwritable_folder(path: Path, monkeypatch: pytest.MonkeyPatch) -> Path:
    """Make ``path`` a folder the user cannot write: mode 0555, and for root (who writes anyway)
    ``os.access`` answers no for it, as it does for anyone else."""
    path.mkdir()
    path.chmod(0o555)
    if os.geteuid() == 0:
        real = os.access

        def access(p, mode, *args, **kwargs):
            if Path(p).resolve() == path.resolve() and mode & os.W_OK:
                return False
            return real(p, mode, *args, **kwargs)

        monkeypatch.setattr(os, "access", access)
    return path
