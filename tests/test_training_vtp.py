"""VTP pretraining stage: pairs with touch only, a resumable run, and the encoder file the
policy's tactile.vtp_checkpoint loads (star-train --stage vtp)."""
import dataclasses

import h5py
import numpy as np
import pytest
import torch
import yaml

from policy_fixtures import synthetic_dataset
from star_policy.model.config import load_config
from star_policy.model.preprocessing import resize_with_pad
from star_policy.model.vtla import VTLAModel
from star_policy.training import cli
from star_policy.training.config import load_train_config
from star_policy.training.vtp_data import VTPPairDataset
from star_policy.training.vtp_trainer import ENCODER_FILE, VTPTrainer
from star_teleop.dataset import layout
from star_teleop.dataset.reader import episode_paths

QUIET = dict(log=lambda _: None)


@pytest.fixture(scope="module")
def dataset_dir(tmp_path_factory):
    """Two synthetic episodes; the left hand feels nothing in the first 10 frames of episode 0."""
    root = tmp_path_factory.mktemp("vtp_data")
    dataset = synthetic_dataset(root, episodes=2, seconds=1.0)
    with h5py.File(episode_paths(dataset)[0], "r+") as h5:
        forces = h5[layout.tactile_force_key("left")]
        forces[:10] = 0.0
    return dataset


def recipe(**run):
    base = load_train_config("vtp_tiny")
    return dataclasses.replace(base, data=dataclasses.replace(base.data, batch_size=4),
                               run=dataclasses.replace(base.run, **{"log_every": 1, **run}))


def test_pairs_are_the_frames_with_touch_of_each_hand(dataset_dir):
    data = VTPPairDataset(dataset_dir)
    pairs = {tuple(p) for p in data.pairs.tolist()}
    assert data.frames == len(pairs) + 10          # every hand-frame but the 10 without touch
    assert not any((0, t, 0) in pairs for t in range(10)) and (0, 10, 0) in pairs
    assert (0, 3, 1) in pairs                       # the right hand still touches there
    index = data.pairs.tolist().index([0, 3, 1])
    wrist, tactile = data[index]
    with h5py.File(episode_paths(dataset_dir)[0]) as h5:
        image = h5[layout.image_key("right_wrist_camera")][3]
        assert torch.equal(wrist, resize_with_pad(image, 224))
        assert np.array_equal(tactile.numpy(), h5[layout.tactile_image_key("right")][3])


def test_vtp_run_resumes_exactly_and_its_encoder_initialises_the_policy(dataset_dir, tmp_path):
    straight = VTPTrainer(recipe(steps=4), dataset_dir, tmp_path / "a", **QUIET)
    result = straight.run()
    losses = [r["loss"] for r in result.history]
    assert len(losses) == 4 and np.isfinite(losses).all()
    assert {"image", "tactile", "lr", "grad_norm"} <= set(result.history[0])
    first = VTPTrainer(recipe(steps=4), dataset_dir, tmp_path / "b", **QUIET)
    first.run(steps=2)
    resumed = VTPTrainer(recipe(steps=4), dataset_dir, tmp_path / "b", resume=True, **QUIET)
    assert resumed.start_step == 2
    assert [r["loss"] for r in resumed.run().history] == losses[2:]
    for name, value in straight.model.state_dict().items():
        assert torch.equal(value, resumed.model.state_dict()[name]), name

    encoder = tmp_path / "a" / ENCODER_FILE
    policy = VTLAModel(load_config("tiny", overrides={
        "recipe": {"vtp_init": True}, "tactile": {"vtp_checkpoint": str(encoder)}}))
    policy.initialize_for_training()
    pretrained = straight.model.encoders["tactile"].state_dict()
    for name, value in policy.tactile_encoder.vit.state_dict().items():
        assert torch.equal(value, pretrained[name]), name
    assert (tmp_path / "a" / "loss_curve.png").is_file()


def test_cli_stage_vtp_then_a_policy_from_its_encoder(dataset_dir, tmp_path, capsys):
    vtp = tmp_path / "vtp"
    assert cli.main(["--stage", "vtp", "--dataset", str(dataset_dir), "--output", str(vtp),
                     "--config", "vtp_tiny", "--steps", "2", "--no-progress"]) == 0
    assert "done at step 2" in capsys.readouterr().out
    missing = tmp_path / "none.safetensors"
    assert cli.main(["--dataset", str(dataset_dir), "--output", str(tmp_path / "p0"),
                     "--config", str(_tiny_star_recipe(tmp_path)), "--steps", "1",
                     "--vtp-checkpoint", str(missing), "--no-progress"]) == 2
    assert "star-train --stage vtp" in capsys.readouterr().err
    assert cli.main(["--dataset", str(dataset_dir), "--output", str(tmp_path / "policy"),
                     "--config", str(_tiny_star_recipe(tmp_path)), "--steps", "1",
                     "--vtp-checkpoint", str(vtp / ENCODER_FILE), "--no-progress"]) == 0


def _tiny_star_recipe(tmp_path):
    """The tiny recipe with the preset's VTP initialisation switched on."""
    path = tmp_path / "tiny_star.yaml"
    data = load_train_config("tiny").to_dict()
    data["model"]["overrides"]["recipe"] = {"vtp_init": True}
    data["name"] = "tiny_star"
    path.write_text(yaml.safe_dump(data))
    return path
