"""The trainer under torchrun on 2 gloo processes: DDP trains what one process trains at the same
global batch (the logged losses agree to float rounding) and only rank 0 writes; FSDP shards a
reduced-depth `paper` model across the two processes and gathers it into a loadable checkpoint."""
import json
import os
import re
import subprocess
import sys

import pytest
import yaml

from policy_fixtures import synthetic_dataset
from star_policy.model.checkpoint import load_checkpoint
from star_policy.training.checkpoints import latest_checkpoint
from star_policy.training.config import TrainConfig, load_train_config
from star_policy.training.trainer import METRICS_FILE, TENSORBOARD_DIR, Trainer


@pytest.fixture(scope="module")
def dataset_dir(tmp_path_factory):
    return synthetic_dataset(tmp_path_factory.mktemp("ddp_data"), episodes=2, seconds=1.0)


def _recipe(tmp_path, name: str, **changes) -> tuple[TrainConfig, str]:
    data = load_train_config("tiny").to_dict()
    data["name"] = name
    data["data"]["batch_size"] = 4
    data["schedule"]["warmup_steps"] = 1
    data["run"].update(steps=3, log_every=1, save_every=100, num_threads=1)
    for section, values in changes.items():
        data[section] = {**data[section], **values}
    path = tmp_path / f"{name}.yaml"
    path.write_text(yaml.safe_dump(data))
    return TrainConfig.from_dict(data), str(path)


def _torchrun(args: list[str], timeout: float) -> str:
    env = {**os.environ, "OMP_NUM_THREADS": "1"}
    done = subprocess.run([sys.executable, "-m", "torch.distributed.run", "--standalone",
                           "--nproc_per_node", "2", "-m", "star_policy.training.cli", *args,
                           "--no-progress"], capture_output=True, text=True, env=env,
                          timeout=timeout)
    assert done.returncode == 0, done.stdout[-3000:] + done.stderr[-3000:]
    return done.stdout


@pytest.mark.slow
def test_two_ddp_processes_train_what_one_process_trains(dataset_dir, tmp_path):
    config, path = _recipe(tmp_path, "ddp")
    one = Trainer(config, dataset_dir, tmp_path / "one", log=lambda _: None).run().history
    out = _torchrun(["--dataset", str(dataset_dir), "--output", str(tmp_path / "two"),
                     "--config", path], timeout=600)
    two = [json.loads(line) for line in (tmp_path / "two" / METRICS_FILE).read_text().splitlines()]
    assert [r["step"] for r in two] == [1, 2, 3]              # one writer, not two
    for a, b in zip(one, two):
        for key in ("loss", "flow", "future_tactile", "grad_norm"):
            assert b[key] == pytest.approx(a[key], rel=1e-4, abs=1e-6), (key, a["step"])
    assert "2 processes (ddp)" in out and out.count("[train] step 1 ") == 1
    assert out.count("done at step 3") == 1
    assert len(list((tmp_path / "two" / TENSORBOARD_DIR).iterdir())) == 1
    ckpt = load_checkpoint(latest_checkpoint(tmp_path / "two"), use_ema=False)
    reference = load_checkpoint(latest_checkpoint(tmp_path / "one"), use_ema=False)
    for name, value in reference.model.state_dict().items():
        assert (ckpt.model.state_dict()[name] - value).abs().max() < 1e-3, name


@pytest.mark.slow
def test_fsdp_shards_a_reduced_depth_paper_model_over_two_processes(dataset_dir, tmp_path):
    layer = {"depth": 1}
    _, path = _recipe(tmp_path, "fsdp_paper", model={
        "preset": "paper", "overrides": {
            "vision": {"encoder": layer}, "tactile": {"encoder": layer},
            "backbone": layer, "expert": layer, "recipe": {"vtp_init": False},
            "vocab_size": 1024, "max_token_len": 224}},     # the embedding table cut for memory
        data={"batch_size": 2}, optimizer={"ema_decay": None},
        run={"steps": 1, "parallel": "fsdp"})
    out = _torchrun(["--dataset", str(dataset_dir), "--output", str(tmp_path / "fsdp"),
                     "--config", path], timeout=900)
    held, total = map(int, re.search(r"rank 0 holds (\d+) of (\d+) parameters", out).groups())
    assert 0.49 * total < held < 0.51 * total, (held, total)
    model = load_checkpoint(latest_checkpoint(tmp_path / "fsdp")).model
    assert model.num_parameters() == total and model.cfg.backbone.width == 2048
    assert "done at step 1" in out
