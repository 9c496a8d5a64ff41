"""Reading a labelled dataset joined with its raw dataset: one call gives a training sample.

``LabelledDataset(root)`` opens the labelled folder, finds its raw dataset (``raw`` in
``meta/info.json``: the path relative to the labelled folder first, then the absolute
one; or the ``raw`` argument), checks the raw content fingerprint and pairs every
labelled episode with the raw episode of the same key. Frames are numbered ``0..len-1``
over episodes in ``episode_index`` order. Rows are read a Parquet row group at a time
and the last few groups are kept, so reading frames in order touches each group once.
"""

from __future__ import annotations

import os
from collections import OrderedDict
from collections.abc import Sequence
from pathlib import Path
from typing import Any

import cv2
import numpy as np
import pyarrow as pa
import pyarrow.parquet as pq

from php_cli.dataset.format import INFO_PATH, DatasetError, shard_path
from php_cli.dataset.reader import Dataset
from php_cli.dataset.scene_codec import scenes_from_columns
from php_cli.label.columns import PREFIX, columns_to_batch
from php_cli.label.config import LabelConfig
from php_cli.label.dataset import SCENE_COLUMNS, open_raw, raw_fingerprint
from php_cli.label.double_edge import LABEL_KEYS, DoubleEdgeLabel, unstack_label
from php_cli.sensors.camera import CAMERA_NAMES, CameraConfig, CameraRig
from php_cli.world.scene import SceneState

IMAGE_PREFIX = "image."
LABEL_COLUMNS = tuple(PREFIX + k for k in LABEL_KEYS)
_CACHED_GROUPS = 4


def decode_image(data: bytes, where: str | os.PathLike) -> np.ndarray:
    """Encoded JPEG/PNG bytes to an (H, W, 3) uint8 RGB image."""
    image = cv2.imdecode(np.frombuffer(data, np.uint8), cv2.IMREAD_COLOR) if data else None
    if image is None:
        raise DatasetError(where, "holds an image that does not decode")
    return cv2.cvtColor(image, cv2.COLOR_BGR2RGB)


def rig_from_info(cameras: Any) -> CameraRig | None:
    """The camera rig a raw dataset's ``cameras`` entry describes, or None when it names none.

    Accepts ``CameraRig.to_dict()`` (``{"cameras": [...]}``), a list of camera dicts, or a
    map from camera name to camera dict.
    """
    if isinstance(cameras, dict) and isinstance(cameras.get("cameras"), list):
        cameras = cameras["cameras"]
    if isinstance(cameras, dict):
        cameras = [{"name": name, **c} for name, c in cameras.items() if isinstance(c, dict)]
    if not isinstance(cameras, list) or not cameras:
        return None
    return CameraRig(tuple(CameraConfig.from_dict(c) for c in cameras))


class _Rows:
    """Row access to one dataset's shards by (shard, row), a row group at a time, with a small cache."""

    def __init__(self, ds: Dataset) -> None:
        self.ds = ds
        self._files: dict[int, tuple[pq.ParquetFile, np.ndarray]] = {}
        self._groups: OrderedDict[tuple, pa.Table] = OrderedDict()

    def _file(self, shard: int) -> tuple[pq.ParquetFile, np.ndarray]:
        if shard not in self._files:
            path = shard_path(self.ds.root, shard)
            try:
                pf = pq.ParquetFile(path, page_checksum_verification=True)
            except (OSError, pa.ArrowException) as e:
                raise DatasetError(path, f"not readable as Parquet ({e})") from e
            md = pf.metadata
            starts = np.cumsum([0] + [md.row_group(g).num_rows for g in range(md.num_row_groups)])
            self._files[shard] = (pf, starts)
        return self._files[shard]

    def _group(self, shard: int, group: int, columns: tuple[str, ...]) -> pa.Table:
        key = (shard, group, columns)
        if key in self._groups:
            self._groups.move_to_end(key)
            return self._groups[key]
        pf, _ = self._file(shard)
        try:
            table = pf.read_row_group(group, columns=list(columns))
        except (OSError, pa.ArrowException) as e:
            raise DatasetError(shard_path(self.ds.root, shard), f"not readable as Parquet ({e})") from e
        self._groups[key] = table
        while len(self._groups) > _CACHED_GROUPS:
            self._groups.popitem(last=False)
        return table

    def take(self, shards: np.ndarray, rows: np.ndarray, columns: Sequence[str]) -> pa.Table:
        """The rows ``(shards[i], rows[i])``, in that order."""
        columns = tuple(columns)
        parts, order = [], []
        located: dict[tuple[int, int], list[int]] = {}
        for i, (shard, row) in enumerate(zip(shards.tolist(), rows.tolist(), strict=True)):
            _, starts = self._file(shard)
            group = int(np.searchsorted(starts, row, side="right")) - 1
            if not 0 <= group < len(starts) - 1:
                raise DatasetError(shard_path(self.ds.root, shard), f"has no row {row}")
            located.setdefault((shard, group), []).append(i)
        for (shard, group), items in located.items():
            start = self._files[shard][1][group]
            table = self._group(shard, group, columns)
            parts.append(table.take(pa.array(rows[items] - start)))
            order.extend(items)
        table = pa.concat_tables(parts) if parts else self._empty(columns)
        return table.take(pa.array(np.argsort(np.asarray(order, np.int64), kind="stable")))

    def _empty(self, columns: tuple[str, ...]) -> pa.Table:
        shards = self.ds.shard_numbers()
        if not shards:  # a dataset with no frames: no schema to take types from
            return pa.table({c: pa.array([]) for c in columns})
        return self._file(shards[0])[0].schema_arrow.empty_table().select(list(columns))


class LabelledDataset:
    """A labelled dataset and its raw dataset, read as one: ``frame(i)``, ``batch(indices)``, ``len``."""

    def __init__(self, root: str | os.PathLike, raw: str | os.PathLike | None = None, *, verify: bool = True) -> None:
        """
        :param root: the labelled dataset folder
        :param raw: the raw dataset, when it is not where the labelled info says (moved)
        :param verify: refuse a raw dataset whose content fingerprint differs from the one labelled
        """
        self.labels = Dataset(root)
        self.root = self.labels.root
        self.info = self.labels.info
        if self.labels.kind != "labelled":
            raise DatasetError(self.root, f"is a {self.labels.kind} dataset, not a labelled one")
        try:
            self.config = LabelConfig.from_dict(dict(self.info.get("config") or {}))
        except (TypeError, ValueError) as e:
            raise DatasetError(self.root / INFO_PATH, f"bad label config ({e})") from e
        ref = self.info.get("raw") or {}
        self.raw = open_raw(self._find_raw(ref, raw), check=False)
        if verify and ref.get("fingerprint") and raw_fingerprint(self.raw) != ref["fingerprint"]:
            raise DatasetError(
                self.raw.root, f"raw dataset changed since {self.root} was labelled (content fingerprint differs)"
            )
        self._join()
        features = self.raw.features
        names = [c[len(IMAGE_PREFIX) :] for c in features if c.startswith(IMAGE_PREFIX)]
        self.camera_names: list[str] = [n for n in CAMERA_NAMES if n in names] + [
            n for n in names if n not in CAMERA_NAMES
        ]
        self._speed = "ego.speed" if "ego.speed" in features else "scene.ego_speed"
        self._target = "target_point" if "target_point" in features else None
        self._label_rows, self._raw_rows = _Rows(self.labels), _Rows(self.raw)

    def _find_raw(self, ref: dict[str, Any], raw: str | os.PathLike | None) -> Path:
        if raw is not None:
            return Path(raw)
        if not ref.get("path"):
            raise DatasetError(self.root / INFO_PATH, "names no raw dataset; pass the raw dataset's folder")
        candidates = []
        if ref.get("relative_path"):
            candidates.append(Path(os.path.normpath(self.root / ref["relative_path"])))
        candidates.append(Path(ref["path"]))
        for path in candidates:
            if (path / INFO_PATH).is_file():
                return path
        raise DatasetError(
            ref["path"], f"raw dataset of {self.root} not found (moved or deleted?); pass its new folder as raw="
        )

    def _join(self) -> None:
        """Pair each labelled episode with the raw episode of the same key."""
        key_fields = self.labels.key_fields
        raw_by_key = {}
        for index in self.raw.episode_indexes():
            key = self.raw.episode_key(index)
            raw_by_key[tuple(key.get(f) for f in key_fields)] = self.raw.episode_meta(index)
        rows = []
        for index in self.labels.episode_indexes():
            meta = self.labels.episode_meta(index)
            ident = tuple(meta.get(f) for f in key_fields)
            raw_meta = raw_by_key.get(ident)
            if raw_meta is None:
                named = dict(zip(key_fields, ident, strict=True))
                raise DatasetError(self.raw.root, f"has no episode {named}, which {self.root} labels")
            if raw_meta["frames"] != meta["frames"]:
                raise DatasetError(
                    self.raw.root,
                    f"episode {index} has {raw_meta['frames']} frames, {self.root} labels {meta['frames']}",
                )
            rows.append(
                (index, meta["frames"], meta["shard"], meta["row_start"], raw_meta["shard"], raw_meta["row_start"])
            )
        table = np.asarray(rows, np.int64).reshape(-1, 6)
        self._episode, frames = table[:, 0], table[:, 1]
        self._label_shard, self._label_start, self._raw_shard, self._raw_start = table[:, 2:].T
        self._offsets = np.concatenate([[0], np.cumsum(frames)])

    # -- indexing ----------------------------------------------------------------------

    def __len__(self) -> int:
        return int(self._offsets[-1])

    def _episode_of(self, indices: np.ndarray) -> np.ndarray:
        n = len(self)
        if np.any((indices < -n) | (indices >= n)):
            bad = indices[(indices < -n) | (indices >= n)][0]
            raise IndexError(f"{self.root}: frame {bad} out of range (dataset has {n} frames)")
        return np.searchsorted(self._offsets, indices % n if n else indices, side="right") - 1

    def locate(self, i: int) -> tuple[int, int]:
        """``(episode_index, frame_index)`` of frame ``i``."""
        e, within, *_ = self._rows([i])
        return int(self._episode[e[0]]), int(within[0])

    def index(self, episode_index: int, frame_index: int) -> int:
        """The frame number of ``(episode_index, frame_index)``."""
        hit = np.flatnonzero(self._episode == episode_index)
        if not len(hit):
            raise KeyError(f"{self.root}: no episode {episode_index}")
        e = int(hit[0])
        frames = self._offsets[e + 1] - self._offsets[e]
        if not 0 <= frame_index < frames:
            raise IndexError(f"{self.root}: episode {episode_index} has {frames} frames, not {frame_index + 1}")
        return int(self._offsets[e] + frame_index)

    def _rows(self, indices: Sequence[int] | np.ndarray) -> tuple[np.ndarray, ...]:
        indices = np.asarray(indices, np.int64).reshape(-1)
        e = self._episode_of(indices)
        within = indices % max(len(self), 1) - self._offsets[e]
        return (
            e,
            within,
            self._label_shard[e],
            self._label_start[e] + within,
            self._raw_shard[e],
            self._raw_start[e] + within,
        )

    # -- reading -----------------------------------------------------------------------

    def labels_batch(self, indices: Sequence[int] | np.ndarray) -> dict[str, np.ndarray]:
        """Labels only, stacked (``label_batch`` form); the raw dataset is not read."""
        _, _, shard, row, _, _ = self._rows(indices)
        table = self._label_rows.take(shard, row, LABEL_COLUMNS)
        return columns_to_batch({n: table.column(n) for n in LABEL_COLUMNS}, self.config)

    def ego_track(self, indices: Sequence[int] | np.ndarray) -> dict[str, np.ndarray]:
        """Where and when the ego was at frames ``indices``, from the raw dataset (the end-to-end
        baseline's waypoints are the ego's later positions, ``php_cli.train.waypoints``).

        :return: ``episode_index`` (B,) int64, ``timestamp`` (B,) float64 [s] and ``ego_pose``
            (B, 3) float64 [m, m, rad], world frame
        """
        e, _, _, _, shard, row = self._rows(indices)
        table = self._raw_rows.take(shard, row, ["timestamp", "scene.ego_pose"])
        return {
            "episode_index": self._episode[e].copy(),
            "timestamp": np.asarray(table.column("timestamp").to_numpy(zero_copy_only=False), np.float64),
            "ego_pose": np.asarray(table.column("scene.ego_pose").to_pylist(), np.float64).reshape(-1, 3),
        }

    def label(self, i: int) -> DoubleEdgeLabel:
        """The label of frame ``i``."""
        return unstack_label(self.labels_batch([i]), 0)

    def scene(self, i: int) -> SceneState:
        """The stored scene state of frame ``i`` (what its label was computed from)."""
        _, _, _, _, shard, row = self._rows([i])
        return scenes_from_columns(self._raw_rows.take(shard, row, SCENE_COLUMNS))[0]

    def batch(self, indices: Sequence[int] | np.ndarray, images: bool = True) -> dict[str, Any]:
        """Frames ``indices`` stacked, everything training needs.

        :param images: False: no image is read or decoded (``images`` is empty)
        :return: ``episode_index`` (B,) and ``frame_index`` (B,) int64; ``images``: camera name
            -> (B, H, W, 3) uint8 RGB; ``target_point`` (B, 2) float32 [m], ego frame;
            ``ego_speed`` (B,) float32 [m/s]; ``label``: ``LABEL_KEYS`` -> (B, ...) arrays
        """
        e, within, _, _, shard, row = self._rows(indices)
        cameras = self.camera_names if images else ()
        columns = [IMAGE_PREFIX + n for n in cameras] + [self._speed]
        columns += [self._target] if self._target else []
        table = self._raw_rows.take(shard, row, columns)
        label = self.labels_batch(indices)
        decoded_views = {}
        for name in cameras:
            data = table.column(IMAGE_PREFIX + name).to_pylist()
            decoded = [decode_image(b, shard_path(self.raw.root, s)) for b, s in zip(data, shard.tolist(), strict=True)]
            if len({im.shape for im in decoded}) > 1:
                raise DatasetError(self.raw.root, f"camera {name!r} images differ in size within one batch")
            decoded_views[name] = np.stack(decoded) if decoded else np.zeros((0, 0, 0, 3), np.uint8)
        if self._target:
            target = np.asarray(table.column(self._target).to_pylist(), np.float32).reshape(-1, 2)
        else:
            target = label["target_point"].copy()
        return {
            "episode_index": self._episode[e].copy(),
            "frame_index": within,
            "images": decoded_views,
            "target_point": target,
            "ego_speed": np.asarray(table.column(self._speed).to_numpy(zero_copy_only=False), np.float32),
            "label": label,
        }

    def encoded_images(self, indices: Sequence[int] | np.ndarray, cameras: Sequence[str]) -> dict[str, list[bytes]]:
        """The stored (JPEG or PNG) bytes of ``cameras``' images of frames ``indices``, undecoded: camera
        name -> B byte strings (``decode_image`` turns one into the pixels :meth:`batch` gives)."""
        _, _, _, _, shard, row = self._rows(indices)
        missing = [c for c in cameras if c not in self.camera_names]
        if missing:
            raise DatasetError(self.raw.root, f"has no camera {', '.join(map(repr, missing))}")
        table = self._raw_rows.take(shard, row, [IMAGE_PREFIX + n for n in cameras])
        return {name: table.column(IMAGE_PREFIX + name).to_pylist() for name in cameras}

    def frame(self, i: int) -> dict[str, Any]:
        """Frame ``i``: as :meth:`batch` for one frame, with ``label`` a :class:`DoubleEdgeLabel`."""
        b = self.batch([i])
        return {
            "episode_index": int(b["episode_index"][0]),
            "frame_index": int(b["frame_index"][0]),
            "images": {name: im[0] for name, im in b["images"].items()},
            "target_point": b["target_point"][0],
            "ego_speed": float(b["ego_speed"][0]),
            "label": unstack_label(b["label"], 0),
        }

    def __getitem__(self, i: int) -> dict[str, Any]:
        return self.frame(i)

    @property
    def cameras(self) -> CameraRig | None:
        """The raw dataset's camera rig (intrinsics, mounting), when its info records one."""
        return rig_from_info(self.raw.info.get("cameras"))

    def close(self) -> None:
        self.labels.close()
        self.raw.close()
        self._label_rows, self._raw_rows = _Rows(self.labels), _Rows(self.raw)

    def __enter__(self) -> LabelledDataset:
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()
