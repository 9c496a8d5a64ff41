"""Does bfloat16 pay on this CPU? One training step of a preset in fp32 and under bf16 autocast.

    python benchmarks/bf16.py                       # small, batch 16, 1 thread
    python benchmarks/bf16.py --threads 2 --profile # and the top ops of each mode

Prints the CPU's capability as torch sees it (``AVX2``, ``AVX512``, ``AVX512_BF16``,
``AMX``...), the bf16 flags of ``/proc/cpuinfo``, then the median seconds of a whole
training step (forward, loss with matching, backward, AdamW) in each mode and their
ratio, in one run so that the machine's load falls on both alike. bf16 kernels only pay
where the CPU has native bf16 arithmetic (``avx512_bf16`` or ``amx_bf16``); elsewhere
oneDNN and MKL fall back to slow paths (``aten::_slow_conv2d_*``, bf16 GEMM emulation).
"""

from __future__ import annotations

import argparse
from pathlib import Path

import torch
from model import fake_batch, timed

from php_cli.model.config import preset
from php_cli.model.loss import PHPLoss
from php_cli.model.network import PHPNet


def cpu_bf16_flags() -> list[str]:
    """The bf16-related flags of the first CPU in /proc/cpuinfo ([] where there is none or no such file)."""
    try:
        text = Path("/proc/cpuinfo").read_text()
    except OSError:
        return []
    for line in text.splitlines():
        if line.startswith("flags"):
            return sorted(f for f in line.split(":", 1)[1].split() if "bf16" in f or f.startswith("amx"))
    return []


def step_seconds(name: str, bf16: bool, batch: int, repeats: int, profile: bool) -> float:
    torch.manual_seed(0)
    cfg = preset(name)
    net = PHPNet(cfg).train()
    loss_fn = PHPLoss(cfg)
    opt = torch.optim.AdamW(net.parameters(), lr=1e-4)
    images, target, gt = fake_batch(cfg, batch)

    def step() -> None:
        with torch.autocast("cpu", dtype=torch.bfloat16, enabled=bf16):
            out = net(images, target)
        losses = loss_fn({k: v.float() for k, v in out.items()}, gt)
        opt.zero_grad(set_to_none=True)
        losses["loss"].backward()
        opt.step()

    seconds = timed(step, repeats)
    if profile:
        from torch.profiler import ProfilerActivity
        from torch.profiler import profile as prof

        with prof(activities=[ProfilerActivity.CPU]) as p:
            step()
        print(p.key_averages().table(sort_by="self_cpu_time_total", row_limit=12))
    return seconds


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--preset", default="small")
    ap.add_argument("--batch", type=int, default=16)
    ap.add_argument("--threads", type=int, default=1)
    ap.add_argument("--repeats", type=int, default=3)
    ap.add_argument("--profile", action="store_true", help="print the top ops of each mode")
    args = ap.parse_args()
    torch.set_num_threads(args.threads)
    print(f"torch {torch.__version__}, CPU capability {torch.backends.cpu.get_cpu_capability()}, "
          f"bf16 flags {cpu_bf16_flags() or 'none'}, {args.threads} thread(s)")  # fmt: skip
    fp32 = step_seconds(args.preset, False, args.batch, args.repeats, args.profile)
    bf16 = step_seconds(args.preset, True, args.batch, args.repeats, args.profile)
    print(f"{args.preset} batch {args.batch}: fp32 {fp32:.3f} s/step ({args.batch / fp32:.1f} samples/s), "
          f"bf16 autocast {bf16:.3f} s/step ({args.batch / bf16:.1f} samples/s): bf16/fp32 time {bf16 / fp32:.2f}x")  # fmt: skip


if __name__ == "__main__":
    main()
