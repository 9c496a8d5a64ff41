"""``php export`` as a library: a dataset's frames to double-edge documents (and pictures).

:func:`export_dataset` reads frames from a raw or labelled dataset (:mod:`.source`),
predicts them with a predictor (``php_cli.model.inference.Predictor``, or any object with
its attributes and ``predict_batch``) or takes the labels (``ground_truth=True``), runs
the interpreter on each (``php_cli.drive.interpreter.interpret``: Path, Speed, Stop) and
writes one format 1.1 document per frame (:mod:`.json_export`): ``OUT/<frame>.json``
files (``format="json"``), or ``OUT/frames.jsonl`` (``"jsonl"``), or JSONL lines to a
stream (``out=None``); with ``png`` also ``OUT/<frame>.png`` (:mod:`.figure`), where
``<frame>`` is ``episode-EEEEE-frame-FFFFF``. A predictor that does not fit the dataset
(:func:`php_cli.model.layout.check_fits`) is refused before anything is read. The folder
is built as a hidden sibling of OUT (``.OUT.tmp-PID``) and renamed into place at the end,
so OUT is never half-written; the next export to OUT removes the sibling a killed export
left.
"""

from __future__ import annotations

import json
import os
import shutil
import time
from collections.abc import Callable, Iterator, Mapping, Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import IO, Any, Protocol

import numpy as np

from php_cli.dataset.config_io import ConfigError
from php_cli.dataset.format import DatasetError, fsync_dir
from php_cli.drive.interpreter import InterpreterConfig, Trajectory, interpret
from php_cli.export.json_export import frame_document, ground_truth_object
from php_cli.export.source import ExportSource, FrameBatch
from php_cli.label.config import LabelConfig
from php_cli.label.double_edge import DoubleEdgeLabel
from php_cli.model.layout import check_predictor
from php_cli.model.prediction import Prediction
from php_cli.sensors.camera import CameraRig

FORMATS = ("json", "jsonl")
JSONL_NAME = "frames.jsonl"


class ExportError(DatasetError):
    """An export that cannot run as asked (a mismatched checkpoint, a bad selection, an occupied output)."""


class PredictorLike(Protocol):
    """What the exporter needs of ``php_cli.model.inference.Predictor``."""

    label_config: LabelConfig
    camera_names: tuple[str, ...]
    camera_rig: CameraRig | None
    min_score: float
    path: Any

    def predict_batch(self, images: Mapping[str, np.ndarray], target_point: np.ndarray) -> list[Prediction]: ...


@dataclass
class ExportConfig:
    format: str | None = field(default=None, metadata={
        "help": "json (a file per frame) or jsonl (a line per frame)", "choices": FORMATS,
        "default_help": "jsonl to stdout (-o -), else json"})  # fmt: skip
    min_score: float | None = field(default=None, metadata={
        "help": "drop double-edges scoring below this", "default_help": "the checkpoint's min_score"})  # fmt: skip
    dlf: bool = True  # the interpreter applies double-edge late fusion (Eq. 10)
    png: bool = False  # also draw every frame (the paper's Figure 5) as OUT/<frame>.png
    batch_size: int = 8  # frames per network call
    panel: int = 220  # pixels along the side of each BEV panel in the pictures
    device: str = "auto"  # where the network runs: cpu, cuda, cuda:N or auto (cuda when there is one)
    interpreter: InterpreterConfig = field(default_factory=InterpreterConfig)  # Path / Speed / Stop constants

    def check(self) -> None:
        if self.format is not None and self.format not in FORMATS:
            raise ConfigError("format", f"must be one of {', '.join(FORMATS)}, not {self.format!r}")
        if self.min_score is not None and not 0.0 <= self.min_score <= 1.0:
            raise ConfigError("min_score", f"must be in [0, 1], not {self.min_score}")
        if self.batch_size < 1:
            raise ConfigError("batch_size", f"must be at least 1, not {self.batch_size}")
        if self.device not in ("cpu", "cuda", "auto") and not self.device.startswith("cuda:"):
            raise ConfigError("device", f"must be cpu, cuda, cuda:N or auto, not {self.device!r}")
        if self.panel < 64:
            raise ConfigError("panel", f"must be at least 64 px, not {self.panel}")


def load_predictor(path: str | os.PathLike, device: str = "auto") -> PredictorLike:
    """``Predictor.load``; raises ``CheckpointError`` (a DatasetError) for a missing or corrupt checkpoint."""
    from php_cli.model.inference import Predictor

    return Predictor.load(path, device=device)


def check_output(out: Path, roots: Sequence[Path], overwrite: bool) -> None:
    """OUT may be missing or an empty folder (any folder with ``overwrite``), and must not hold a dataset read."""
    target = out.resolve()
    for root in roots:
        r = root.resolve()
        if target == r or r in target.parents or target in r.parents:
            raise ExportError(out, f"overlaps the dataset {root}; export elsewhere")
    if out.exists() and not out.is_dir():
        raise ExportError(out, "exists and is not a folder")
    if out.is_dir() and any(out.iterdir()) and not overwrite:
        raise ExportError(out, "is not empty; add --overwrite to replace it")


def rethreshold(pred: Prediction, min_score: float) -> Prediction:
    """The same prediction with valid lanes ``score >= min_score`` (decisions re-derived from the probabilities)."""
    return Prediction.from_arrays(
        points=pred.points,
        score=pred.score,
        int_prob=pred.int_prob,
        dir_prob=pred.dir_prob,
        occ_prob=pred.occ_prob,
        plan_prob=pred.plan_prob,
        speed=pred.speed,
        signal_prob=pred.signal_prob,
        target_point=pred.target_point,
        min_score=min_score,
    )


def frame_time(t: float, fps: float | None) -> float:
    """A recorded timestamp [s] on the frame period's grid (``k / fps``, so 0.9999999999999999 reads
    1.0); one off that grid (a warm-up that is not a whole number of frames) to the microsecond."""
    if fps and fps > 0:
        k = round(t * fps)
        if abs(t * fps - k) < 1e-6:
            return k / fps
    return round(t, 6)


@dataclass
class _Frame:
    """One exported frame: its document and what its picture needs."""

    name: str  # file stem, episode-EEEEE-frame-FFFFF
    doc: dict[str, Any]
    label: DoubleEdgeLabel
    trajectory: Trajectory | None
    truth: DoubleEdgeLabel | None
    truth_trajectory: Trajectory | None
    batch: FrameBatch
    row: int  # this frame's row in ``batch``


def _frames(
    source: ExportSource,
    selection: list[tuple[int, list[int]]],
    cfg: ExportConfig,
    settings: dict[str, Any],
    predictor: PredictorLike | None,
) -> Iterator[_Frame]:
    def trajectory(label: DoubleEdgeLabel, speed: float) -> Trajectory:
        return interpret(label, speed, dlf=cfg.dlf, config=cfg.interpreter)

    base = {"source": "prediction" if predictor is not None else "ground_truth", "dataset": str(source.root)}
    fps = source.raw.info.get("fps")
    fps = float(fps) if isinstance(fps, int | float) and not isinstance(fps, bool) else None
    if source.labelled is not None:
        base["raw_dataset"] = str(source.raw.root)
    if predictor is not None:
        base["checkpoint"] = str(predictor.path)
    for episode, frames in selection:
        for start in range(0, len(frames), cfg.batch_size):
            chunk = frames[start : start + cfg.batch_size]
            batch = source.read(episode, chunk, images=predictor is not None or cfg.png, scenes=cfg.png, labels=True)
            preds = None
            if predictor is not None:
                images = {name: batch.images[name] for name in predictor.camera_names}
                preds = predictor.predict_batch(images, batch.target_point)
            for j, meta in enumerate(batch.meta):
                speed = float(batch.ego_speed[j])
                truth = batch.labels[j] if batch.labels is not None else None
                name = f"episode-{meta['episode_index']:05d}-frame-{meta['frame_index']:05d}"
                meta = {**meta, **base}
                if isinstance(meta.get("timestamp"), float):
                    meta["timestamp"] = frame_time(meta["timestamp"], fps)
                if preds is None:
                    traj = trajectory(truth, speed)
                    doc = frame_document(
                        truth, source.config, meta, settings=settings, ego_speed=speed, trajectory=traj
                    )
                    yield _Frame(name, doc, truth, traj, None, None, batch, j)
                    continue
                pred = preds[j]
                if settings["min_score"] != predictor.min_score:
                    pred = rethreshold(pred, settings["min_score"])
                traj = trajectory(pred, speed)
                truth_traj = trajectory(truth, speed) if truth is not None else None
                gt = ground_truth_object(truth, source.config, truth_traj) if truth is not None else None
                doc = frame_document(
                    pred, predictor.label_config, meta, settings=settings, ego_speed=speed, trajectory=traj,
                    ground_truth=gt,
                )  # fmt: skip
                yield _Frame(name, doc, pred, traj, truth, truth_traj, batch, j)


def _picture(frame: _Frame, source: ExportSource, cfg: ExportConfig, predictor: PredictorLike | None) -> np.ndarray:
    from php_cli.export.figure import frame_figure

    batch, j = frame.batch, frame.row
    title = f"prediction ({Path(str(predictor.path)).name})" if predictor is not None else "ground truth"
    return frame_figure(
        frame.label,
        predictor.label_config if predictor is not None else source.config,
        title=title,
        trajectory=frame.trajectory,
        truth=frame.truth,
        truth_cfg=source.config,
        truth_trajectory=frame.truth_trajectory,
        images={name: im[j] for name, im in batch.images.items()},
        rig=source.rig,
        scene=batch.scenes[j],
        panel=cfg.panel,
    )


def _line(doc: dict[str, Any]) -> str:
    return json.dumps(doc, allow_nan=False) + "\n"


def _alive(pid: int) -> bool:
    try:
        os.kill(pid, 0)
    except ProcessLookupError:
        return False
    except PermissionError:  # another user's process
        return True
    return True


def clear_stale_staging(out: Path) -> list[Path]:
    """Remove the hidden ``.<name>.tmp-PID`` / ``.<name>.old-PID`` folders beside ``out`` that a killed
    export left (its process is gone; as the dataset writer drops an abandoned staging folder); the
    folders removed. A live export's folders stay."""
    removed = []
    for kind in ("tmp", "old"):
        for folder in out.parent.glob(f".{out.name}.{kind}-*"):
            pid = folder.name.rpartition("-")[2]
            if pid.isdigit() and folder.is_dir() and (int(pid) == os.getpid() or not _alive(int(pid))):
                shutil.rmtree(folder, ignore_errors=True)
                removed.append(folder)
    return removed


def _swap_in(work: Path, out: Path) -> None:
    """Rename the finished ``work`` folder to ``out``, replacing what is there."""
    old = None
    if out.exists():
        old = out.with_name(f".{out.name}.old-{os.getpid()}")
        os.rename(out, old)
    os.rename(work, out)
    fsync_dir(out.parent)
    if old is not None:
        shutil.rmtree(old)


def export_dataset(
    dataset: str | os.PathLike,
    out: str | os.PathLike | None,
    cfg: ExportConfig | None = None,
    *,
    predictor: PredictorLike | None = None,
    episodes: Sequence[int] | None = None,
    frames: Sequence[int] | None = None,
    overwrite: bool = False,
    stream: IO[str] | None = None,
    progress: Callable[[int], Callable[[int], None]] | None = None,
) -> dict[str, Any]:
    """Export the frames of ``dataset``: predictions by ``predictor``, or the labels when it is None.

    :param out: the output folder, or None to write JSONL lines to ``stream``
    :param predictor: a loaded predictor (:func:`load_predictor`); None exports the ground truth
    :param episodes: episode indexes to export (default all)
    :param frames: frame indexes within each episode (default all)
    :param overwrite: replace a non-empty ``out``
    :param progress: called once with the number of frames to export; returns the function
        then called with the number of frames just written (``tqdm(total=n).update``)
    :return: summary: out, frames, format, pngs, source, seconds
    :raises DatasetError: unreadable dataset or checkpoint; :class:`ExportError` for an export
        that cannot run as asked; in both cases nothing is written
    """
    start = time.perf_counter()
    cfg = cfg or ExportConfig()
    cfg.check()
    if out is None and stream is None:
        raise ValueError("give an output folder or a stream")
    with ExportSource(dataset) as source:
        if predictor is None and source.labelled is None:
            raise ExportError(source.root, "is a raw dataset; the ground truth needs a labelled one (php label)")
        if predictor is not None:
            check_predictor(predictor, source.root, source.config, source.camera_names)
        selection = source.select(episodes, frames)
        fmt = cfg.format or ("jsonl" if out is None else "json")
        if out is None and (fmt != "jsonl" or cfg.png):
            raise ExportError("-", "a stream takes --format jsonl only, and no --png; name an output folder")
        out_path = Path(out) if out is not None else None
        if out_path is not None:
            check_output(out_path, [source.root, source.raw.root], overwrite)
        settings: dict[str, Any] = {"format": fmt, "dlf": cfg.dlf, "png": cfg.png}
        if predictor is not None:
            settings["min_score"] = cfg.min_score if cfg.min_score is not None else float(predictor.min_score)
            settings["device"] = cfg.device
        settings["interpreter"] = cfg.interpreter.to_dict()
        update = progress(sum(len(f) for _, f in selection)) if progress is not None else None
        count = pngs = 0
        if out_path is None:
            for frame in _frames(source, selection, cfg, settings, predictor):
                stream.write(_line(frame.doc))
                stream.flush()
                count += 1
                if update is not None:
                    update(1)
        else:
            count, pngs = _write_folder(out_path, source, selection, cfg, settings, predictor, fmt, update)
    return {
        "out": str(out_path) if out_path is not None else "-",
        "frames": count,
        "format": fmt,
        "pngs": pngs,
        "source": "prediction" if predictor is not None else "ground_truth",
        "seconds": round(time.perf_counter() - start, 3),
    }


def _write_folder(
    out: Path,
    source: ExportSource,
    selection: list[tuple[int, list[int]]],
    cfg: ExportConfig,
    settings: dict[str, Any],
    predictor: PredictorLike | None,
    fmt: str,
    progress: Callable[[int], None] | None,
) -> tuple[int, int]:
    work = out.with_name(f".{out.name}.tmp-{os.getpid()}")
    clear_stale_staging(out)  # this process's own leftover too
    work.mkdir(parents=True)
    count = pngs = 0
    try:
        lines = open(work / JSONL_NAME, "w") if fmt == "jsonl" else None
        try:
            for frame in _frames(source, selection, cfg, settings, predictor):
                if lines is not None:
                    lines.write(_line(frame.doc))
                else:
                    (work / f"{frame.name}.json").write_text(json.dumps(frame.doc, indent=1, allow_nan=False) + "\n")
                if cfg.png:
                    from php_cli.export.figure import write_png

                    write_png(work / f"{frame.name}.png", _picture(frame, source, cfg, predictor))
                    pngs += 1
                count += 1
                if progress is not None:
                    progress(1)
        finally:
            if lines is not None:
                lines.close()
        _swap_in(work, out)
    except BaseException:
        shutil.rmtree(work, ignore_errors=True)
        raise
    return count, pngs
