"""The one PNG writer: an image to a file through a temporary name beside it."""

from __future__ import annotations

import os
from pathlib import Path

import cv2
import numpy as np


def write_png(path: str | os.PathLike, image: np.ndarray, *, bgr: bool = False, compression: int = 9) -> Path:
    """Write ``image`` (H, W, 3) uint8 to ``path`` as PNG; returns the path.

    The file is written as ``.<name>.tmp.png`` in the same folder and renamed, so ``path``
    is never a partial file. The folder must exist.

    :param bgr: ``image`` is in OpenCV's BGR order (the town maps, the evaluation summary);
        by default it is RGB (every other picture)
    :param compression: zlib level, 0-9: 9 is the smallest file; 3 writes in about a tenth
        of the time for a file about a quarter larger (``php export --png``, a picture per frame)
    :raises OSError: the file cannot be written
    """
    path = Path(path)
    tmp = path.with_name(f".{path.name}.tmp.png")
    pixels = image if bgr else cv2.cvtColor(image, cv2.COLOR_RGB2BGR)
    try:
        ok = cv2.imwrite(str(tmp), pixels, [cv2.IMWRITE_PNG_COMPRESSION, compression])
    except cv2.error:
        ok = False
    if not ok:
        tmp.unlink(missing_ok=True)
        raise OSError(f"{path}: cannot write PNG")
    tmp.replace(path)
    return path
