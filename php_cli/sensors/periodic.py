"""Windows of periodic images: a window at any offset into an image that repeats with its own size.

The ground's blotch texture is stored as whole periods; a frame's ground texture is a
window of it at the frame's offset, which covers at most a few copies of what is stored.
"""

from __future__ import annotations

from collections.abc import Iterator

import numpy as np


def periodic_blocks(offset: tuple[int, int], size: tuple[int, int], period: tuple[int, int]) -> Iterator[tuple]:
    """``(dst, src)`` slice pairs that tile the window ``size`` (rows, cols) starting at ``offset`` in an
    image periodic in ``period``: ``window[dst] = period_image[src]`` for every pair."""
    (oy, ox), (h, w), (py, px) = offset, size, period
    for r0, r1, s0 in _runs(oy % py, h, py):
        for c0, c1, t0 in _runs(ox % px, w, px):
            yield np.s_[r0:r1, c0:c1], np.s_[s0 : s0 + r1 - r0, t0 : t0 + c1 - c0]


def periodic_window(image: np.ndarray, offset: tuple[int, int], size: tuple[int, int]) -> np.ndarray:
    """A copy of the window ``size`` at ``offset`` of ``image`` repeated in both directions."""
    out = np.empty((*size, *image.shape[2:]), image.dtype)
    for dst, src in periodic_blocks(offset, size, image.shape[:2]):
        out[dst] = image[src]
    return out


def _runs(start: int, length: int, period: int) -> Iterator[tuple[int, int, int]]:
    """Stretches ``(dst0, dst1, src0)`` of ``length`` positions from ``start`` in a ``period``."""
    done = 0
    while done < length:
        src = (start + done) % period
        n = min(length - done, period - src)
        yield done, done + n, src
        done += n
