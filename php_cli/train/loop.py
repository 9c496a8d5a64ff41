"""The training loop and its run folder.

Run it (one process, or under DDP with one process per core / GPU)::

    php train labelled/ --val city_labelled/ --preset small -o runs/small
    torchrun --nproc-per-node 2 -m php_cli train labelled/ --steps 20 -o runs/ddp

``RUN/`` receives ``config.json`` (model, train and label configs), ``metrics.jsonl`` (one
JSON line per logged step and per validation), ``last.pt`` (every ``checkpoint_every``
steps, at each epoch's end with ``--val``, and at the end) and ``best.pt`` (the best
validation so far), both written atomically, and ``curves.png``. ``--resume`` continues
from ``last.pt`` and gives the same weights as a run that was never interrupted: the
frames of epoch ``e`` are drawn from a generator seeded by ``(seed, e)``, and the torch,
numpy and python RNG states, the optimiser and the scheduler are restored. A resumed run
must have the run's settings (``config.json``) but for ``RESUME_MAY_CHANGE`` and the same
training and validation frames.

:func:`train` is four steps: :func:`_setup` reads and checks every input and builds the
network, :func:`_restore` loads ``--resume`` / ``--init``, then :func:`_step` per optimiser
step and :func:`_end_of_epoch` after each epoch (the one :func:`_validate_and_keep_best`).

The network is ``model.kind``'s (``php train --model php|e2e``): the PHP network or the
end-to-end baseline, built, fed, scored and validated by :mod:`php_cli.train.kinds`; the
rest of the loop is one for both.

Optimiser (the paper gives none): AdamW, linear warm-up then cosine decay to
``min_lr_ratio`` of the peak, gradient clipping by global norm; no weight decay on
norms, biases and embeddings.
"""

from __future__ import annotations

import json
import math
import os
import random
import re
import shutil
import time
from dataclasses import asdict, dataclass, field, fields, replace
from pathlib import Path
from typing import Any

import numpy as np
import torch

from php_cli.dataset.config_io import ConfigError
from php_cli.dataset.format import DatasetError
from php_cli.label.config import LabelConfig
from php_cli.model.checkpoint import CheckpointError, load_checkpoint, save_checkpoint
from php_cli.model.config import PRESETS, ModelConfig
from php_cli.model.inference import resolve_device
from php_cli.model.layout import LayoutError, check_fits
from php_cli.progress import progress_bar
from php_cli.train import kinds
from php_cli.train.data import IMAGE_CACHES, FrameCache, load_frames, open_datasets, sample_weights


@dataclass
class TrainConfig:
    preset: str = field(default="small", metadata={"choices": tuple(PRESETS)})  # the network to start from
    epochs: int = 10  # passes over the (re-weighted) training frames
    steps: int = 0  # total optimiser steps; > 0 overrides epochs
    epoch_size: int = 0  # frames drawn per epoch (0: the number of training frames)
    batch_size: int = 16  # frames per step (per process under DDP)
    lr: float = 5e-4  # peak learning rate
    weight_decay: float = 0.01
    warmup_steps: int = 200  # linear warm-up [steps]
    min_lr_ratio: float = 0.05  # cosine decay ends at this fraction of lr
    grad_clip: float = 5.0  # max global gradient norm (0: off)
    seed: int = 0
    device: str = "auto"  # where the network trains: cpu, cuda, cuda:N or auto (cuda when there is one)
    workers: int = 0  # CPU threads for torch (0: all cores); frames are in memory, so no loader processes
    image_cache: str = field(  # training images kept decoded, or as their JPEG bytes decoded per batch (same pixels)
        default="auto", metadata={"choices": IMAGE_CACHES}
    )
    balance: float = 0.5  # sampling: inverse signal-class frequency to this power (0: uniform)
    junction_boost: float = 1.0  # sampling: frames with a junction lane weigh 1 + this
    log_every: int = 20  # steps between metrics.jsonl lines
    checkpoint_every: int = 200  # steps between last.pt writes
    val_frames: int = 0  # validation frames (0: all of --val)
    amp: bool = True  # bfloat16 autocast on CUDA (ignored on CPU)
    stop_after: int = 0  # end this process after this many steps, as if interrupted (0: run to the end)
    init: str = ""  # a checkpoint whose weights (and network config) start the run: fine-tuning ("" = from scratch)
    cameras: list[str] = field(  # cameras the network reads
        default_factory=list, metadata={"default_help": "every camera of the datasets", "metavar": "NAME,..."}
    )
    model: ModelConfig = field(default_factory=ModelConfig)  # the preset's, with --set model.KEY=VALUE over it

    def validate(self) -> TrainConfig:
        for f in fields(self):
            v = getattr(self, f.name)
            if f.type in ("int", "float") and (not isinstance(v, (int, float)) or isinstance(v, bool)):
                raise ValueError(f"{f.name} must be a number, got {v!r}")
            if isinstance(v, float) and not math.isfinite(v):
                raise ConfigError(f.name, f"must be a finite number, not {v}")
        for key, v in flat_keys(asdict(self.model), "model.").items():
            if isinstance(v, float) and not math.isfinite(v):
                raise ConfigError(key, f"must be a finite number, not {v}")
        if self.epochs < 1 and self.steps < 1:
            raise ValueError("give epochs >= 1 or steps >= 1")
        if self.batch_size < 1:
            raise ValueError(f"batch_size must be >= 1, got {self.batch_size}")
        if not (self.lr > 0 and math.isfinite(self.lr)):
            raise ValueError(f"lr must be > 0, got {self.lr}")
        if self.device not in ("cpu", "cuda", "auto") and not re.fullmatch(r"cuda:[0-9]+", str(self.device)):
            raise ConfigError("device", f"must be cpu, cuda, cuda:N or auto, not {self.device!r}")
        for name in ("steps", "epoch_size", "warmup_steps", "workers", "val_frames", "stop_after"):
            if getattr(self, name) < 0:
                raise ValueError(f"{name} must be >= 0, got {getattr(self, name)}")
        if self.image_cache not in IMAGE_CACHES:
            raise ConfigError("image_cache", f"must be one of {', '.join(IMAGE_CACHES)}, not {self.image_cache!r}")
        for name in ("log_every", "checkpoint_every"):
            if getattr(self, name) < 1:
                raise ConfigError(name, f"must be at least 1, not {getattr(self, name)}")
        try:
            self.model.validate()
        except ValueError as e:
            raise ConfigError(f"model.{str(e).split(' ', 1)[0]}", str(e)) from e
        return self


# -- distributed -----------------------------------------------------------------------


def _dist() -> tuple[int, int]:
    """(rank, world size), initialising the process group under torchrun."""
    world = int(os.environ.get("WORLD_SIZE", "1"))
    if world <= 1:
        return 0, 1
    import torch.distributed as dist

    if not dist.is_initialized():
        dist.init_process_group("nccl" if torch.cuda.is_available() else "gloo")
    return dist.get_rank(), dist.get_world_size()


# -- schedule and optimiser --------------------------------------------------------------


def lr_factor(step: int, total: int, warmup: int, min_ratio: float) -> float:
    """Multiplier of the peak lr at ``step``: linear warm-up, then cosine to ``min_ratio``."""
    if warmup and step < warmup:
        return (step + 1) / warmup
    progress = min(1.0, (step - warmup) / max(1, total - warmup))
    return min_ratio + (1 - min_ratio) * 0.5 * (1 + math.cos(math.pi * progress))


def make_optimizer(model: torch.nn.Module, cfg: TrainConfig) -> torch.optim.Optimizer:
    decay, no_decay = [], []
    for name, p in model.named_parameters():
        if not p.requires_grad:
            continue
        plain = p.ndim <= 1 or name.endswith(("instance", "point", "speed_query", "traffic_query", "camera", "index"))
        (no_decay if plain else decay).append(p)
    groups = [{"params": decay, "weight_decay": cfg.weight_decay}, {"params": no_decay, "weight_decay": 0.0}]
    return torch.optim.AdamW(groups, lr=cfg.lr, betas=(0.9, 0.999))


# -- RNG state ----------------------------------------------------------------------------


def rng_state() -> dict[str, Any]:
    np_state = np.random.get_state()
    return {
        "torch": torch.get_rng_state(),
        "numpy": [np_state[0], torch.from_numpy(np_state[1].astype(np.int64)), *np_state[2:]],
        "python": list(random.getstate()[1]),
        "python_version": random.getstate()[0],
    }


def set_rng_state(state: dict[str, Any]) -> None:
    torch.set_rng_state(state["torch"])
    n = state["numpy"]
    np.random.set_state((n[0], n[1].numpy().astype(np.uint32), *n[2:]))
    random.setstate((state["python_version"], tuple(state["python"]), None))


# -- epochs ---------------------------------------------------------------------------------


def rank_share(step_frames: torch.Tensor, rank: int, world: int) -> torch.Tensor:
    """Process ``rank``'s part of one optimiser step's frames: ``batch_size`` each when the step is full,
    else the step's frames split as evenly as they go (an epoch smaller than batch x processes)."""
    n = len(step_frames)
    return step_frames[n * rank // world : n * (rank + 1) // world]


def epoch_indices(weights: torch.Tensor | None, size: int, seed: int, epoch: int, frames: int) -> torch.Tensor:
    """The ``size`` frames of epoch ``epoch`` out of ``frames``: draws by ``weights`` (with replacement),
    or, without weights, whole permutations of the frames one after another."""
    g = torch.Generator().manual_seed(int(seed) * 1_000_003 + int(epoch))
    if weights is None:
        rounds = -(-size // frames)
        return torch.cat([torch.randperm(frames, generator=g) for _ in range(rounds)])[:size]
    return torch.multinomial(weights, size, replacement=True, generator=g)


# -- the run ----------------------------------------------------------------------------------


def _checkpoint_config(path: Path, state: dict[str, Any]) -> ModelConfig:
    """The network config a checkpoint holds (CheckpointError when it does not read)."""
    try:
        return ModelConfig.from_dict(dict(state["model_config"]))
    except (KeyError, TypeError, ValueError) as e:
        raise CheckpointError(path, f"has an unreadable model config ({e})") from e


def _init_config(path: Path, state: dict[str, Any], asked: ModelConfig) -> ModelConfig:
    """The network config of the checkpoint a run starts from, with the loss weights the run asks for.

    The architecture must be the checkpoint's (its weights are loaded strictly); the loss is the
    run's own (``--set model.loss.*``), and ``--model``, ``--no-hef`` / ``--no-tgp`` must agree with it.
    """
    cfg = _checkpoint_config(path, state)
    if cfg.kind != asked.kind:
        raise CheckpointError(path, f"holds a network of model.kind = {cfg.kind}; give --model {cfg.kind}")
    for switch in ("hef", "tgp"):
        if getattr(cfg, switch) != getattr(asked, switch):
            on = "on" if getattr(cfg, switch) else "off"
            raise CheckpointError(path, f"was trained with {switch} {on}; give the same --{switch}/--no-{switch}")
    return replace(cfg, loss=asked.loss)


# What a resumed run may set anew: how long it runs, how often it logs and saves, where it runs.
RESUME_MAY_CHANGE = ("steps", "epochs", "stop_after", "checkpoint_every", "log_every", "workers", "device",
                     "image_cache")  # fmt: skip


def flat_keys(data: dict[str, Any], prefix: str = "") -> dict[str, Any]:
    """A nested dict as one level: ``{"model": {"lr": 1}}`` -> ``{"model.lr": 1}``."""
    out: dict[str, Any] = {}
    for key, value in data.items():
        if isinstance(value, dict):
            out.update(flat_keys(value, f"{prefix}{key}."))
        else:
            out[f"{prefix}{key}"] = value
    return out


def _as_json(obj: Any) -> Any:
    return json.loads(json.dumps(obj))  # tuples as lists, as config.json holds them


def run_record(out: Path, resumed: dict[str, Any]) -> tuple[Path, dict[str, Any]]:
    """The run's ``config.json`` (where it is, and what it holds); ``last.pt``'s copy when it is unreadable."""
    try:
        doc = json.loads((out / "config.json").read_text())
        if isinstance(doc, dict) and isinstance(doc.get("train_config"), dict):
            return out / "config.json", doc
    except (OSError, ValueError):
        pass
    return out / "last.pt", {k: resumed.get(k) for k in ("train_config", "datasets", "val_dataset")}


def check_resume_settings(where: Path, record: dict[str, Any], cfg: TrainConfig) -> None:
    """Refuse to resume with a setting other than the run's, but for those in ``RESUME_MAY_CHANGE``."""
    then = flat_keys(_as_json(record.get("train_config") or {}))
    now = flat_keys(_as_json(asdict(cfg)))
    for key, value in now.items():
        if key in RESUME_MAY_CHANGE or key not in then or then[key] == value:
            continue
        raise DatasetError(
            where,
            f"the run has {key} = {json.dumps(then[key])}, this command {json.dumps(value)}; --resume continues a "
            f"run with its own settings (only {', '.join('--' + k.replace('_', '-') for k in RESUME_MAY_CHANGE)} "
            "may change): give the run's value "
            "or start a new run",
        )


def _same_frames(then: list[dict[str, Any]], now: list[dict[str, Any]]) -> bool:
    if len(then) != len(now):
        return False
    for a, b in zip(then, now, strict=True):
        if a.get("frames") != b.get("frames"):
            return False
        same = a["fingerprint"] == b["fingerprint"] if a.get("fingerprint") and b.get("fingerprint") else None
        if not (same if same is not None else a.get("path") == b.get("path")):
            return False
    return True


def check_resume_data(where: Path, record: dict[str, Any], train: list[dict], val: list[dict]) -> None:
    """Refuse to resume on other training or validation frames than the run's (datasets, --limit, --val)."""
    for key, now, flag in (
        ("datasets", train, "the same DATASETS and --limit"),
        ("val_dataset", val, "the same --val"),
    ):
        then = record.get(key)
        if isinstance(then, list) and not _same_frames(then, now):
            names = ", ".join(f"{d.get('path')} ({d.get('frames')} frames)" for d in then) or "none"
            raise DatasetError(where, f"the run has {key} {names}; --resume continues it on {flag}")


def prepare_run_dir(out: Path, *, resume: bool, overwrite: bool) -> None:
    """Refuse a non-empty ``out`` unless resuming or overwriting (checked before any work)."""
    if out.exists() and not out.is_dir():
        raise DatasetError(out, "exists and is not a folder")
    if resume:
        if not (out / "last.pt").is_file():
            raise CheckpointError(out / "last.pt", "no checkpoint to resume from")
        return
    if out.exists() and any(out.iterdir()) and not overwrite:
        raise DatasetError(out, "is not empty; pass --overwrite to replace it or --resume to continue it")


@dataclass
class _Run:
    """One training process's state: what :func:`_setup` read and built, and what the steps change."""

    out: Path
    cfg: TrainConfig  # with ``model`` the network's config
    model_cfg: ModelConfig
    rank: int
    world: int
    device: torch.device
    cache: FrameCache
    val_cache: FrameCache | None
    model: torch.nn.Module  # PHPNet or E2ENet (model.kind)
    net: torch.nn.Module  # the model, or its DDP wrapper
    loss_fn: torch.nn.Module  # PHPLoss or E2ELoss, whose LOGGED terms the log lines hold
    optimizer: torch.optim.Optimizer
    scheduler: torch.optim.lr_scheduler.LambdaLR
    weights: torch.Tensor | None  # sampling weights (None: whole permutations)
    total: int  # optimiser steps of the whole run
    epoch_size: int  # frames drawn per epoch
    steps_per_epoch: int
    record: dict[str, Any]  # config.json, and the part of every checkpoint that is not state
    step: int = 0
    best: float = -math.inf  # the best validation score so far (``kinds.score``)
    log: Any = None  # metrics.jsonl, open on rank 0
    window: dict[str, float] = field(default_factory=dict)  # loss terms summed since the last log line
    window_start: float = 0.0  # perf_counter at the last log line [s]
    window_samples: int = 0  # frames trained on since the last log line (all processes)

    @property
    def per_step(self) -> int:
        """Frames per optimiser step, over all processes."""
        return self.cfg.batch_size * self.world

    def write(self, line: dict[str, Any]) -> None:
        """One line of ``metrics.jsonl`` (rank 0)."""
        if self.log is not None:
            self.log.write(json.dumps(line) + "\n")
            self.log.flush()

    def checkpoint(self, name: str, epoch: int) -> None:
        """``RUN/name`` with everything a resume needs (rank 0)."""
        if self.rank != 0:
            return
        save_checkpoint(
            {
                **self.record,
                "model": self.model.state_dict(),
                "optimizer": self.optimizer.state_dict(),
                "scheduler": self.scheduler.state_dict(),
                "rng": rng_state(),
                "step": self.step,
                "epoch": epoch,
                "best": self.best,
            },
            self.out / name,
        )


def _setup(
    datasets: list[str],
    out: Path,
    model_cfg: ModelConfig,
    cfg: TrainConfig,
    *,
    val: str | None,
    resume: bool,
    overwrite: bool,
    progress: bool,
    limit: int | None,
) -> tuple[_Run, dict[str, Any] | None, dict[str, Any] | None]:
    """Read and check every input (nothing is written): the run, and the checkpoints of ``--resume`` / ``--init``."""
    cfg.validate()
    cfg = replace(cfg, model=model_cfg)
    rank, world = _dist()
    prepare_run_dir(out, resume=resume, overwrite=overwrite)
    resumed = load_checkpoint(out / "last.pt") if resume else None
    if resumed is not None:
        record_path, record = run_record(out, resumed)
        check_resume_settings(record_path, record, cfg)
        model_cfg = _checkpoint_config(out / "last.pt", resumed)
    start = load_checkpoint(cfg.init) if cfg.init and resumed is None else None
    if start is not None:  # the starting network's architecture, with this run's hef / tgp switches checked
        model_cfg = _init_config(Path(cfg.init), start, model_cfg)
    train_sets = open_datasets(datasets)
    label_cfg: LabelConfig = train_sets[0].config
    if resumed is not None or start is not None:  # the checkpoint's network, which every dataset must fit
        network: str | Path = out / "last.pt" if resumed is not None else Path(cfg.init)
    else:
        cameras = tuple(cfg.cameras) or tuple(train_sets[0].camera_names)
        model_cfg = replace(
            model_cfg, nd=label_cfg.nd, np=label_cfg.np, bev_range=tuple(label_cfg.bev_range), cameras=cameras
        ).validate()
        network = f"the network for {train_sets[0].root}"
    val_sets = open_datasets([val]) if val else []
    for ds in (*train_sets[1:], *val_sets):  # one occupancy label for the loss and the validation figures
        if ds.config.occupancy != label_cfg.occupancy:
            raise LayoutError(
                ds.root,
                f"is labelled with occupancy={ds.config.occupancy!r}, {train_sets[0].root} with "
                f"{label_cfg.occupancy!r}: label every dataset of a run the same way (php label --set occupancy=...)",
            )
    for ds in (*train_sets, *val_sets):
        check_fits(network, model_cfg, model_cfg.cameras, ds.root, ds.config, ds.camera_names)

    device = resolve_device(cfg.device)
    if device.type == "cuda" and world > 1:
        device = torch.device("cuda", int(os.environ.get("LOCAL_RANK", rank)))
    if cfg.workers:
        torch.set_num_threads(cfg.workers)
    elif world > 1 and device.type == "cpu":  # the CPUs this process may use, shared by the processes of its node
        local = int(os.environ.get("LOCAL_WORLD_SIZE", world))
        torch.set_num_threads(max(1, len(os.sched_getaffinity(0)) // max(1, local)))

    show = progress and rank == 0
    frames = dict(cameras=model_cfg.cameras, size=model_cfg.image_size, progress=show,
                  waypoints=kinds.frame_waypoints(model_cfg), image_cache=cfg.image_cache)  # fmt: skip
    cache = load_frames(train_sets, **frames, limit=limit)
    val_cache = load_frames(val_sets, **frames, limit=cfg.val_frames or None) if val_sets else None
    if resumed is not None:
        check_resume_data(record_path, record, cache.sources, val_cache.sources if val_cache is not None else [])
    rig = train_sets[0].cameras

    torch.manual_seed(cfg.seed)
    np.random.seed(cfg.seed)
    random.seed(cfg.seed)
    model = kinds.build_network(model_cfg, rig).to(device)
    optimizer = make_optimizer(model, cfg)
    epoch_size = cfg.epoch_size or len(cache)
    if epoch_size < world:
        raise ConfigError("epoch_size", f"an epoch of {epoch_size} frames leaves some of the {world} processes nothing")
    steps_per_epoch = max(1, epoch_size // (cfg.batch_size * world))
    total = cfg.steps or cfg.epochs * steps_per_epoch
    scheduler = torch.optim.lr_scheduler.LambdaLR(
        optimizer, lambda s: lr_factor(s, total, cfg.warmup_steps, cfg.min_lr_ratio)
    )
    record = {
        "model_config": model_cfg.to_dict(),
        "label_config": label_cfg.to_dict(),
        "train_config": asdict(cfg),
        "camera_rig": rig.to_dict() if rig is not None else None,
        "datasets": cache.sources,
        "val_dataset": val_cache.sources if val_cache is not None else [],
    }
    weights = sample_weights(cache, cfg.balance, cfg.junction_boost) if cfg.balance or cfg.junction_boost else None
    run = _Run(out=out, cfg=cfg, model_cfg=model_cfg, rank=rank, world=world, device=device, cache=cache,
               val_cache=val_cache, model=model, net=model, loss_fn=kinds.build_loss(model_cfg).to(device),
               optimizer=optimizer, scheduler=scheduler, weights=weights, total=total, epoch_size=epoch_size,
               steps_per_epoch=steps_per_epoch, record=record)  # fmt: skip
    return run, resumed, start


def _restore(run: _Run, resumed: dict[str, Any] | None, start: dict[str, Any] | None) -> None:
    """Load ``--resume``'s weights, optimiser, scheduler, RNG state, step and best, or ``--init``'s weights."""
    if resumed is not None:
        try:
            run.model.load_state_dict(resumed["model"])
            run.optimizer.load_state_dict(resumed["optimizer"])
            run.scheduler.load_state_dict(resumed["scheduler"])
            set_rng_state(resumed["rng"])
        except (KeyError, ValueError, RuntimeError) as e:
            raise CheckpointError(run.out / "last.pt", f"cannot resume from it ({e})") from e
        run.step, run.best = int(resumed["step"]), float(resumed.get("best", -math.inf))
    elif start is not None:
        try:
            run.model.load_state_dict(start["model"])
        except (KeyError, ValueError, RuntimeError) as e:
            raise CheckpointError(Path(run.cfg.init), f"its weights do not fit its own network config ({e})") from e


def _open_folder(run: _Run, *, resume: bool, overwrite: bool) -> None:
    """Make (or replace) the run folder, write ``config.json`` and open ``metrics.jsonl`` (rank 0);
    wrap the model for DDP."""
    if run.rank == 0:  # every input read and checked: only now the run folder is made (or replaced)
        if not resume and run.out.exists() and overwrite:
            shutil.rmtree(run.out)
        run.out.mkdir(parents=True, exist_ok=True)
        (run.out / "config.json").write_text(json.dumps(run.record, indent=2) + "\n")
        run.log = (run.out / "metrics.jsonl").open("a")
    if run.world > 1:
        device = run.device
        run.net = torch.nn.parallel.DistributedDataParallel(
            run.model, device_ids=[device.index] if device.type == "cuda" else None
        )


def _step(run: _Run, chunk: torch.Tensor, epoch: int) -> float:
    """One optimiser step on the frames ``chunk`` (this process's share), its log line and
    periodic ``last.pt``; the step's loss."""
    cfg, device = run.cfg, run.device
    images, target, labels = run.cache.batch(chunk)
    labels = kinds.to_device(labels, device)
    with torch.autocast(device.type, dtype=torch.bfloat16, enabled=cfg.amp and device.type == "cuda"):
        outputs = kinds.forward(run.net, run.model_cfg, images.to(device, non_blocking=True), target.to(device), labels)
    terms = run.loss_fn({k: v.float() for k, v in outputs.items()}, labels)
    run.optimizer.zero_grad(set_to_none=True)
    terms["loss"].backward()
    if cfg.grad_clip:
        torch.nn.utils.clip_grad_norm_(run.model.parameters(), cfg.grad_clip)
    run.optimizer.step()
    run.scheduler.step()
    run.step += 1
    run.window_samples += len(chunk) * run.world
    for k in run.loss_fn.LOGGED:
        run.window[k] = run.window.get(k, 0.0) + float(terms[k].detach())
    if run.step % cfg.log_every == 0 or run.step == run.total:
        dt = time.perf_counter() - run.window_start
        k_steps = cfg.log_every if run.step % cfg.log_every == 0 else (run.step % cfg.log_every)
        line = {"step": run.step, "epoch": epoch, "lr": run.scheduler.get_last_lr()[0]}
        line.update({k: v / max(k_steps, 1) for k, v in run.window.items()})
        line["samples_per_s"] = run.window_samples / dt if dt > 0 else None
        run.write(line)
        run.window, run.window_start, run.window_samples = {}, time.perf_counter(), 0
    if run.step % cfg.checkpoint_every == 0:
        run.checkpoint("last.pt", epoch)
    return float(terms["loss"].detach())


def _validate_and_keep_best(run: _Run, epoch: int) -> None:
    """Validate (rank 0, with ``--val``), log it, and write ``best.pt`` when it is the best so far."""
    if run.val_cache is None or run.rank != 0:
        return
    result = kinds.validate(run.model, run.loss_fn, run.val_cache, max(run.cfg.batch_size, 8), run.device)
    run.write({"step": run.step, "epoch": epoch, "val": result})
    if kinds.score(result) > run.best:
        run.best = kinds.score(result)
        run.checkpoint("best.pt", epoch)


def _end_of_epoch(run: _Run, epoch: int) -> None:
    """After the last step of an epoch (``epoch`` the next one's number): validate, keep the best, and
    write ``last.pt`` with the validation's best so that a resume keeps it."""
    if run.val_cache is not None and run.rank == 0:
        _validate_and_keep_best(run, epoch)
        run.checkpoint("last.pt", epoch)


def train(
    datasets: list[str],
    out: str | os.PathLike,
    model_cfg: ModelConfig,
    cfg: TrainConfig,
    *,
    val: str | None = None,
    resume: bool = False,
    overwrite: bool = False,
    progress: bool = True,
    limit: int | None = None,
) -> dict[str, Any]:
    """Train and write the run folder; returns the summary that ``php train`` prints.

    Epoch ``e`` is the steps ``e * steps_per_epoch`` on; its frames are :func:`epoch_indices`
    of ``(seed, e)``, so a resumed run draws what an uninterrupted one would have.
    """
    out = Path(out)
    run, resumed, start = _setup(datasets, out, model_cfg, cfg, val=val, resume=resume, overwrite=overwrite,
                                 progress=progress, limit=limit)  # fmt: skip
    _restore(run, resumed, start)
    _open_folder(run, resume=resume, overwrite=overwrite)
    cfg, per_step = run.cfg, run.per_step
    show = progress and run.rank == 0
    bar = progress_bar(run.total, "train", "step", enabled=show, initial=run.step)
    stop = run.step + cfg.stop_after if cfg.stop_after else run.total
    epoch, order, order_epoch = run.step // run.steps_per_epoch, None, None
    run.window_start = time.perf_counter()
    run.model.train()
    while run.step < min(run.total, stop):
        if order_epoch != epoch:
            order, order_epoch = epoch_indices(run.weights, run.epoch_size, cfg.seed, epoch, len(run.cache)), epoch
        b = run.step - epoch * run.steps_per_epoch
        chunk = rank_share(order[b * per_step : (b + 1) * per_step], run.rank, run.world)
        loss = _step(run, chunk, epoch)
        bar.update(1)
        bar.set_postfix(loss=f"{loss:.3f}", refresh=False)  # shown at the next redraw, not a line per step
        if run.step % run.steps_per_epoch == 0:
            epoch += 1
            _end_of_epoch(run, epoch)
    bar.close()
    finished = run.step >= run.total
    if finished and run.step % run.steps_per_epoch:  # the run ends inside an epoch: validate its last steps too
        _validate_and_keep_best(run, epoch)
    run.checkpoint("last.pt", epoch)
    return _end(run, finished)


def _end(run: _Run, finished: bool) -> dict[str, Any]:
    """Close the run (``best.pt`` is ``last.pt`` when no validation kept one; the DDP group ends;
    ``curves.png``) and say what it did."""
    if run.rank == 0 and (run.val_cache is None or not (run.out / "best.pt").exists()):
        shutil.copyfile(run.out / "last.pt", run.out / "best.pt")
    if run.world > 1:
        import torch.distributed as dist

        dist.barrier()
        dist.destroy_process_group()
    if run.log is not None:
        run.log.close()
        from php_cli.train.curves import draw_curves

        draw_curves(run.out / "metrics.jsonl", run.out / "curves.png")
    return {
        "run": str(run.out),
        "best": str(run.out / "best.pt"),
        "last": str(run.out / "last.pt"),
        "steps": run.step,
        "total_steps": run.total,
        "finished": finished,
        "frames": len(run.cache),
        "preset": run.model_cfg.preset,
        "model": run.model_cfg.kind,
        "best_score": run.best if math.isfinite(run.best) else None,
    }
