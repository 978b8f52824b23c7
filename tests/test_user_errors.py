"""A user's mistake ends every console script with one line on stderr that names the parameter
or file at fault and a non-zero exit, never a traceback (unless STAR_DEBUG=1 asks for it).

Each case runs the installed console script as a user does, in its own process."""
from __future__ import annotations

import os
import subprocess
import sys
from pathlib import Path

import pytest

from policy_fixtures import synthetic_dataset, tiny_checkpoint

BIN = Path(sys.executable).parent


def run_script(name: str, *args: str, timeout: float = 180.0, **env: str
               ) -> subprocess.CompletedProcess:
    return subprocess.run([str(BIN / name), *args], capture_output=True, text=True,
                          timeout=timeout, env={**os.environ, **env})


def error_lines(result: subprocess.CompletedProcess) -> list[str]:
    """stderr's lines, leaving out rcl's own log lines (``[ERROR] [...] [rcl]: ...``)."""
    return [line for line in result.stderr.splitlines() if line.strip() and "[rcl]" not in line]


def assert_one_line(result: subprocess.CompletedProcess, prog: str, *names: str) -> None:
    assert result.returncode == 2, (result.returncode, result.stderr[-3000:])
    assert "Traceback" not in result.stderr, result.stderr[-3000:]
    lines = error_lines(result)
    assert len(lines) == 1, lines
    assert lines[0].startswith(f"{prog}: error: "), lines
    for name in names:
        assert name in lines[0], (name, lines[0])


@pytest.fixture(scope="module")
def checkpoint(tmp_path_factory) -> Path:
    return tiny_checkpoint(tmp_path_factory.mktemp("ckpt") / "ckpt")


def test_replay_without_a_source():
    assert_one_line(run_script("star-replay"), "star_teleop replay", "mcap_path", "motion")


def test_infer_without_a_checkpoint():
    assert_one_line(run_script("star-infer"), "star_policy infer", "checkpoint")


def test_infer_with_a_truncated_weights_file(checkpoint, tmp_path):
    broken = tmp_path / "broken"
    broken.mkdir()
    for f in checkpoint.iterdir():
        (broken / f.name).write_bytes(f.read_bytes())
    weights = broken / "model.safetensors"
    weights.write_bytes(weights.read_bytes()[:1000])
    result = run_script("star-infer", "--ros-args", "-p", f"checkpoint:={broken}")
    assert_one_line(result, "star_policy infer", str(weights))


def test_infer_with_an_unknown_config_key(checkpoint, tmp_path):
    config = tmp_path / "policy.yaml"
    config.write_text("inference:\n  no_such_key: 1\n")
    result = run_script("star-infer", "--ros-args", "-p", f"checkpoint:={checkpoint}",
                        "-p", f"config_file:={config}")
    assert_one_line(result, "star_policy infer", str(config), "no_such_key")


def test_train_with_an_unknown_recipe_key(tmp_path):
    recipe = tmp_path / "recipe.yaml"
    recipe.write_text("run:\n  stepz: 3\n")
    result = run_script("star-train", "--dataset", str(tmp_path), "--output",
                        str(tmp_path / "run"), "--config", str(recipe))
    assert_one_line(result, "star-train", str(recipe), "run.stepz")


def test_sim_with_an_unknown_config_key(tmp_path):
    config = tmp_path / "sim.yaml"
    text = (Path(__file__).resolve().parents[1] / "config" / "sim.yaml").read_text()
    config.write_text(text.replace("\nrender:\n", "\nrender:\n  no_such_key: 1\n", 1))
    result = run_script("star-sim", "--ros-args", "-p", f"config_file:={config}")
    assert_one_line(result, "star_sim_bridge sim", str(config), "no_such_key")


def test_sim_with_an_unknown_task():
    result = run_script("star-sim", "--ros-args", "-p", "task:=no_such_task")
    assert_one_line(result, "star_sim_bridge sim", "no_such_task", "earbud_flipping")


def test_sim_with_a_parameter_of_the_wrong_type():
    result = run_script("star-sim", "--ros-args", "-p", "seed:=abc")
    assert_one_line(result, "star_sim_bridge sim", "seed")


def test_sim_with_malformed_ros_arguments():
    result = run_script("star-sim", "--ros-args", "-p", "seed")
    assert_one_line(result, "star_sim_bridge sim", "invalid ROS arguments")


def test_record_with_a_bad_compression(tmp_path):
    result = run_script("star-record", "--ros-args", "-p", "compression:=bogus",
                        "-p", f"output_dir:={tmp_path}")
    assert_one_line(result, "star_teleop record", "compression", "bogus")


def test_train_on_a_directory_that_is_no_dataset(tmp_path):
    (tmp_path / "notes.txt").write_text("not a dataset\n")
    result = run_script("star-train", "--dataset", str(tmp_path), "--output",
                        str(tmp_path / "run"), "--steps", "1")
    assert_one_line(result, "star-train", str(tmp_path))


def test_train_refuses_an_earlier_run_without_resume(tmp_path):
    dataset = synthetic_dataset(tmp_path / "data", episodes=1, seconds=1.0)
    run = tmp_path / "run"
    earlier = run / "checkpoints" / "00000001"
    earlier.mkdir(parents=True)
    (earlier / "model.safetensors").write_bytes(b"weights of an earlier run")
    result = run_script("star-train", "--dataset", str(dataset), "--output", str(run),
                        "--steps", "1")
    assert_one_line(result, "star-train", str(run), "--resume", "--overwrite")
    assert (earlier / "model.safetensors").read_bytes() == b"weights of an earlier run"


def test_export_of_an_unreadable_episode_reports_it_once(tmp_path):
    episode = tmp_path / "episode_0001"
    episode.mkdir()
    (episode / "episode.mcap").write_bytes(b"not an mcap file")
    result = run_script("star-export", str(episode), "-o", str(tmp_path / "dataset"),
                        "--no-progress")
    assert result.returncode == 1, result.stderr
    assert "Traceback" not in result.stderr, result.stderr
    assert "EXPORT FAILED" in result.stderr and "episode.mcap" in result.stderr
    assert not (tmp_path / "dataset").exists()


def test_debug_switch_shows_the_traceback():
    result = run_script("star-replay", STAR_DEBUG="1")
    assert result.returncode != 0
    assert "Traceback" in result.stderr and "mcap_path" in result.stderr
