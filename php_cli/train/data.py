"""Training frames in memory: images decoded and resized once (or kept encoded), labels as tensors.

:class:`FrameCache` reads one or more labelled datasets (``LabelledDataset.batch``) a
chunk at a time. With ``image_cache="decoded"`` it resizes every camera image to the
network's input size with the same function inference uses (``php_cli.model.inputs``)
and keeps (N, n_cam, 3, H, W) uint8, so the training loop does no JPEG work (40,000
frames x 5 x 128x128 is 9.8 GB). With ``"jpeg"`` it keeps the datasets' own encoded bytes
(:class:`EncodedViews`, about a sixth of that at 224x224) and decodes and resizes each
batch when it is drawn: the same pixels, bought with decode time per step instead of
memory. ``"auto"`` (:func:`choose_image_cache`) keeps them decoded when that takes at most
half the memory the machine has free. For the
end-to-end baseline (``waypoints=(K, dt)``) the labels also hold ``ego_speed`` (N,) [m/s],
``waypoints`` (N, K, 2) [m] and ``waypoint_valid`` (N, K) (``php_cli.train.waypoints``).

:func:`sample_weights` balances what the training mix under-represents (the signal is
"none" on most frames, red on 3.3 % of the default town list's and 8.1 % of the
town-weighted set's, ``docs/model.md``; few frames hold a junction lane): a frame's
weight is the inverse frequency of its signal class, to the power ``balance``,
times ``1 + junction_boost`` when it holds a junction lane.
"""

from __future__ import annotations

import os
import sys
from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np
import torch

from php_cli.dataset.format import DatasetError
from php_cli.label.config import LabelConfig
from php_cli.label.reader import LabelledDataset, decode_image
from php_cli.model.inputs import prepare_views, resize_image
from php_cli.model.layout import check_fits
from php_cli.progress import progress_bar
from php_cli.train.waypoints import dataset_waypoints

LABEL_TENSORS = ("points", "valid", "int", "dir", "occ", "plan", "speed", "signal", "target_point")
E2E_TENSORS = ("ego_speed", "waypoints", "waypoint_valid")  # the end-to-end baseline's inputs and targets
IMAGE_CACHES = ("auto", "decoded", "jpeg")


class EncodedViews:
    """(N, n_cam) camera images kept as encoded bytes in one buffer; indexing decodes and resizes.

    ``views[idx]`` (idx: (B,) frame numbers; a single number gives one (n_cam, 3, h, w)
    frame) is the (B, n_cam, 3, h, w) uint8 tensor that decoding every image once and
    indexing the stack would give: the same ``decode_image`` and ``resize_image`` calls,
    made per draw.
    """

    def __init__(self, n_cam: int, size: tuple[int, int]) -> None:
        self.n_cam, self.size = int(n_cam), (int(size[0]), int(size[1]))
        self._parts: list[bytes] = []
        self._lengths: list[int] = []
        self.buffer = np.zeros(0, np.uint8)
        self.offsets = np.zeros(1, np.int64)

    def append(self, frames: Sequence[Sequence[bytes]]) -> None:
        """Add frames, each its n_cam images' bytes in camera order (then :meth:`seal`)."""
        for views in frames:
            if len(views) != self.n_cam:
                raise ValueError(f"a frame has {len(views)} images, not {self.n_cam}")
            self._parts.extend(views)
            self._lengths.extend(len(b) for b in views)

    def seal(self) -> EncodedViews:
        """Join the appended bytes into one buffer (no per-image Python objects kept)."""
        self.buffer = np.frombuffer(b"".join(self._parts), np.uint8)
        self.offsets = np.concatenate([[0], np.cumsum(self._lengths, dtype=np.int64)])
        self._parts, self._lengths = [], []
        return self

    @property
    def nbytes(self) -> int:
        return int(self.buffer.nbytes + self.offsets.nbytes)

    def __len__(self) -> int:
        return (len(self.offsets) - 1) // self.n_cam

    def __getitem__(self, idx: torch.Tensor | np.ndarray | Sequence[int]) -> torch.Tensor:
        scalar = np.ndim(idx) == 0
        frames = np.asarray(idx, np.int64).reshape(-1)
        n = len(self)
        if np.any((frames < 0) | (frames >= n)):
            raise IndexError(f"frame index out of range for {n} cached frames")
        w, h = self.size
        out = np.empty((len(frames), self.n_cam, 3, h, w), np.uint8)
        for i, f in enumerate(frames.tolist()):
            for c in range(self.n_cam):
                j = f * self.n_cam + c
                image = decode_image(self.buffer[self.offsets[j] : self.offsets[j + 1]].tobytes(), "the image cache")
                out[i, c] = resize_image(image, self.size).transpose(2, 0, 1)
        return torch.from_numpy(out[0] if scalar else out)


def available_memory() -> int:
    """Bytes of memory free for new work (``MemAvailable``; 0 when it cannot be read)."""
    try:
        with open("/proc/meminfo") as f:
            for line in f:
                if line.startswith("MemAvailable:"):
                    return int(line.split()[1]) * 1024
    except OSError:
        pass
    return 0


def decoded_bytes(frames: int, n_cam: int, size: tuple[int, int]) -> int:
    """The memory ``frames`` frames of ``n_cam`` (w, h) = ``size`` uint8 RGB views take decoded [bytes]."""
    return frames * n_cam * 3 * int(size[0]) * int(size[1])


def choose_image_cache(mode: str, frames: int, n_cam: int, size: tuple[int, int], free: int | None = None) -> str:
    """``mode`` as given, or for ``"auto"``: ``"decoded"`` when the decoded frames (:func:`decoded_bytes`)
    take at most half of ``free`` (default: :func:`available_memory`; unknown: decoded), else ``"jpeg"``."""
    if mode not in IMAGE_CACHES:
        raise ValueError(f"image_cache must be one of {', '.join(IMAGE_CACHES)}, not {mode!r}")
    if mode != "auto":
        return mode
    free = available_memory() if free is None else free
    return "decoded" if not free or decoded_bytes(frames, n_cam, size) <= free // 2 else "jpeg"


@dataclass
class FrameCache:
    images: torch.Tensor | EncodedViews  # (N, n_cam, 3, H, W) uint8, or the same kept encoded
    target_point: torch.Tensor  # (N, 2) float32 [m]
    labels: dict[str, torch.Tensor]  # LABEL_TENSORS -> (N, ...)
    label_config: LabelConfig
    cameras: tuple[str, ...]
    sources: list[dict]  # per dataset: path, frames, fingerprint

    def __len__(self) -> int:
        return len(self.images)

    def batch(self, idx: torch.Tensor) -> tuple[torch.Tensor, torch.Tensor, dict[str, torch.Tensor]]:
        return self.images[idx], self.target_point[idx], {k: v[idx] for k, v in self.labels.items()}


def _fingerprint(ds: LabelledDataset) -> str:
    from php_cli.label.dataset import raw_fingerprint

    try:
        return raw_fingerprint(ds.labels)
    except (DatasetError, OSError, KeyError, ValueError):
        return ""


def open_datasets(paths: Sequence[str | os.PathLike]) -> list[LabelledDataset]:
    """Open labelled datasets that are not empty (whether a network fits each: ``model.layout``)."""
    if not paths:
        raise DatasetError("-", "no training dataset given")
    out: list[LabelledDataset] = []
    for path in paths:
        from php_cli.dataset.reader import Dataset

        probe = Dataset(path)
        if probe.kind != "labelled":
            probe.close()
            raise DatasetError(path, f"is a {probe.kind} dataset; php train needs a labelled one (run php label on it)")
        probe.close()
        ds = LabelledDataset(path)
        if len(ds) == 0:
            raise DatasetError(ds.root, "has no frames")
        out.append(ds)
    return out


def load_frames(
    datasets: Sequence[LabelledDataset],
    cameras: Sequence[str],
    size: tuple[int, int],
    *,
    chunk: int = 64,
    progress: bool = True,
    limit: int | None = None,
    waypoints: tuple[int, float] | None = None,
    image_cache: str = "decoded",
) -> FrameCache:
    """Read every frame of ``datasets`` (the first ``limit`` when given) into memory.

    :param waypoints: (count, dt [s]) of the expert's future positions to add to the labels (the
        end-to-end baseline's targets, with the ego's speed); None: the double-edge labels alone
    :param image_cache: ``"decoded"`` (decode and resize now), ``"jpeg"`` (keep the bytes, decode per
        batch) or ``"auto"`` (:func:`choose_image_cache`; the choice goes to stderr)
    """
    total = sum(len(d) for d in datasets)
    total = min(total, limit) if limit else total
    w, h = size
    free = available_memory() if image_cache == "auto" else 0
    mode = choose_image_cache(image_cache, total, len(cameras), size, free=free)
    if image_cache == "auto" and progress:
        gb = decoded_bytes(total, len(cameras), size) / 1e9
        print(f"image cache: {mode} ({total} frames decoded would take {gb:.1f} GB, {free / 1e9:.1f} GB free)",
              file=sys.stderr)  # fmt: skip
    encoded = EncodedViews(len(cameras), size) if mode == "jpeg" else None
    images = torch.empty((0 if encoded else total, len(cameras), 3, h, w), dtype=torch.uint8)
    target = torch.empty((total, 2), dtype=torch.float32)
    keys = (*LABEL_TENSORS, *(E2E_TENSORS if waypoints else ()))
    labels: dict[str, list[np.ndarray]] = {k: [] for k in keys}
    sources, at = [], 0
    bar = progress_bar(total, "decode", "frame", enabled=progress, leave=False)
    for ds in datasets:
        check_fits("the network", None, cameras, ds.root, None, ds.camera_names)
        n = min(len(ds), total - at)
        if waypoints:  # from every frame of the dataset, so that a --limit cut keeps the futures it has
            wp, wp_valid = dataset_waypoints(ds, *waypoints)
            labels["waypoints"].append(wp[:n])
            labels["waypoint_valid"].append(wp_valid[:n])
        for start in range(0, n, chunk):
            idx = np.arange(start, min(start + chunk, n))
            k = len(idx)
            b = ds.batch(idx, images=encoded is None)
            if encoded is not None:
                data = ds.encoded_images(idx, cameras)
                encoded.append(list(zip(*(data[c] for c in cameras), strict=True)))
            else:
                images[at : at + k] = torch.from_numpy(prepare_views(b["images"], cameras, size))
            target[at : at + k] = torch.from_numpy(np.array(b["target_point"], np.float32))
            for key in LABEL_TENSORS:
                labels[key].append(np.array(b["label"][key]))
            if waypoints:
                labels["ego_speed"].append(np.asarray(b["ego_speed"], np.float32))
            at += k
            bar.update(k)
        sources.append({"path": str(ds.root), "frames": int(n), "fingerprint": _fingerprint(ds)})
        if at >= total:
            break
    bar.close()
    stacked = {k: torch.from_numpy(np.ascontiguousarray(np.concatenate(v))) for k, v in labels.items()}
    stacked["valid"] = stacked["valid"].bool()
    if waypoints:
        stacked["waypoint_valid"] = stacked["waypoint_valid"].bool()
    views = encoded.seal() if encoded is not None else images
    return FrameCache(views, target, stacked, datasets[0].config, tuple(cameras), sources)


def sample_weights(cache: FrameCache, balance: float = 0.5, junction_boost: float = 1.0) -> torch.Tensor:
    """(N,) sampling weights: rare signal classes and junction frames drawn more often."""
    signal = cache.labels["signal"].long()
    counts = torch.bincount(signal, minlength=4).float().clamp_min(1.0)
    w = (counts.sum() / counts)[signal] ** balance
    junction = (cache.labels["int"].bool() & cache.labels["valid"]).any(1)
    return w * (1.0 + junction_boost * junction.float())
