"""VTLA model benchmark: action-chunk latency, cached vs recomputed prefix, and the paper preset.

1. Chunk latency of ``tiny`` and the CPU default (``cpu``) at the contract's inputs (three
   native-resolution camera images, two tactile images, the 64-dim state, an instruction),
   through ``VTLAPolicy.infer`` (preprocessing included), 10 Euler steps, next to the same model
   recomputing the whole sequence every step (the reference). Goal: ``cpu`` <= 150 ms on 2 cores.
2. Cached vs recompute-the-prefix-every-step at the paper's token split (3 x 256 image +
   2 x 197 tactile + 350 language + 50 action = 1562 tokens) with scaled-down widths.
   Goal: cached >= 5x faster.
3. The ``paper`` preset: bf16 on CUDA when a GPU is present (goal <= 35 ms per chunk on an
   H100; pi0 reports 73 ms on an RTX 4090); on CPU it runs with ``--paper-depth`` layers per
   stack (default 1) so the path stays tested, slowly.

Usage: ``python bench/model.py [--repeats N] [--only latency|cache|paper] [--paper-depth D]``
"""
from __future__ import annotations

import argparse
import os
import sys
from pathlib import Path

import numpy as np
import torch

sys.path.insert(0, str(Path(__file__).resolve().parent))
from _common import median, percentile, print_table, time_call  # noqa: E402

from star_msgs_py.contract import CAMERAS, STATE_DIM, TAXELS_PER_HAND  # noqa: E402
from star_msgs_py.taxels import default_layout  # noqa: E402
from star_msgs_py.vectors import ACTIVE_DIM  # noqa: E402
from star_policy.model.config import load_config  # noqa: E402
from star_policy.model.normalization import NormStats  # noqa: E402
from star_policy.model.policy import VTLAPolicy  # noqa: E402
from star_policy.model.preprocessing import ObservationBuilder, RawObservation  # noqa: E402
from star_policy.model.tokenizer import BuiltinTokenizer  # noqa: E402
from star_policy.model.vtla import VTLAModel  # noqa: E402

GOAL_CPU_MS = 150.0
GOAL_H100_MS = 35.0
PI0_RTX4090_MS = 73.0
INSTRUCTION = "flip the earbud case open"


def contract_observation(contact_fraction: float, seed: int = 0) -> RawObservation:
    """Native camera frames, tactile images with ``contact_fraction`` of taxels pressed, a state."""
    rng = np.random.default_rng(seed)
    images = {name: rng.integers(0, 256, (cam.height, cam.width, 3), dtype=np.uint8)
              for name, cam in CAMERAS.items()}
    forces = rng.uniform(0.0, 0.05, (2, TAXELS_PER_HAND)).astype(np.float32)
    pressed = rng.random((2, TAXELS_PER_HAND)) < contact_fraction
    forces[pressed] = rng.uniform(0.5, 5.0, int(pressed.sum()))
    state = np.zeros(STATE_DIM, dtype=np.float32)
    state[:ACTIVE_DIM] = rng.uniform(-0.5, 0.5, ACTIVE_DIM)
    return RawObservation(images, default_layout().tactile_image(forces), state, INSTRUCTION)


def sync(device: torch.device) -> None:
    if device.type == "cuda":
        torch.cuda.synchronize(device)


def timed(fn, device: torch.device, repeats: int, warmup: int = 2) -> list[float]:
    def call():
        fn()
        sync(device)
    return time_call(call, repeats=repeats, warmup=warmup)


def ms(samples: list[float]) -> tuple[float, float]:
    return median(samples) * 1e3, percentile(samples, 90) * 1e3


def bench_latency(repeats: int) -> None:
    rows = []
    cpu = torch.device("cpu")
    for preset in ("tiny", "cpu"):
        torch.manual_seed(0)
        model = VTLAModel(load_config(preset)).eval()
        policy = VTLAPolicy(model, BuiltinTokenizer(), NormStats.identity())
        for label, fraction in (("24% taxels (paper's peak)", 0.24), ("all taxels (worst case)", 1.0)):
            raw = contract_observation(fraction)
            args = (raw.images, raw.tactile_images, raw.state, raw.instruction)
            cached = timed(lambda: policy.infer(*args, seed=0), cpu, repeats)
            obs = policy.builder([raw])
            recompute = timed(lambda: model.sample_actions(obs, seed=0, use_cache=False), cpu,
                              max(3, repeats // 4))
            med, p90 = ms(cached)
            rows.append([preset, f"{model.num_parameters() / 1e6:.1f}M", label, "fp32",
                         f"{med:.1f}", f"{p90:.1f}", f"{median(recompute) * 1e3:.0f}",
                         f"{median(recompute) / median(cached):.1f}x",
                         f"{med / GOAL_CPU_MS:.2f}" if preset == "cpu" else "-"])
        if preset == "cpu":
            bf16 = VTLAPolicy(VTLAModel(load_config(preset)).eval().to(torch.bfloat16),
                              BuiltinTokenizer(), NormStats.identity())
            raw = contract_observation(1.0)
            args = (raw.images, raw.tactile_images, raw.state, raw.instruction)
            med, p90 = ms(timed(lambda: bf16.infer(*args, seed=0), cpu, repeats))
            rows.append([preset, f"{model.num_parameters() / 1e6:.1f}M", "all taxels (worst case)",
                         "bf16", f"{med:.1f}", f"{p90:.1f}", "-", "-", f"{med / GOAL_CPU_MS:.2f}"])
    print_table(f"50-step chunk latency, VTLAPolicy.infer at contract inputs, 10 Euler steps, "
                f"{torch.get_num_threads()} threads, repeats {repeats}",
                ["preset", "params", "contact", "dtype", "median ms", "p90 ms",
                 "recompute-every-step ms", "cache speedup", "median / 150 ms goal"], rows)


def paper_split_config(**overrides):
    """The paper's token split (1562 tokens) with narrow widths and 4 layers."""
    return load_config("paper", overrides={
        "vision": {"encoder": {"width": 128, "depth": 2, "mlp_dim": 512, "num_heads": 2}},
        "tactile": {"encoder": {"width": 128, "depth": 2, "mlp_dim": 512, "num_heads": 2}},
        "backbone": {"width": 256, "depth": 4, "mlp_dim": 1024, "num_heads": 8, "head_dim": 32},
        "expert": {"width": 128, "depth": 4, "mlp_dim": 512, "num_heads": 8, "head_dim": 32},
        **overrides})


def bench_cache(repeats: int) -> None:
    cfg = paper_split_config()
    torch.manual_seed(0)
    model = VTLAModel(cfg).eval()
    builder = ObservationBuilder(cfg, BuiltinTokenizer(), NormStats.identity())
    cpu = torch.device("cpu")
    rows = []
    for label, fraction, compact in (("all 1512 prefix tokens kept", 1.0, False),
                                     ("inactive tokens dropped, 24% taxels", 0.24, True)):
        obs = builder([contract_observation(fraction)])
        cached = timed(lambda: model.sample_actions(obs, seed=0, compact_prefix=compact), cpu, repeats)
        recompute = timed(lambda: model.sample_actions(obs, seed=0, use_cache=False), cpu,
                          max(3, repeats // 4))
        speedup = median(recompute) / median(cached)
        rows.append([label, cfg.num_tokens, f"{median(cached) * 1e3:.0f}",
                     f"{median(recompute) * 1e3:.0f}", f"{speedup:.1f}x",
                     "yes" if speedup >= 5 else "NO"])
    print_table(f"Cached prefix vs recomputing it every step, paper token split, scaled widths "
                f"({model.num_parameters() / 1e6:.1f}M params), fp32 CPU, "
                f"{torch.get_num_threads()} threads",
                ["prefix", "tokens", "cached ms", "recompute ms", "speedup", ">= 5x goal"], rows)


def bench_paper(repeats: int, cpu_depth: int) -> None:
    cuda = torch.cuda.is_available()
    device = torch.device("cuda" if cuda else "cpu")
    overrides = {}
    if not cuda:
        overrides = {key: {"depth": cpu_depth} for key in ("backbone", "expert")}
        overrides["vision"] = {"encoder": {"depth": cpu_depth}}
        overrides["tactile"] = {"encoder": {"depth": cpu_depth}}
    cfg = load_config("paper", overrides=overrides)
    torch.manual_seed(0)
    dtype = torch.bfloat16
    with torch.device(device):
        model = VTLAModel(cfg)
    model = model.to(dtype).eval()
    obs = ObservationBuilder(cfg, BuiltinTokenizer(), NormStats.identity())(
        [contract_observation(0.24)]).to(device)
    samples = timed(lambda: model.sample_actions(obs, seed=0), device, repeats,
                    warmup=3 if cuda else 1)
    med, p90 = ms(samples)
    where = torch.cuda.get_device_name(device) if cuda else f"CPU ({torch.get_num_threads()} threads)"
    depth = "full depth" if cuda else f"depth {cpu_depth} per stack (reduced)"
    reference = (f"{med / GOAL_H100_MS:.2f} of 35 ms goal; pi0 4090: {PI0_RTX4090_MS:.0f} ms"
                 if cuda else "- (not comparable: reduced depth on CPU)")
    print_table(f"paper preset, bf16, sample_actions (10 steps, cached), {where}",
                ["preset", "params", "layers", "tokens", "median ms", "p90 ms", "vs reference"],
                [["paper", f"{model.num_parameters() / 1e9:.2f}B", depth, cfg.num_tokens,
                  f"{med:.1f}", f"{p90:.1f}", reference]])


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--repeats", type=int, default=20)
    parser.add_argument("--only", choices=("latency", "cache", "paper"))
    parser.add_argument("--paper-depth", type=int, default=1,
                        help="layers per stack for the paper preset on CPU (default 1)")
    parser.add_argument("--threads", type=int, default=2, help="torch CPU threads (default 2)")
    args = parser.parse_args(argv)
    torch.set_num_threads(args.threads)
    load = os.getloadavg()
    print(f"CPU: {os.cpu_count()} cores, torch {torch.__version__}, OMP_WAIT_POLICY="
          f"{os.environ.get('OMP_WAIT_POLICY', 'unset (spinning)')}, load average before "
          f"{load[0]:.2f} {load[1]:.2f} {load[2]:.2f} (shared machine: other jobs slow this down)")
    if args.only in (None, "latency"):
        bench_latency(args.repeats)
    if args.only in (None, "cache"):
        bench_cache(max(3, args.repeats // 4))
    if args.only in (None, "paper"):
        bench_paper(max(2, args.repeats // 4), args.paper_depth)
    load = os.getloadavg()
    print(f"\nload average after: {load[0]:.2f} {load[1]:.2f} {load[2]:.2f}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
