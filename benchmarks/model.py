"""Size and speed of the network presets on this machine, against its matmul throughput.

    python benchmarks/model.py                      # small and paper
    python benchmarks/model.py --presets small,tiny --threads 2 --batch 16
    python benchmarks/model.py --presets small --kinds php,e2e   # the end-to-end baseline beside it

For each preset, in one run: parameters, FLOPs per frame (4 cameras; counted by
``torch.utils.flop_counter``), forward latency of one frame (eager and, with
``--trace``, traced and frozen TorchScript), training samples/s at ``--batch``
(forward, loss with matching, backward, AdamW step) and the lower bounds that the
measured fp32 matmul throughput gives for both (FLOPs / throughput; training taken as
3x the forward FLOPs). Goals for ``small`` (issue 8): forward <= 20 ms per frame and
>= 40 training samples/s on 2 cores. The figures are medians of ``--repeats`` timings.
``--kinds`` measures each preset as the PHP network (``php``) and/or as the end-to-end
baseline on its backbone (``e2e``, ``php_cli.model.e2e``), with the same batch.
"""

from __future__ import annotations

import argparse
import statistics
import time
import warnings

import torch
from torch.utils.flop_counter import FlopCounterMode

from php_cli.model.config import preset
from php_cli.train import kinds


def matmul_gflops(n: int = 1024, repeats: int = 10) -> float:
    a, b = torch.randn(n, n), torch.randn(n, n)
    for _ in range(3):
        a @ b
    times = []
    for _ in range(repeats):
        t0 = time.perf_counter()
        a @ b
        times.append(time.perf_counter() - t0)
    return 2 * n**3 / statistics.median(times) / 1e9


def fake_batch(cfg, b: int) -> tuple[torch.Tensor, torch.Tensor, dict[str, torch.Tensor]]:
    w, h = cfg.image_size
    g = torch.Generator().manual_seed(0)
    images = torch.randint(0, 255, (b, len(cfg.cameras), 3, h, w), dtype=torch.uint8, generator=g)
    target = torch.rand(b, 2, generator=g) * 30
    nd, n = cfg.nd, cfg.np
    valid = torch.zeros(b, nd, dtype=torch.bool)
    valid[:, :6] = True  # about the training towns' mean of 5.9 lanes per frame
    gt = {
        "points": torch.rand(b, nd, n, 2, generator=g) * 40 - 10,
        "valid": valid,
        "int": torch.randint(0, 2, (b, nd), generator=g),
        "dir": torch.randint(0, 2, (b, nd), generator=g),
        "occ": torch.randint(0, 2, (b, nd, n), generator=g),
        "plan": torch.randint(0, 2, (b, nd, n), generator=g),
        "speed": torch.rand(b, generator=g) * 15,
        "signal": torch.randint(0, 4, (b,), generator=g),
        "target_point": target,
        "ego_speed": torch.rand(b, generator=g) * 15,
        "waypoints": torch.rand(b, cfg.e2e.waypoints, 2, generator=g) * 10,
        "waypoint_valid": torch.ones(b, cfg.e2e.waypoints, dtype=torch.bool),
    }
    return images, target, gt


def timed(fn, repeats: int) -> float:
    """Median seconds of ``fn()`` over ``repeats`` calls after two warm-up calls."""
    fn()
    fn()
    times = []
    for _ in range(repeats):
        t0 = time.perf_counter()
        fn()
        times.append(time.perf_counter() - t0)
    return statistics.median(times)


def measure(name: str, args: argparse.Namespace, gflops: float, kind: str = "php") -> dict:
    torch.manual_seed(0)
    cfg = preset(name, kind=kind)
    net = kinds.build_network(cfg, None).eval()
    params = sum(p.numel() for p in net.parameters())
    images, target, gt = fake_batch(cfg, 1)
    inputs = (images, target, gt["ego_speed"]) if kind == "e2e" else (images, target)
    with torch.inference_mode(), FlopCounterMode(display=False) as counter:
        net(*inputs)
    flops = counter.get_total_flops()
    with torch.inference_mode():
        forward = timed(lambda: net(*inputs), args.repeats)
    row = {"preset": name if kind == "php" else f"{name}:{kind}", "params_M": params / 1e6, "gflops_per_frame": flops / 1e9, "forward_ms": forward * 1e3,
           "forward_bound_ms": flops / (gflops * 1e9) * 1e3}  # fmt: skip
    if args.trace:
        with torch.inference_mode():
            with warnings.catch_warnings():  # HEF's 1/sqrt(E) is a constant, as the trace warns
                warnings.simplefilter("ignore", torch.jit.TracerWarning)
                traced = torch.jit.freeze(torch.jit.trace(net, inputs, strict=False))
            row["traced_ms"] = timed(lambda: traced(*inputs), args.repeats) * 1e3
    if not args.no_train:
        net.train()
        loss = kinds.build_loss(cfg)
        opt = torch.optim.AdamW(net.parameters(), lr=1e-4)
        bi, bt, bg = fake_batch(cfg, args.batch)

        def step() -> None:
            terms = loss(kinds.forward(net, cfg, bi, bt, bg), bg)
            opt.zero_grad(set_to_none=True)
            terms["loss"].backward()
            opt.step()

        seconds = timed(step, max(2, args.repeats // 3))
        row["train_samples_per_s"] = args.batch / seconds
        row["train_bound_samples_per_s"] = gflops * 1e9 / (3 * flops)
    return row


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--presets", default="small,paper")
    ap.add_argument("--kinds", default="php", help="networks per preset: php, e2e or php,e2e")
    ap.add_argument("--threads", type=int, default=0, help="torch threads (0: all cores)")
    ap.add_argument("--batch", type=int, default=16, help="training batch [frames]")
    ap.add_argument("--repeats", type=int, default=10)
    ap.add_argument("--trace", action="store_true", help="also time a traced, frozen TorchScript forward")
    ap.add_argument("--no-train", action="store_true", help="skip the training-rate measurement")
    args = ap.parse_args()
    if args.threads:
        torch.set_num_threads(args.threads)
    gflops = matmul_gflops()
    print(f"torch {torch.__version__}, {torch.get_num_threads()} threads; fp32 matmul 1024^3: {gflops:.0f} GFLOP/s")
    head = f"{'preset':<12}{'params':>9}{'GFLOP/frame':>13}{'forward':>11}{'bound':>9}"
    head += f"{'traced':>10}" if args.trace else ""
    head += "" if args.no_train else f"{'train':>14}{'bound':>12}"
    print(head)
    runs = [(name.strip(), kind.strip()) for name in args.presets.split(",") for kind in args.kinds.split(",")]
    for name, kind in runs:
        r = measure(name, args, gflops, kind)
        line = f"{r['preset']:<12}{r['params_M']:>8.2f}M{r['gflops_per_frame']:>13.2f}{r['forward_ms']:>9.1f}ms"
        line += f"{r['forward_bound_ms']:>7.1f}ms"
        line += f"{r['traced_ms']:>8.1f}ms" if args.trace else ""
        if not args.no_train:
            line += f"{r['train_samples_per_s']:>10.1f}/s  {r['train_bound_samples_per_s']:>8.1f}/s"
        print(line, flush=True)
    print("forward: one frame (4 cameras), batch 1; train: samples/s at --batch; bound: FLOPs / matmul throughput")


if __name__ == "__main__":
    main()
