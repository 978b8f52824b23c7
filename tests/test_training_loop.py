"""The training recipe on a small exported dataset: the loss falls, checkpoints load as policies,
resuming continues exactly, the schedule and the recipe files."""
import dataclasses
import json
import shutil

import numpy as np
import pytest
import torch

from policy_fixtures import synthetic_dataset
from star_policy.model.checkpoint import load_checkpoint
from star_policy.model.config import ConfigError
from star_policy.model.policy import VTLAPolicy
from star_policy.training import cli
from star_policy.training.checkpoints import STATE_JSON, latest_checkpoint
from star_policy.training.config import TrainConfig, load_train_config
from star_policy.training.data import ChunkDataset, dataset_norm_stats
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
    assert {"flow", "future_tactile", "lr", "grad_norm", "s_per_step",
            "grad/backbone/flow", "grad/backbone/future_tactile",
            "grad/backbone/future_tactile_to_flow"} <= set(records[0])
    assert all(r["grad/backbone/future_tactile_to_flow"] > 0 for r in records)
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
    for name, a in straight.ema.shadow.items():                  # the weight EMA resumes too
        assert torch.equal(a, resumed.ema.shadow[name]), name
    sa, sb = straight.optimizer.state_dict()["state"], resumed.optimizer.state_dict()["state"]
    assert all(torch.equal(sa[k]["exp_avg_sq"], sb[k]["exp_avg_sq"]) for k in sa)
    meta = json.loads((latest_checkpoint(tmp_path / "b") / STATE_JSON).read_text())
    assert meta["step"] == 6 and meta["train_config"]["name"] == "tiny"
    other = dataclasses.replace(recipe(steps=6), model=dataclasses.replace(
        recipe().model, overrides={"max_token_len": 256}))
    with pytest.raises(ValueError, match="max_token_len"):
        Trainer(other, dataset_dir, tmp_path / "b", resume=True, log=lambda _: None)


def test_init_from_starts_stage_two_with_fresh_optimizer_and_schedule(dataset_dir, tmp_path):
    quiet = dict(log=lambda _: None)
    Trainer(recipe(steps=3), dataset_dir, tmp_path / "stage1", **quiet).run()
    stage1 = latest_checkpoint(tmp_path / "stage1")
    task = tmp_path / "task"                      # the post-training data: other statistics
    shutil.copytree(dataset_dir, task)
    stats = json.loads((task / "norm_stats.json").read_text())
    stats["action_chunk"]["q99"] = [v + 0.5 for v in stats["action_chunk"]["q99"]]
    (task / "norm_stats.json").write_text(json.dumps(stats))

    post = Trainer(recipe(steps=2), task, tmp_path / "stage2", init_from=stage1, **quiet)
    start = VTLAPolicy.from_checkpoint(stage1).model.state_dict()
    assert post.start_step == 0 and post.optimizer.state_dict()["state"] == {}
    assert all(torch.equal(start[k], v) for k, v in post.model.state_dict().items())
    new_q99 = dataset_norm_stats(task).action.q99
    assert np.array_equal(post.norm_stats.action.q99, new_q99)           # default: recomputed
    kept = Trainer(recipe(steps=2), task, tmp_path / "kept", init_from=stage1,
                   norm_stats="checkpoint", **quiet)
    assert np.array_equal(kept.norm_stats.action.q99, dataset_norm_stats(dataset_dir).action.q99)
    result = post.run()
    assert [r["step"] for r in result.history] == [1, 2]
    assert result.history[0]["lr"] == pytest.approx(learning_rate(0, post.config.optimizer,
                                                                  post.config.schedule, 2))
    meta = json.loads((latest_checkpoint(tmp_path / "stage2") / STATE_JSON).read_text())
    assert meta["step"] == 2 and meta["init_from"] == str(stage1)

    again = Trainer(recipe(steps=4), task, tmp_path / "stage2", resume=True, init_from=stage1,
                    **quiet)
    assert again.start_step == 2                  # its own checkpoint wins over --init-from
    other = dataclasses.replace(recipe(steps=2), model=dataclasses.replace(
        recipe().model, overrides={"max_token_len": 256}))
    with pytest.raises(ValueError, match="max_token_len"):
        Trainer(other, task, tmp_path / "other", init_from=stage1, **quiet)
    with pytest.raises(ValueError, match="norm_stats"):
        Trainer(recipe(), task, tmp_path / "other", init_from=stage1, norm_stats="mean", **quiet)


def test_run_outputs_ema_tensorboard_loss_curve_and_progress(dataset_dir, tmp_path, capsys):
    from tensorboard.backend.event_processing.event_accumulator import EventAccumulator
    trainer = Trainer(recipe(steps=3), dataset_dir, tmp_path, progress=True, log=lambda _: None)
    initial = {k: v.clone() for k, v in trainer.ema.shadow.items()}
    trainer.run()
    bar = capsys.readouterr().err
    assert "3/3" in bar and "<00:00" in bar                  # tqdm's count and remaining time
    last = latest_checkpoint(tmp_path)
    ema, raw = load_checkpoint(last), load_checkpoint(last, use_ema=False)
    assert ema.ema and not raw.ema
    d = trainer.config.optimizer.ema_decay
    for name, p in trainer.model.named_parameters():
        assert torch.equal(raw.model.state_dict()[name], p.detach()), name
        assert torch.equal(ema.model.state_dict()[name], trainer.ema.shadow[name]), name
    moved = [n for n, p in trainer.model.named_parameters() if not torch.equal(p, initial[n])]
    assert moved and all(not torch.equal(trainer.ema.shadow[n], initial[n]) for n in moved)
    name = moved[0]                                           # EMA lies between start and now
    gap_ema = (trainer.ema.shadow[name] - initial[name]).norm()
    gap_raw = (trainer.model.state_dict()[name] - initial[name]).norm()
    assert 0 < gap_ema < (1 - d ** 3) * gap_raw * 1.5
    events = EventAccumulator(str(tmp_path / "tensorboard"))
    events.Reload()
    assert {"loss", "flow", "future_tactile", "grad/backbone/future_tactile_to_flow"} <= \
        set(events.Tags()["scalars"])
    assert [e.step for e in events.Scalars("loss")] == [1, 2, 3]
    assert (tmp_path / "loss_curve.png").read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"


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
