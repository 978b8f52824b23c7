"""Demonstrations and closed-loop evaluation in the sim: the scripted expert's plan, the
collection pipeline (sim -> expert -> recorder -> export) and SR/TCR from real episode status."""
import dataclasses
import json
import threading
from types import SimpleNamespace

import numpy as np
import pytest
from rclpy.parameter import Parameter

from policy_fixtures import tiny_checkpoint
from star_msgs_py.contract import SIDES, hand_joint_names
from star_msgs_py.vectors import EE_SLICES, HAND_SLICES, RobotVector, pack
from star_policy.collect import KEEP, collect
from star_policy.evaluation import cli as eval_cli
from star_policy.evaluation.metrics import summarize
from star_policy.evaluation.runner import TrialRunner
from star_policy.infer_node import PolicyNode
from star_policy.simulation import SIM_TIME, SimSession, wait_for
from star_sim_bridge.config import SimConfig
from star_sim_bridge.expert import NoExpertError, plan_episode
from star_sim_bridge.expert.rollout import observe, rollout
from star_sim_bridge.simulator import Simulation
from star_sim_bridge.tasks.spec import load_task
from star_teleop.dataset.reader import episode_paths, open_episode

TASK = "multi_object_grasping"


def test_expert_plan_puts_all_four_objects_in_the_trash_can():
    sim = Simulation(SimConfig.load(None, task=TASK, seed=0, realtime=False, tactile_noise=False,
                                    render={"width": 64, "height": 64}))
    expert = plan_episode(sim.task, 0, observe(sim, 0.0))
    status = rollout(sim, expert.action, 40.0, done=lambda: expert.done)
    assert expert.done and status.sequence == "11111111"           # all 8 subtasks, both hands
    with pytest.raises(NoExpertError, match="no scripted expert for task 'no_expert'"):
        plan_episode(dataclasses.replace(sim.task, name="no_expert"), 0, observe(sim, 0.0))


def test_collect_records_and_exports_expert_episodes(tmp_path):
    report = collect(tmp_path, task=TASK, episodes=1, seed=0, render_size=64, keep="all",
                     log=lambda _: None)
    episode = report["episodes"][0]
    assert episode["kept"] and episode["sequence"] == "11111111" and episode["sim_s"] > 15.0
    paths = episode_paths(tmp_path / "dataset")
    assert len(paths) == 1 and episode["frames"] > 450             # ~18 s at 30 Hz
    with open_episode(paths[0]) as h5:
        action, state = h5["action"][:], h5["observation/state"][:]
        assert h5.attrs["operator"] == "scripted_expert"
        assert h5["instruction"].asstr()[0] == load_task(TASK).instruction
    ring = action[:, HAND_SLICES["left"].start + 8]                # left ring_mcp: curled out of
    curled = int(np.argmax(ring > 1.4))                            # the ball's pinch, opened for
    opened = curled + int(np.argmax(ring[curled:] < 0.05))         # the can, wrapped round it
    assert 0 < curled < opened and ring[opened:].max() == pytest.approx(1.3)
    assert np.ptp(state[:, 1]) > 0.15 and np.ptp(state[:, 8]) > 0.15   # both arms to the trash can
    saved = json.loads((tmp_path / "collect.json").read_text())
    assert saved["episodes"][0]["seed"] == 0 and (tmp_path / "dataset/norm_stats.json").is_file()


def test_trials_report_sr_and_tcr_from_the_sims_episode_status(tmp_path):
    ckpt = tiny_checkpoint(tmp_path / "ckpt")
    with SimSession(task=TASK, seed=5, render_size=64) as session:
        session.add(PolicyNode(context=session.context, parameter_overrides=[
            SIM_TIME, Parameter("checkpoint", value=str(ckpt)), Parameter("enabled", value=False)]))
        runner = TrialRunner(session)
        first = []
        trial = threading.Thread(target=lambda: first.append(runner.trial(TASK, 7, 1.5)))
        trial.start()
        wait_for(lambda: session.status is not None and session.status.seed == 7, 60.0,
                 "the reset to seed 7")
        top = float(session.sim.runner.sim.task.table["height"])
        session.sim.runner.command(lambda sim: sim.teleport(     # the can lands in the trash can
            objects={"can": (np.array([0.56, 0.0, top + 0.056]), (1.0, 0.0, 0.0, 0.0))}))
        trial.join()
        second = runner.trial(TASK, 8, 1.0)
    assert first[0].status.sequence == "00010000" and second.status.sequence == "00000000"
    assert first[0].sim_s >= 1.5 and first[0].commands > 10
    report = summarize([first[0], second])
    assert report["success_rate"] == 0.0
    assert report["task_completion_rate"] == pytest.approx(1 / 16)
    assert report["subtask_completion_rates"]["left_dispose_2"] == 0.5
    assert [t["seed"] for t in report["trials"]] == [7, 8]


def test_eval_command_runs_sim_and_policy_and_writes_the_report(tmp_path, capsys):
    ckpt = tiny_checkpoint(tmp_path / "ckpt")
    out = tmp_path / "eval.json"
    assert eval_cli.main(["--checkpoint", str(ckpt), "--task", "multi_object_grasping",
                          "--episodes", "1", "--seconds", "1.5",
                          "--seed", "3", "--render-size", "64", "--report", str(out)]) == 0
    assert "SR 0.00, TCR 0.000" in capsys.readouterr().out
    report = json.loads(out.read_text())
    assert report["episodes"] == 1 and report["trials"][0]["seed"] == 3
    assert report["policy"]["counts"]["chunks"] >= 1 and report["trials"][0]["commands"] > 0
    assert report["command_rate_hz"] <= 31.0              # never above the node's 30 Hz


def test_collect_never_deletes_what_it_did_not_write(tmp_path, capsys):
    from star_policy.collect import main, prepare_output
    notes = tmp_path / "mine"
    notes.mkdir()
    (notes / "notes.txt").write_text("keep me")
    with pytest.raises(FileExistsError, match="not a star-collect output"):
        prepare_output(notes, overwrite=True)
    assert (notes / "notes.txt").read_text() == "keep me"
    earlier = tmp_path / "earlier"
    (earlier / "dataset").mkdir(parents=True)
    (earlier / "collect.json").write_text("{}")
    with pytest.raises(FileExistsError, match="--overwrite"):
        prepare_output(earlier, overwrite=False)
    prepare_output(earlier, overwrite=True)
    assert list(earlier.iterdir()) == []
    for argv, message in ((["--output", str(notes)], "not a star-collect output"),
                          (["--output", str(tmp_path / "new"), "--episodes", "0"], "at least 1"),
                          (["--output", str(tmp_path / "new"), "--task", "no_such_task"],
                           "no scripted expert")):
        with pytest.raises(SystemExit) as exit_info:
            main(argv)
        assert exit_info.value.code == 2 and message in capsys.readouterr().err
    assert (notes / "notes.txt").exists() and not (tmp_path / "new").exists()


def test_wilson_interval_matches_the_textbook_values():
    from star_policy.evaluation.metrics import wilson_interval
    assert wilson_interval(18, 20) == pytest.approx((0.699, 0.972), abs=1e-3)
    assert wilson_interval(0, 20) == pytest.approx((0.0, 0.161), abs=1e-3)
    assert wilson_interval(20, 20)[1] == 1.0 and wilson_interval(0, 0) == (0.0, 1.0)


def test_an_episode_that_fails_to_export_is_left_out_and_the_others_go_in(tmp_path):
    from star_policy.collect import export_kept
    from star_teleop.recording.synthetic_traffic import SyntheticRobot
    from synthetic_episodes import full_episode_stamps, write_episode

    good = write_episode(tmp_path, SyntheticRobot(seed=0, image_scale=0.1),
                         full_episode_stamps(1.0), name="good")
    cut = write_episode(tmp_path, SyntheticRobot(seed=1, image_scale=0.1),
                        full_episode_stamps(1.0), name="cut")
    cut.write_bytes(cut.read_bytes()[:len(cut.read_bytes()) // 2])     # a recorder crash
    entries = [{"mcap": str(cut), "kept": True}, {"mcap": str(good), "kept": True},
               {"mcap": None, "kept": False}]
    lines = []
    index = export_kept(entries, tmp_path / "dataset", lines.append)
    assert len(index["episodes"]) == 1 and entries[1]["frames"] == index["frames"] > 0
    assert "frames" not in entries[0] and "unfinished" in entries[0]["export_error"]
    assert len(lines) == 1 and str(cut) in lines[0]
    with pytest.raises(RuntimeError, match="none of the kept episodes"):
        export_kept(entries[:1], tmp_path / "empty", lines.append)


def test_collect_keeps_episodes_by_their_final_status():
    partial = SimpleNamespace(completed=[True, False, False], success=False)
    none = SimpleNamespace(completed=[False, False, False], success=False)
    done = SimpleNamespace(completed=[True, True, True], success=True)
    assert [KEEP["progress"](s) for s in (none, partial, done)] == [False, True, True]
    assert [KEEP["success"](s) for s in (none, partial, done)] == [False, False, True]
    assert [KEEP["all"](s) for s in (none, partial, done)] == [True, True, True]
    with pytest.raises(ValueError, match="keep must be one of"):
        collect("/nonexistent", task="earbud_flipping", episodes=1, keep="some")
