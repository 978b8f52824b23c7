"""Visual-tactile joint pretraining: masking, normalized targets, learning, export to the policy."""
from __future__ import annotations

import numpy as np
import pytest
import torch

from model_fixtures import contact_forces
from star_msgs_py.errors import NonFiniteError, ShapeError
from star_msgs_py.taxels import default_layout
from star_policy.model.config import load_config
from star_policy.model.vtla import VTLAModel
from star_policy.model.vtp import VTPModel, load_vtp_config, normalized_patches


def _pairs(batch: int, seed: int = 0) -> tuple[torch.Tensor, torch.Tensor]:
    """Wrist images that show where each hand is pressed (so the modalities share information)."""
    rng = np.random.default_rng(seed)
    forces = contact_forces(rng, batch, 0.25)[:, 0]                       # (B, 268)
    tactile = default_layout().tactile_image(forces)                       # (B, 224, 224, 3)
    wrist = np.repeat(tactile[..., 2:3] / 5.0, 3, axis=-1) * 2.0 - 1.0      # force as brightness
    return torch.from_numpy(wrist.transpose(0, 3, 1, 2)).float(), torch.from_numpy(tactile)


def test_masking_hides_three_quarters_independently():
    model = VTPModel(load_vtp_config("tiny"))
    g = torch.Generator().manual_seed(0)
    keep_a, restore_a = model.random_masking(4, g)
    keep_b, _ = model.random_masking(4, g)
    assert keep_a.shape == (4, 49)                           # 25 % of 196 patches visible
    assert not torch.equal(keep_a, keep_b)
    for row in keep_a:
        assert len(set(row.tolist())) == 49
    shuffle = torch.argsort(restore_a, dim=1)               # restore is the inverse shuffle
    assert torch.equal(shuffle[:, :49], keep_a)
    assert torch.equal(shuffle.sort(dim=1).values, torch.arange(196).expand(4, -1))


def test_targets_are_per_patch_normalized():
    model = VTPModel(load_vtp_config("tiny"))
    pixels = torch.randn(1, 3, 224, 224)
    patches = model.patches(pixels)
    assert patches.shape == (1, 196, 768)
    np.testing.assert_array_equal(patches[0, 15].numpy(),
                                  pixels[0, :, 16:32, 16:32].permute(1, 2, 0).reshape(-1).numpy())
    target = normalized_patches(patches)
    assert torch.allclose(target.mean(-1), torch.zeros(1, 196), atol=1e-5)
    assert torch.allclose(target.std(-1, unbiased=False), torch.ones(1, 196), atol=1e-3)
    assert torch.equal(normalized_patches(torch.zeros(1, 2, 768)), torch.zeros(1, 2, 768))


@pytest.mark.slow
def test_vtp_learns_and_its_tactile_encoder_loads_into_the_policy(tmp_path):
    torch.manual_seed(0)
    model = VTPModel(load_vtp_config("tiny"))
    wrist, tactile = _pairs(4)
    optimizer = torch.optim.AdamW(model.parameters(), lr=2e-3, weight_decay=0.0)
    history = []
    for step in range(40):
        losses = model.compute_loss(wrist, tactile, generator=torch.Generator().manual_seed(step % 4))
        optimizer.zero_grad()
        losses["loss"].backward()
        optimizer.step()
        history.append((losses["image"].item(), losses["tactile"].item()))
    first, last = np.mean(history[:4], axis=0), np.mean(history[-4:], axis=0)
    assert (last < 0.75 * first).all(), (first, last)

    path = tmp_path / "vtp_tactile.safetensors"
    model.save_tactile_encoder(path)
    policy = VTLAModel(load_config("tiny", overrides={
        "recipe": {"vtp_init": True}, "tactile": {"vtp_checkpoint": str(path)}}))
    policy.initialize_for_training()
    for key, value in policy.tactile_encoder.vit.state_dict().items():
        assert torch.equal(value, model.encoders["tactile"].state_dict()[key]), key


def test_vtp_refuses_bad_inputs():
    model = VTPModel(load_vtp_config("tiny"))
    wrist, tactile = _pairs(1)
    with pytest.raises(ShapeError, match="wrist_images"):
        model.compute_loss(wrist[:, :, :100], tactile)
    with pytest.raises(ShapeError, match="tactile_images"):
        model.compute_loss(wrist, tactile.permute(0, 3, 1, 2))
    bad = tactile.clone()
    bad[0, 0, 0, 2] = float("nan")
    with pytest.raises(NonFiniteError, match="tactile_images"):
        model.compute_loss(wrist, bad)
