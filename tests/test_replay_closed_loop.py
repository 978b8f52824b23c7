"""Exactness of the data path, closed loop: an expert episode recorded by star-collect, replayed
through the policy node (normalization, to_absolute, chunk execution with latency skipping,
safety) in the lockstep sim, reaches the expert's own subtasks."""
import json

from star_policy.collect import collect
from star_policy.evaluation.replay import evaluate_replay, replay_trials

TASK = "multi_object_grasping"


def test_a_replayed_expert_episode_reaches_the_experts_subtasks(tmp_path):
    collect(tmp_path, task=TASK, episodes=1, seed=2, render_size=64, log=lambda _: None)
    expert = json.loads((tmp_path / "collect.json").read_text())["episodes"][0]
    assert "1" in expert["sequence"]                      # the expert did something to reproduce
    trials = replay_trials(tmp_path / "dataset")
    assert [(t.task, t.seed, t.expected) for t in trials] == [(TASK, 2, expert["sequence"])]
    report = evaluate_replay(tmp_path / "dataset", trials, render_size=64, log=lambda _: None)
    assert report["replay"]["agreeing"] == 1, report["replay"]
    assert report["trials"][0]["sequence"] == expert["sequence"]
    counts = report["policy"]["counts"]
    assert counts["chunks"] >= 25 and counts.get("refused_chunks", 0) == 0
    assert report["policy"]["replayed_chunks"] == {f"{TASK} seed 2": counts["chunks"]}
