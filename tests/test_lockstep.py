"""Lockstep evaluation: the sim waits for the policy node through DDS (hold and permit
topics), so a trial's command stream depends only on the checkpoint, the seed and the noise
seed; a chunk that takes long here holds physics at its request + latency; a policy that never
permits makes the sim warn once and run free."""
import json
import time
from pathlib import Path

import numpy as np
from rclpy.parameter import Parameter

from policy_fixtures import tiny_checkpoint
from star_msgs_py.joint_codec import decode_named_positions
from star_msgs_py.lockstep_codec import Permit
from star_msgs_py.pose_codec import decode_pose
from star_policy.evaluation import cli as eval_cli
from star_policy.evaluation.runner import TrialRunner
from star_policy.infer_node import PolicyNode
from star_policy.simulation import SIM_TIME, SimSession
from star_sim_bridge.lockstep import LockstepGate

TASK = "multi_object_grasping"
LATENCY_S = 0.1


def lockstep_policy(session, ckpt, **extra):
    params = [SIM_TIME, Parameter("checkpoint", value=str(ckpt)), Parameter("enabled", value=False),
              Parameter("lockstep.enabled", value=True),
              Parameter("lockstep.latency_s", value=LATENCY_S),
              Parameter("inference.seed", value=0)]
    params += [Parameter(k, value=v) for k, v in extra.items()]
    return session.add(PolicyNode(context=session.context, parameter_overrides=params))


def decoded(commands):
    """A trial's command stream (TrialRunner.last_commands) as (key, stamp relative to the
    episode start, values), sorted."""
    decode = {"ee_command": decode_pose, "joint_command": lambda m: decode_named_positions(m)[1]}
    out = [(k, t, np.asarray(decode[k.split("/")[1]](m))) for k, t, m in commands]
    return sorted(out, key=lambda e: (e[1], e[0]))


def test_gate_waits_for_permit_and_commands_then_gives_up_once():
    warnings = []
    gate = LockstepGate(timeout_s=0.2, warn=warnings.append)
    gate.start_epoch(100)
    assert not gate.may_step(100)
    gate.offer(Permit(gate.session, 99, 10**9, {}))        # another episode's permit: ignored
    assert not gate.may_step(100) and gate.stale_permits == 1
    earlier_sim = LockstepGate(timeout_s=0.2, warn=warnings.append).session
    assert earlier_sim != gate.session                     # a restarted sim's latched permit
    gate.offer(Permit(earlier_sim, 100, 10**9, {}))        # for the same epoch: not its own
    assert not gate.may_step(100) and gate.stale_permits == 2
    gate.offer(Permit(gate.session, 100, 200, {"left_arm/ee_command": 150}))
    assert not gate.may_step(100)                          # its command has not arrived
    gate.command_arrived("left_arm/ee_command", 150)
    assert gate.may_step(100) and gate.may_step(198) and not gate.may_step(200)
    deadline = time.monotonic() + 30
    while not gate.wait(200, max_wait_s=0.05):             # no newer permit: gives up
        assert time.monotonic() < deadline
    assert gate.timeouts == 1 and len(warnings) == 1 and "no permit" in warnings[0]
    gate.start_epoch(300)                                  # a reset: lockstep again
    assert not gate.may_step(300)


def test_lockstep_trials_repeat_command_for_command(tmp_path):
    ckpt = tiny_checkpoint(tmp_path / "ckpt")
    seconds = 1.0
    with SimSession(task=TASK, seed=3, render_size=64, lockstep=True) as session:
        # a chunk every 10 steps: many chunk boundaries, each with its latency, in 3 s of trials
        policy = lockstep_policy(session, ckpt, replan_steps=10)
        runner = TrialRunner(session, lockstep=True)
        streams, results = [], []
        for seed in (3, 4, 3):
            result = runner.trial(TASK, seed, seconds)
            start = result.status.episode_start_ns
            streams.append([(k, t - start, v) for k, t, v in decoded(runner.last_commands)])
            results.append(result)
        used = [t.first_command_ns - t.snapshot_ns for t in policy.controller.timings
                if t.first_command_ns is not None]
    assert len(used) >= 9 and set(used) == {int(LATENCY_S * 1e9)}   # each chunk from T + latency
    first, _, again = streams                  # seed 4 between: a reset mid-chunk, other scene
    assert [r.status.sequence for r in results] == ["00000000"] * 3
    assert len(first) > 4 * 20                                  # four topics, ~25 ticks each
    ticks = sorted({t for _, t, _ in first})
    grid = [round(k * 1e9 / 30) for k in range(31)]
    assert set(ticks) <= set(grid) and ticks == grid[grid.index(ticks[0]):][:len(ticks)]
    assert ticks[-1] == grid[30]             # up to the tick at the trial's end, none after it
    assert all(sum(u == t for _, u, _ in first) == 4 for t in ticks)   # every topic, every tick
    assert [(k, t) for k, t, _ in again] == [(k, t) for k, t, _ in first]
    for r in (results[0], results[2]):       # the count and sim time are of that stream too
        assert r.commands == sum(k == "left_arm/ee_command" for k, _, _ in first)
        assert r.sim_s == seconds
    for (_, _, a), (_, _, b) in zip(first, again):
        np.testing.assert_array_equal(a, b)                     # bit for bit
    left = [v for k, _, v in first if k == "left_arm/ee_command"]
    assert any(not np.array_equal(left[0], v) for v in left)    # the commands move


def test_a_slow_chunk_holds_the_sim_at_request_plus_latency(tmp_path):
    ckpt = tiny_checkpoint(tmp_path / "ckpt")
    with SimSession(task=TASK, seed=3, render_size=64, lockstep=True) as session:
        policy = lockstep_policy(session, ckpt)
        sim = session.sim.runner.sim
        advanced = []
        infer = policy.worker.infer

        def slow(*args):
            before = sim.time_ns
            time.sleep(0.5)                  # 5x the latency this node may take in sim time
            advanced.append(sim.time_ns - before)
            return infer(*args)
        policy.worker.infer = slow
        runner = TrialRunner(session, lockstep=True)
        result = runner.trial(TASK, 5, 1.0)
    assert len(advanced) >= 2 and result.commands > 0
    assert max(advanced) <= LATENCY_S * 1e9 + sim.dt_ns         # physics waited for the chunk


def test_eval_video_writes_playable_mp4s_a_chart_and_keeps_failed_mcaps(tmp_path, capsys):
    import av

    ckpt = tiny_checkpoint(tmp_path / "ckpt")
    video, mcap = tmp_path / "video", tmp_path / "mcap"
    assert eval_cli.main(["--checkpoint", str(ckpt), "--task", f"{TASK},postcard_retrieval",
                          "--episodes", "1", "--seconds", "1.0", "--seed", "3", "--render-size",
                          "64", "--video", str(video), "--mcap", str(mcap),
                          "--report", str(tmp_path / "eval.json")]) == 0
    out = capsys.readouterr().out
    assert f"[eval] {TASK}: 1 trials" in out and "[eval] postcard_retrieval: 1 trials" in out
    report = json.loads((tmp_path / "eval.json").read_text())
    assert set(report["per_task"]) == {TASK, "postcard_retrieval"} and report["setup"]["lockstep"]
    for trial in report["trials"]:
        with av.open(trial["video"]) as container:
            frames = [f.to_ndarray(format="rgb24") for f in container.decode(video=0)]
        assert len(frames) == trial["video_frames"] >= 25       # ~30 frame sets in 1 sim s
        assert frames[0].shape == (268, 5 * 224, 3)
        assert not trial["success"] and Path(trial["mcap"]).is_file()   # failed: MCAP kept
    assert (video / "sr_tcr.png").read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
