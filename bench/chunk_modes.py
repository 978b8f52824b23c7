"""Command discontinuity at chunk boundaries: replanning vs temporal ensembling vs real-time
chunking, at injected inference delays (issue 14 item 4, the part without the sim).

A virtual 30 Hz clock drives the node's own chunk execution (``ActionChunker``: wants_chunk,
guide_for, command) around a real ``VTLAPolicy`` (the ``tiny`` preset, seeded, untrained, with
action statistics of ~1 cm / 0.05 rad per normalized unit): a chunk requested at tick k from the
observation then is delivered ``delay`` later (one in flight at a time, as in the node), and the
robot follows every command exactly (the next state is the last command). Measured per mode and
delay: the jump of the command at the ticks where a newly delivered chunk takes over (max and
mean over the run, EE position in mm and hand joints in rad, both arms/hands) beside the same
within chunks, and the RMS jerk of the EE position. An untrained model's chunks are not a task's
motion: this shows what each mode does at the boundary, not success rates (SR/TCR need a
trained checkpoint in lockstep: not here).

Usage: ``python bench/chunk_modes.py [--seconds 8] [--delays 0,100,200,400] [--checkpoint DIR]``
"""
from __future__ import annotations

import argparse
import sys
from pathlib import Path

import numpy as np
import torch

sys.path.insert(0, str(Path(__file__).resolve().parent))
from _common import print_table  # noqa: E402

RATE = 30.0


def tiny_policy():
    from star_msgs_py.vectors import ACTIVE_DIM, EE_SLICES
    from star_policy.model.config import load_config
    from star_policy.model.normalization import NormStats, VectorStats
    from star_policy.model.policy import VTLAPolicy
    from star_policy.model.tokenizer import BuiltinTokenizer
    from star_policy.model.vtla import VTLAModel

    rng = np.random.default_rng(0)
    targets = np.zeros((2000, 64))          # around the bench's state: the origin, unturned
    targets[:, :ACTIVE_DIM] = rng.normal(0.0, 0.05, (2000, ACTIVE_DIM))
    for ee in EE_SLICES.values():
        targets[:, ee.start:ee.start + 3] = rng.normal(0.0, 0.01, (2000, 3))
        targets[:, ee.start + 3:ee.start + 6] = rng.normal(0.0, 1e-3, (2000, 3))
        targets[:, ee.start + 6] = 1.0
    state = np.zeros((2000, 64))
    state[:, :ACTIVE_DIM] = rng.uniform(-1.0, 1.0, (2000, ACTIVE_DIM))
    stats = NormStats(VectorStats.from_data(state), VectorStats.from_data(targets), "mean_std")
    torch.manual_seed(0)
    model = VTLAModel(load_config("tiny", overrides={"max_token_len": 224}))
    return VTLAPolicy(model, BuiltinTokenizer(model.cfg.state_bins), stats)


def run(policy, obs, mode: str, delay_s: float, ticks: int, replan: int) -> dict:
    from star_msgs_py.vectors import EE_SLICES, HAND_SLICES, as_targets
    from star_policy.control.chunking import ActionChunker
    from star_policy.model.policy import ChunkGuide

    period = 1e9 / RATE
    chunker = ActionChunker(RATE, 50, replan, 0.01 if mode == "ensemble" else None)
    state = obs.state.copy()
    pending, commands, boundary = None, [], []
    for k in range(ticks):
        now = k * period
        took_over = False
        if pending is not None and now >= pending[2]:
            chunker.add(*pending)
            pending, took_over = None, True
        if pending is None and chunker.wants_chunk(now, delay_s * 1e9):
            guide = None
            if mode == "rtc" and (g := chunker.guide_for(int(now), now + delay_s * 1e9)):
                guide = ChunkGuide(g[0], g[1], g[2])
            chunk = policy.infer(obs.images, obs.tactile_images, state, obs.instruction,
                                 seed=k, rtc=guide)
            pending = (as_targets(chunk), int(now), int(now + delay_s * 1e9))
        command = chunker.command(now)
        if command is None:
            command = state.copy()
        commands.append(command)
        boundary.append(took_over and len(commands) > 1)
        state = command.astype(np.float32)
    c = np.array(commands, dtype=np.float64)
    ee = np.concatenate([c[:, EE_SLICES[s]][:, :3] for s in ("left", "right")], axis=1)
    hands = np.concatenate([c[:, HAND_SLICES[s]] for s in ("left", "right")], axis=1)
    d_ee = np.maximum(np.linalg.norm(np.diff(ee[:, :3], axis=0), axis=1),
                      np.linalg.norm(np.diff(ee[:, 3:], axis=0), axis=1)) * 1e3
    d_hand = np.abs(np.diff(hands, axis=0)).max(axis=1)
    at = np.array(boundary[1:])
    jerk = np.diff(ee, n=3, axis=0) * RATE ** 3
    return {"boundaries": int(at.sum()), "ee_max": d_ee[at].max(), "ee_mean": d_ee[at].mean(),
            "ee_inside": d_ee[~at].mean(), "hand_max": d_hand[at].max(),
            "hand_mean": d_hand[at].mean(), "hand_inside": d_hand[~at].mean(),
            "jerk": float(np.sqrt((jerk ** 2).sum(axis=1).mean()))}


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--seconds", type=float, default=8.0)
    parser.add_argument("--delays", default="0,100,200,400", help="ms, comma-separated")
    parser.add_argument("--replan-steps", type=int, default=10)
    parser.add_argument("--threads", type=int, default=1)
    parser.add_argument("--checkpoint", help="a star-train checkpoint instead of the untrained tiny model")
    args = parser.parse_args()
    torch.set_num_threads(args.threads)
    from star_msgs_py.contract import CAMERAS
    from star_msgs_py.taxels import default_layout
    from star_policy.model.preprocessing import RawObservation

    rng = np.random.default_rng(1)
    images = {n: rng.integers(0, 256, (224, 224, 3), dtype=np.uint8) for n in CAMERAS}
    tactile = default_layout().tactile_image(rng.uniform(0.0, 2.0, (2, 268)).astype(np.float32))
    state = np.zeros(64, np.float32)
    state[[6, 13]] = 1.0
    obs = RawObservation(images, tactile, state, "pick up the can")
    if args.checkpoint:
        from star_policy.model.policy import VTLAPolicy
        policy = VTLAPolicy.from_checkpoint(args.checkpoint)
    else:
        policy = tiny_policy()
    ticks = int(args.seconds * RATE)
    rows = []
    for delay_ms in (float(d) for d in args.delays.split(",")):
        for mode in ("replan", "ensemble", "rtc"):
            r = run(policy, obs, mode, delay_ms / 1e3, ticks, args.replan_steps)
            rows.append([mode, f"{delay_ms:.0f}", r["boundaries"],
                         f"{r['ee_max']:.2f} / {r['ee_mean']:.2f}", f"{r['ee_inside']:.2f}",
                         f"{r['hand_max']:.3f} / {r['hand_mean']:.3f}", f"{r['hand_inside']:.3f}",
                         f"{r['jerk']:.0f}"])
            print(rows[-1], flush=True)
    print_table(f"{args.checkpoint or 'tiny preset (untrained)'}, virtual 30 Hz clock, {args.seconds:g} s per run, "
                f"replan_steps {args.replan_steps}, perfect tracking",
                ["mode", "delay ms", "boundaries", "EE jump at boundary mm (max / mean)",
                 "EE step inside mm (mean)", "hand jump at boundary rad (max / mean)",
                 "hand step inside rad (mean)", "EE jerk RMS m/s^3"], rows)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
