"""How much command error a task's demonstrations tolerate: each episode of an exported sim
dataset is played back open loop (its recorded absolute targets, ROS-free against the simulator,
the scene rebuilt from the episode's seed) with a random offset held for each 10-step chunk, as a
policy replanning every 10 steps would add it: on the EE positions (mm, every arm) or on the hand
joint targets (rad, every joint), and the episode's status decides. The reference in the same run
is the playback without offsets, which should reach every episode's recorded subtask sequence
(demonstrations recorded with ``--disturb`` are played back without the sim's disturbances their
commands recovered from, so a few may not). Instead of a dataset, ``--task`` and ``--seeds`` record
the task's scripted expert ROS-free (nominal plan) on those seeds and play that back: tolerance
on seeds no dataset was made for.

A policy that cannot see what the expert saw (the earbud's pose: the expert's roll is closed on
it) is at best this playback plus its own errors, so this bounds what the single-seed overfit
check (bench/overfit.py) can reach for a given closed-loop error.

    python bench/command_noise.py --dataset out/bench/overfit/dataset [--trials 3]
                                  [--ee-mm 0.6,1,2] [--hand-rad 0.005,0.01] [--ee-axes z]
    python bench/command_noise.py --task earbud_flipping --seeds 100:108
"""
from __future__ import annotations

import argparse
import sys
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parent))
from _common import print_table  # noqa: E402

from star_msgs_py.contract import CONTROL_RATE_HZ, SIDES  # noqa: E402
from star_msgs_py.vectors import EE_SLICES, HAND_SLICES  # noqa: E402
from star_policy.control.replay import ReplayEpisode, read_replay_episode  # noqa: E402
from star_policy.evaluation.metrics import wilson_interval  # noqa: E402
from star_sim_bridge.config import SimConfig  # noqa: E402
from star_sim_bridge.expert import plan_episode  # noqa: E402
from star_sim_bridge.expert.rollout import observe, rollout  # noqa: E402
from star_sim_bridge.simulator import Simulation  # noqa: E402
from star_teleop.dataset.reader import episode_paths  # noqa: E402
from star_teleop.dataset.sim_origin import SimOrigin  # noqa: E402

REPLAN_STEPS = 10


def simulation(task: str, seed: int) -> Simulation:
    return Simulation(SimConfig.load(None, task=task, seed=seed, realtime=False,
                                     render={"width": 64, "height": 64}))


def expert_episode(task: str, seed: int) -> ReplayEpisode:
    """The task's scripted expert (nominal plan) played ROS-free on ``seed``, as an episode of
    its commands, one frame per command at the observation's time."""
    sim = simulation(task, seed)
    expert = plan_episode(sim.task, seed, observe(sim, 0.0), variation_scale=0.0)
    times, commands = [], []

    def act(obs) -> np.ndarray:
        times.append(int(round(obs.time_s * 1e9)))
        commands.append(np.asarray(expert.action(obs), dtype=np.float64))
        return commands[-1]

    status = rollout(sim, act, 120.0, done=lambda: expert.done)
    origin = SimOrigin(task, seed, 0, status.subtasks, status.sequence)
    return ReplayEpisode(f"{task}_seed{seed}", origin, np.array(times), np.array(commands))


def play(episode: ReplayEpisode, kind: str, size: float, rng: np.random.Generator,
         axes: str = "xyz") -> str:
    """Subtask sequence of the episode's actions played open loop with a held offset of ``size``
    per chunk on ``kind`` ("ee": EE positions along ``axes`` of base_link, m; "hand": hand
    joints, rad); each observation gets the frame the replay policy would give it
    (``ReplayEpisode.frame_of``)."""
    axis_index = ["xyz".index(a) for a in axes]
    sim = simulation(episode.origin.sim_task, episode.origin.seed)
    columns = np.concatenate([EE_SLICES[s].start + np.array(axis_index) if kind == "ee"
                              else np.arange(HAND_SLICES[s].start, HAND_SLICES[s].stop)
                              for s in SIDES])
    actions = episode.action
    offsets = rng.normal(0.0, size, (len(actions) // REPLAN_STEPS + 1, len(columns)))

    def act(obs) -> np.ndarray:
        k = episode.frame_of(int(round(obs.time_s * 1e9)))
        command = actions[k].copy()
        command[columns] += offsets[k // REPLAN_STEPS]
        return command

    return rollout(sim, act, episode.end_s + 1.0).sequence


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    source = parser.add_mutually_exclusive_group(required=True)
    source.add_argument("--dataset", type=Path, help="an exported sim dataset")
    source.add_argument("--task", help="or: record this task's scripted expert on --seeds")
    parser.add_argument("--seeds", default="0:8", help="start:stop, with --task")
    parser.add_argument("--trials", type=int, default=3, help="noise seeds per episode and level")
    parser.add_argument("--ee-mm", default="0.6,1,2", help="EE offset standard deviations, mm")
    parser.add_argument("--hand-rad", default="0.005,0.01", help="hand joint offsets, rad")
    parser.add_argument("--ee-axes", default="xyz", help="the base_link axes the EE offsets move "
                        "along (e.g. z: height only)")
    args = parser.parse_args()
    if args.task:
        start, stop = (int(v) for v in args.seeds.split(":"))
        episodes = [expert_episode(args.task, seed) for seed in range(start, stop)]
        print(f"[command-noise] expert: {' '.join(e.origin.subtask_sequence for e in episodes)}",
              flush=True)
    else:
        episodes = [e for e in map(read_replay_episode, episode_paths(args.dataset))
                    if e is not None]
    if not episodes:
        sys.exit(f"no episodes in {args.dataset}")
    levels = [("none", "ee", 0.0, 1)]
    axes = "" if args.ee_axes == "xyz" else f" ({args.ee_axes})"
    levels += [(f"EE{axes} {v} mm", "ee", float(v) * 1e-3, args.trials)
               for v in args.ee_mm.split(",") if v]
    levels += [(f"hand {v} rad", "hand", float(v), args.trials)
               for v in args.hand_rad.split(",") if v]
    rows = []
    for label, kind, size, trials in levels:
        outcomes = []
        for n, episode in enumerate(episodes):
            for t in range(trials):
                sequence = play(episode, kind, size, np.random.default_rng([n, t]), args.ee_axes)
                outcomes.append((sequence, episode.origin.subtask_sequence))
        wins = sum(set(s) == {"1"} for s, _ in outcomes)
        same = sum(s == r for s, r in outcomes)
        low, high = wilson_interval(wins, len(outcomes))
        rows.append([label, f"{wins}/{len(outcomes)} [{low:.2f}, {high:.2f}]",
                     f"{same}/{len(outcomes)}", " ".join(s for s, _ in outcomes[:12])])
        print(f"[command-noise] {label}: {rows[-1][1]}", flush=True)
    source = args.dataset or f"the {args.task} expert, seeds {args.seeds}"
    print_table(f"Open-loop playback of {len(episodes)} demonstrations of {source} with a "
                f"random offset held per {REPLAN_STEPS}-step chunk (ROS-free, {CONTROL_RATE_HZ:g} Hz)",
                ["offset (std)", "success", "recorded sequence", "sequences (first 12)"], rows)
    return 0


if __name__ == "__main__":
    sys.exit(main())
