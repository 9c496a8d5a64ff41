"""The frames ``php export`` reads: a raw or labelled dataset, a selection, batches of frames.

:class:`ExportSource` opens either kind of dataset. A labelled one is read through its
raw dataset (images, speed, target point, timestamps, scene state) joined by episode key,
with its labels beside; episodes are numbered as the dataset given numbers them.
:meth:`ExportSource.select` checks a selection of episodes and frames, and
:meth:`ExportSource.read` reads some frames of one episode, decoding images only when
asked (a ground-truth export without pictures decodes none).
"""

from __future__ import annotations

import os
from collections.abc import Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

from php_cli.dataset.format import DatasetError, read_info, shard_path
from php_cli.dataset.reader import Dataset
from php_cli.dataset.scene_codec import scenes_from_columns
from php_cli.label.config import LabelConfig
from php_cli.label.dataset import SCENE_COLUMNS
from php_cli.label.double_edge import DoubleEdgeLabel, unstack_label
from php_cli.label.reader import IMAGE_PREFIX, LabelledDataset, decode_image, rig_from_info
from php_cli.sensors.camera import CAMERA_NAMES, CameraRig
from php_cli.world.scene import SceneState

Selection = list[tuple[int, list[int]]]  # (episode_index, frame indexes within it), in export order


def ranges(indexes: Sequence[int]) -> str:
    """``[0, 1, 2, 5]`` -> ``"0..2, 5"``."""
    parts, start = [], None
    for i, v in enumerate(indexes):
        if start is None:
            start = v
        if i + 1 == len(indexes) or indexes[i + 1] != v + 1:
            parts.append(str(start) if start == v else f"{start}..{v}")
            start = None
    return ", ".join(parts) or "none"


@dataclass
class FrameBatch:
    """Some frames of one episode."""

    meta: list[dict[str, Any]]  # per frame: episode_index, frame_index, town, seed, weather, timestamp [s]
    target_point: np.ndarray  # (B, 2) float32 [m], ego frame
    ego_speed: np.ndarray  # (B,) float32 [m/s]
    images: dict[str, np.ndarray] | None  # camera name -> (B, H, W, 3) uint8 RGB
    labels: list[DoubleEdgeLabel] | None  # a labelled dataset's labels
    scenes: list[SceneState] | None  # the stored scene state (agents for the occ panel)

    def __len__(self) -> int:
        return len(self.meta)


class ExportSource:
    """A raw or labelled dataset opened for export."""

    def __init__(self, root: str | os.PathLike) -> None:
        """:raises DatasetError: not a readable dataset (or a labelled one whose raw dataset is gone)"""
        self.root = Path(root)
        self.kind = read_info(self.root).get("kind")
        self.labelled: LabelledDataset | None = None
        self.config: LabelConfig | None = None  # a labelled dataset's label configuration
        if self.kind == "labelled":
            self.labelled = LabelledDataset(self.root)
            self.raw, self.index, self.config = self.labelled.raw, self.labelled.labels, self.labelled.config
        else:
            self.raw = self.index = Dataset(self.root)
        names = [c[len(IMAGE_PREFIX) :] for c in self.raw.features if c.startswith(IMAGE_PREFIX)]
        self.camera_names: list[str] = [n for n in CAMERA_NAMES if n in names] + [
            n for n in names if n not in CAMERA_NAMES
        ]
        self.rig: CameraRig | None = rig_from_info(self.raw.info.get("cameras"))
        features = self.raw.features
        self._speed = "ego.speed" if "ego.speed" in features else "scene.ego_speed"
        self._target = "target_point" if "target_point" in features else "scene.target_point"
        self._timestamp = "timestamp" if "timestamp" in features else None
        self._raw_episode = self._raw_episodes()

    def _raw_episodes(self) -> dict[int, int]:
        """Episode index of this dataset -> that of its raw dataset (the same key)."""
        if self.index is self.raw:
            return {e: e for e in self.raw.episode_indexes()}
        fields = self.index.key_fields
        by_key = {tuple(self.raw.episode_key(e).get(f) for f in fields): e for e in self.raw.episode_indexes()}
        return {
            e: by_key[tuple(self.index.episode_key(e).get(f) for f in fields)] for e in self.index.episode_indexes()
        }

    def frames(self, episode_index: int) -> int:
        return int(self.index.episode_meta(episode_index)["frames"])

    def select(self, episodes: Sequence[int] | None = None, frames: Sequence[int] | None = None) -> Selection:
        """The frames to export: ``episodes`` (default all), and of each ``frames`` (default all).

        :raises DatasetError: an episode or frame that does not exist, or nothing to export
        """
        known = self.index.episode_indexes()
        chosen = sorted(set(episodes)) if episodes is not None else known
        for e in chosen:
            if e not in known:
                raise DatasetError(self.root, f"no episode {e} (episodes: {ranges(known)})")
        out = []
        for e in chosen:
            n = self.frames(e)
            picked = sorted(set(frames)) if frames is not None else list(range(n))
            bad = [f for f in picked if not 0 <= f < n]
            if bad:
                span = f"0..{n - 1}" if n else "none"
                raise DatasetError(self.root, f"episode {e} has {n} frames ({span}), not frame {bad[0]}")
            if picked:
                out.append((e, picked))
        if not out:
            raise DatasetError(self.root, "has no frames to export")
        return out

    def read(
        self, episode_index: int, frames: Sequence[int], *, images: bool, scenes: bool, labels: bool
    ) -> FrameBatch:
        """Frames ``frames`` of episode ``episode_index``.

        :param images: decode the camera images
        :param scenes: read the stored scene state
        :param labels: read the labels (a labelled dataset only)
        """
        raw_e = self._raw_episode[episode_index]
        columns = [self._speed, self._target] + ([self._timestamp] if self._timestamp else [])
        columns += [IMAGE_PREFIX + n for n in self.camera_names] if images else []
        columns += list(SCENE_COLUMNS) if scenes else []
        table = self.raw.episode(raw_e, columns).take(np.asarray(frames, np.int64))
        key = self.index.episode_key(episode_index)
        ident = {k: key[k] for k in ("town", "seed", "weather") if k in key}
        stamps = table.column(self._timestamp).to_pylist() if self._timestamp else [None] * len(frames)
        meta = []
        for f, t in zip(frames, stamps, strict=True):
            m = {"episode_index": int(episode_index), "frame_index": int(f), **ident}
            if t is not None:
                m["timestamp"] = float(t)
            meta.append(m)
        batch = FrameBatch(
            meta=meta,
            target_point=np.asarray(table.column(self._target).to_pylist(), np.float32).reshape(-1, 2),
            ego_speed=np.asarray(table.column(self._speed).to_pylist(), np.float32),
            images=None,
            labels=None,
            scenes=scenes_from_columns(table.select(list(SCENE_COLUMNS))) if scenes else None,
        )
        if images:
            where = shard_path(self.raw.root, int(self.raw.episode_meta(raw_e)["shard"]))
            batch.images = {}
            for name in self.camera_names:
                decoded = [decode_image(b, where) for b in table.column(IMAGE_PREFIX + name).to_pylist()]
                if len({im.shape for im in decoded}) > 1:
                    raise DatasetError(where, f"camera {name!r} images differ in size within one episode")
                batch.images[name] = np.stack(decoded)
        if labels and self.labelled is not None:
            stacked = self.labelled.labels_batch([self.labelled.index(episode_index, f) for f in frames])
            batch.labels = [unstack_label(stacked, i) for i in range(len(frames))]
        return batch

    def close(self) -> None:
        if self.labelled is not None:
            self.labelled.close()
        self.raw.close()

    def __enter__(self) -> ExportSource:
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()
