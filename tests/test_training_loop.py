"""The training recipe on a small exported dataset: the loss falls, checkpoints load as policies,
resuming continues exactly, the schedule and the recipe files."""
import dataclasses
import json

import numpy as np
import pytest
import torch

from policy_fixtures import synthetic_dataset
from star_policy.model.config import ConfigError
from star_policy.model.policy import VTLAPolicy
from star_policy.training import cli
from star_policy.training.checkpoints import STATE_JSON, latest_checkpoint
from star_policy.training.config import TrainConfig, load_train_config
from star_policy.training.data import ChunkDataset
from star_policy.training.trainer import METRICS_FILE, Trainer, learning_rate


@pytest.fixture(scope="module")
def dataset_dir(tmp_path_factory):
    return synthetic_dataset(tmp_path_factory.mktemp("train_data"), episodes=2, seconds=1.5)


def recipe(**run) -> TrainConfig:
    base = load_train_config("tiny")
    return dataclasses.replace(
        base, data=dataclasses.replace(base.data, batch_size=4),
        schedule=dataclasses.replace(base.schedule, warmup_steps=2),
        run=dataclasses.replace(base.run, **{"log_every": 1, "save_every": 100, **run})).validate()


def test_a_few_steps_reduce_the_loss(dataset_dir, tmp_path):
    result = Trainer(recipe(steps=24), dataset_dir, tmp_path, log=lambda _: None).run()
    losses = [r["loss"] for r in result.history]
    assert len(losses) == 24 and all(np.isfinite(losses))
    assert np.mean(losses[-4:]) < 0.8 * np.mean(losses[:4]), losses
    records = [json.loads(line) for line in (tmp_path / METRICS_FILE).read_text().splitlines()]
    assert [r["step"] for r in records] == list(range(1, 25))
    assert {"flow", "future_tactile", "lr", "grad_norm", "s_per_step"} <= set(records[0])
    policy = VTLAPolicy.from_checkpoint(latest_checkpoint(tmp_path))
    raw = ChunkDataset(dataset_dir, policy.model.cfg, policy.builder.prompt.tokenizer,
                       policy.norm_stats).raw_observation(0)
    chunk = policy.infer(raw.images, raw.tactile_images, raw.state, raw.instruction, seed=0)
    assert chunk.shape == (50, 64) and np.isfinite(chunk).all() and not chunk[:, 34:].any()


def test_resume_continues_exactly(dataset_dir, tmp_path):
    straight = Trainer(recipe(steps=6), dataset_dir, tmp_path / "a", log=lambda _: None)
    straight.run()
    first = Trainer(recipe(steps=6), dataset_dir, tmp_path / "b", log=lambda _: None)
    first.run(steps=3)
    assert latest_checkpoint(tmp_path / "b").name == "00000003"
    resumed = Trainer(recipe(steps=6), dataset_dir, tmp_path / "b", resume=True, log=lambda _: None)
    assert resumed.start_step == 3
    result = resumed.run()
    assert result.steps == 6 and [r["step"] for r in result.history] == [4, 5, 6]
    for (name, a), (_, b) in zip(straight.model.state_dict().items(),
                                 resumed.model.state_dict().items()):
        assert torch.equal(a, b), name
    sa, sb = straight.optimizer.state_dict()["state"], resumed.optimizer.state_dict()["state"]
    assert all(torch.equal(sa[k]["exp_avg_sq"], sb[k]["exp_avg_sq"]) for k in sa)
    meta = json.loads((latest_checkpoint(tmp_path / "b") / STATE_JSON).read_text())
    assert meta["step"] == 6 and meta["train_config"]["name"] == "tiny"
    other = dataclasses.replace(recipe(steps=6), model=dataclasses.replace(
        recipe().model, overrides={"max_token_len": 256}))
    with pytest.raises(ValueError, match="max_token_len"):
        Trainer(other, dataset_dir, tmp_path / "b", resume=True, log=lambda _: None)


def test_bf16_autocast_step_and_keep_last(dataset_dir, tmp_path):
    trainer = Trainer(recipe(steps=3, bf16=True, save_every=1, keep_last=2), dataset_dir, tmp_path,
                      log=lambda _: None)
    result = trainer.run()
    assert np.isfinite(result.history[-1]["loss"])
    assert sorted(p.name for p in (tmp_path / "checkpoints").iterdir()) == \
        ["00000002", "00000003", "last"]


def test_warmup_then_cosine_to_the_final_rate():
    cfg = load_train_config("tiny")
    o, s = cfg.optimizer, dataclasses.replace(cfg.schedule, warmup_steps=10)
    assert learning_rate(0, o, s, 100) == pytest.approx(o.lr / 10)
    assert learning_rate(9, o, s, 100) == pytest.approx(o.lr)
    assert learning_rate(55, o, s, 100) == pytest.approx((o.lr + s.final_lr) / 2)
    assert learning_rate(100, o, s, 100) == pytest.approx(s.final_lr)
    assert learning_rate(500, o, s, 100) == pytest.approx(s.final_lr)


def test_recipes_load_and_typos_are_errors():
    for name in ("tiny", "cpu", "paper"):
        assert load_train_config(name).name == name
    data = load_train_config("tiny").to_dict()
    data["optimizer"]["learning_rate"] = 1.0
    with pytest.raises(ConfigError, match="optimizer.learning_rate"):
        TrainConfig.from_dict(data)
    with pytest.raises(ConfigError, match="run.steps"):
        load_train_config("tiny").with_overrides(steps=0)
    with pytest.raises(ConfigError, match="batch_size"):
        dataclasses.replace(load_train_config("tiny"), data=dataclasses.replace(
            load_train_config("tiny").data, batch_size=0)).validate()


def test_cli_trains_and_writes_a_checkpoint(dataset_dir, tmp_path, capsys):
    assert cli.main(["--dataset", str(dataset_dir), "--output", str(tmp_path), "--steps", "2"]) == 0
    assert "done at step 2" in capsys.readouterr().out
    assert (tmp_path / "checkpoints" / "last" / "model.safetensors").is_file()


def test_dataloader_workers_give_the_same_run(dataset_dir, tmp_path):
    runs = []
    for workers in (0, 2):
        cfg = recipe(steps=2)
        cfg = dataclasses.replace(cfg, data=dataclasses.replace(cfg.data, num_workers=workers))
        trainer = Trainer(cfg, dataset_dir, tmp_path / str(workers), log=lambda _: None)
        trainer.run()
        runs.append(trainer.model.state_dict())
    assert all(torch.equal(runs[0][k], runs[1][k]) for k in runs[0])
