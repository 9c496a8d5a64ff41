"""One dataset frame as a picture (``php view``): panels per dataset kind, laid out in rows.

``VIEWS`` maps a dataset kind to the ``"module:function"`` that draws it, imported only
when used, so another kind plugs in with one line (the labelled dataset's BEV label
panels, say). A view function takes ``(dataset, episode_index, frame_index, options)``
and returns rows of RGB panels; ``render_frame`` looks it up and tiles the rows
(:func:`php_cli.draw.tile`).
``raw_rows`` is the raw frame's part (camera strip, then the top-down scene) and can be
reused by other kinds whose frames carry the raw columns.
"""

from __future__ import annotations

import importlib
from collections.abc import Callable
from dataclasses import dataclass
from typing import Any

import cv2
import numpy as np

from php_cli.dataset.reader import Dataset
from php_cli.dataset.scene_codec import scene_from_row
from php_cli.draw.layout import Rows, tile
from php_cli.export.topdown import TopdownView, draw_topdown, put_text
from php_cli.sensors.render import compose_views

# dataset kind -> "module:function" drawing its frames; see the module docstring
VIEWS: dict[str, str] = {
    "raw": "php_cli.export.frame_view:raw_view",
}


@dataclass(frozen=True)
class ViewOptions:
    topdown_px: int = 448  # side of a top-down panel [px]
    metres: float = 80.0  # width of ground a top-down panel shows [m]


def view_function(kind: str) -> Callable[[Dataset, int, int, ViewOptions], Rows]:
    if kind not in VIEWS:
        raise KeyError(f"no view for {kind!r} datasets (views exist for: {', '.join(VIEWS)})")
    module, attr = VIEWS[kind].split(":")
    return getattr(importlib.import_module(module), attr)


def render_frame(ds: Dataset, episode_index: int, frame_index: int, options: ViewOptions | None = None) -> np.ndarray:
    """The picture of one frame, uint8 RGB; KeyError/IndexError for a missing episode or frame."""
    rows = view_function(ds.kind)(ds, episode_index, frame_index, options or ViewOptions())
    return tile(rows)


def decode_image(data: bytes) -> np.ndarray:
    """JPEG or PNG bytes to uint8 RGB."""
    img = cv2.imdecode(np.frombuffer(data, np.uint8), cv2.IMREAD_COLOR)
    if img is None:
        raise ValueError("undecodable image bytes")
    return cv2.cvtColor(img, cv2.COLOR_BGR2RGB)


def caption(row: dict[str, Any]) -> list[str]:
    """Text lines about a raw frame."""
    lines = [f"episode {row['episode_index']}  frame {row['frame_index']}  t {row['timestamp']:.1f} s"]
    lines.append(f"{row['town']}  seed {row['seed']}  {row['weather']}")
    lines.append(
        f"{row['ego.speed']:.1f} m/s  steer {row['control.steering']:+.3f} rad  acc {row['control.acceleration']:+.2f}"
    )
    return lines


def raw_rows(row: dict[str, Any], options: ViewOptions) -> Rows:
    """The raw part of a frame: the camera strip, then the captioned top-down scene."""
    images = {k.split(".", 1)[1]: decode_image(v) for k, v in row.items() if k.startswith("image.")}
    scene = scene_from_row(row)
    view = TopdownView(np.asarray(scene.ego_pose, float), options.topdown_px, options.metres, options.metres / 4)
    top = draw_topdown(scene, view=view)
    for i, line in enumerate(caption(row)):
        put_text(top, line, (8, 16 + 16 * i))
    return [[compose_views(images)], [top]]


def raw_view(ds: Dataset, episode_index: int, frame_index: int, options: ViewOptions) -> Rows:
    return raw_rows(ds.read_frame(episode_index, frame_index), options)
