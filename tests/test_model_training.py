"""Training objective: flow matching with shifted-Beta times, future tactile loss, recipe switches."""
from __future__ import annotations

import numpy as np
import pytest
import torch

from model_fixtures import contact_forces, observation, tiny_model
from star_msgs_py.taxels import default_layout
from star_policy.model.config import ConfigError, FlowConfig, ablation_names, load_config
from star_policy.model.errors import CheckpointMismatchError
from star_policy.model.flow import interpolate, sample_time
from star_policy.model.tactile import save_vtp_weights
from star_policy.model.tokenizer import BuiltinTokenizer
from star_policy.model.vtla import VTLAModel
from star_policy.training.grad_share import LossGradients


def test_shifted_beta_time_sampling():
    torch.manual_seed(0)
    tau = sample_time(200_000, FlowConfig())
    assert tau.min() >= 0.0 and tau.max() <= 0.999
    # tau = s (1 - x), x ~ Beta(1.5, 1): E[x] = 0.6, so E[tau] = 0.999 * 0.4
    assert abs(float(tau.mean()) - 0.999 * 0.4) < 0.005
    # density of tau is proportional to ((s - tau) / s) ** 0.5: more noisy (small tau) samples
    assert (tau < 0.5).float().mean() > 0.6


def test_interpolation_endpoints():
    a, eps = torch.randn(2, 50, 64), torch.randn(2, 50, 64)
    x, v = interpolate(a, eps, torch.tensor([0.0, 1.0]))
    assert torch.equal(x[0], eps[0]) and torch.equal(x[1], a[1])
    assert torch.equal(v, a - eps)


def _future_forces(batch: int, seed: int = 0) -> torch.Tensor:
    rng = np.random.default_rng(seed)
    return torch.from_numpy(np.stack([contact_forces(rng, batch, 0.3) for _ in range(50)], axis=2))


@pytest.mark.slow
def test_tiny_overfits_one_batch():
    """A fixed batch (observations, actions, noise, times, future touch) is memorised."""
    torch.manual_seed(0)
    model = VTLAModel(load_config("tiny")).train()
    obs = observation(model.cfg, batch=4, seed=1)
    seeded = lambda *shape, seed: torch.randn(*shape, generator=torch.Generator().manual_seed(seed))  # noqa: E731
    actions, noise = seeded(4, 50, 64, seed=2), seeded(4, 50, 64, seed=3)
    tau = torch.rand(4, generator=torch.Generator().manual_seed(4))
    now = torch.from_numpy(default_layout().forces_from_image(obs.tactile.numpy()))   # (4, 2, 268)
    future = now[:, :, None] * torch.linspace(1.0, 2.0, 50)[None, None, :, None]     # pressing on
    optimizer = torch.optim.AdamW(model.parameters(), lr=3e-3, weight_decay=0.0)
    history = []
    for _ in range(200):
        losses = model.compute_loss(obs, actions, future, noise=noise, tau=tau)
        optimizer.zero_grad()
        losses["loss"].backward()
        optimizer.step()
        history.append((losses["flow"].item(), losses["future_tactile"].item()))
    first, last = np.mean(history[:5], axis=0), np.mean(history[-10:], axis=0)
    assert last[0] < first[0] / 10, (first, last)
    assert last[1] < first[1] / 10, (first, last)


def test_future_tactile_targets_are_the_force_channel_patches():
    model = tiny_model()
    layout = default_layout()
    forces = contact_forces(np.random.default_rng(0), 2, 0.4)            # (2, 2, 268)
    targets = model.force_targets(torch.from_numpy(forces)[:, :, None])   # (2, 2, 1, 196, 256)
    channel = layout.tactile_image(forces)[..., 2] / model.cfg.tactile.force_scale_n
    patches = channel.reshape(2, 2, 14, 16, 14, 16).transpose(0, 1, 2, 4, 3, 5).reshape(2, 2, 196, 256)
    np.testing.assert_allclose(targets[:, :, 0].numpy(), patches, rtol=1e-6)


def test_future_tactile_loss_is_the_squared_error_summed_over_a_patch():
    """Paper's L_future: ||x_hat - x||^2 per patch (256 pixels), mean over taxel patches."""
    model = tiny_model()
    targets = model.force_targets
    target = torch.zeros(1, 2, 5, 196, 256)
    predicted = torch.full_like(target, 0.1)
    assert float(targets.loss(predicted, target)) == pytest.approx(256 * 0.01, rel=1e-5)
    predicted[..., ~targets.patch_has_taxel, :] = 7.0       # patches without taxels do not count
    assert float(targets.loss(predicted, target)) == pytest.approx(2.56, rel=1e-5)


def test_sftp_changes_the_backbone_update():
    """With contact, the SFTP term's gradient on the VLM backbone is a sizeable part of the
    update (as measured by LossGradients), and an AdamW step with it differs from one without."""
    obs = observation(load_config("tiny"), batch=2, fraction=0.3, seed=1)
    actions = torch.randn(2, 50, 64, generator=torch.Generator().manual_seed(2))
    fixed = dict(noise=torch.randn(2, 50, 64, generator=torch.Generator().manual_seed(3)),
                 tau=torch.tensor([0.3, 0.7]))
    future = _future_forces(2, seed=4)
    steps, grads = {}, {}
    for weight in (0.0, 1.0):
        model = tiny_model(recipe={"future_tactile_weight": weight}).train()
        backbone = [p for n, p in model.named_parameters() if n.startswith("decoder.vlm.")]
        before = [p.detach().clone() for p in backbone]
        measured = LossGradients(model, weight).backward(
            model.compute_loss(obs, actions, future, **fixed), measure=True)
        grads[weight] = (torch.cat([p.grad.flatten() for p in backbone]), measured)
        torch.optim.AdamW(model.parameters(), lr=1e-3).step()
        steps[weight] = torch.cat([(p.detach() - b).flatten() for p, b in zip(backbone, before)])
    flow_only, with_sftp = grads[0.0][0], grads[1.0][0]
    sftp = (with_sftp - flow_only).norm()
    measured = grads[1.0][1]
    assert measured["grad/backbone/flow"] == pytest.approx(float(flow_only.norm()), rel=1e-4)
    assert measured["grad/backbone/future_tactile"] == pytest.approx(float(sftp), rel=1e-3)
    assert measured["grad/backbone/future_tactile_to_flow"] > 0.05, measured
    assert grads[0.0][1]["grad/backbone/future_tactile"] == 0.0
    assert (steps[1.0] - steps[0.0]).norm() > 0.05 * steps[0.0].norm()


@pytest.mark.parametrize("variant, step", [("sparse", 10), ("dense", 1)])
def test_future_steps_follow_the_recipe(variant, step):
    model = tiny_model(recipe={"future_tactile": variant})
    obs = observation(model.cfg, batch=1)
    assert model.cfg.recipe.future_steps[0] == step
    zero = torch.zeros(1, 2, 50, 268)
    hot = zero.clone()
    hot[:, :, step - 1] = 5.0                     # force only at the first predicted step
    other = zero.clone()
    other[:, :, 6] = 5.0                          # force at step 7: predicted by neither
    fixed = dict(noise=torch.zeros(1, 50, 64), tau=torch.tensor([0.5]))
    with torch.no_grad():
        base = model.compute_loss(obs, torch.zeros(1, 50, 64), zero, **fixed)["future_tactile"]
        with_hot = model.compute_loss(obs, torch.zeros(1, 50, 64), hot, **fixed)["future_tactile"]
        with_other = model.compute_loss(obs, torch.zeros(1, 50, 64), other, **fixed)["future_tactile"]
    assert with_hot > base
    assert torch.equal(with_other, base)


def test_loss_needs_future_forces_and_finite_actions():
    model = tiny_model()
    obs = observation(model.cfg, batch=1)
    with pytest.raises(ValueError, match="future_tactile_forces"):
        model.compute_loss(obs, torch.zeros(1, 50, 64))
    with pytest.raises(ValueError, match="actions"):
        model.compute_loss(obs, torch.full((1, 50, 64), float("nan")), _future_forces(1))
    with pytest.raises(ValueError, match="actions must have shape"):
        model.compute_loss(obs, torch.zeros(1, 49, 64), _future_forces(1))


def test_every_ablation_builds_and_trains_one_step():
    names = ablation_names()
    assert set(names) == {"wo_star", "wo_vtp", "wo_sttr", "wo_gttr", "wo_sftp", "dftp",
                          "wo_tactile", "mask_tactile"}
    for name in names:
        cfg = load_config("tiny", ablation=name)
        model = VTLAModel(cfg)
        obs = observation(cfg, batch=1)
        losses = model.compute_loss(obs, torch.zeros(1, 50, 64), _future_forces(1))
        losses["loss"].backward()
        assert torch.isfinite(losses["loss"]), name
        assert ("future_tactile" in losses) == (cfg.recipe.future_tactile != "none"), name
    assert VTLAModel(load_config("tiny", ablation="wo_tactile")).tactile_encoder is None
    assert VTLAModel(load_config("tiny", ablation="wo_gttr")).tactile_encoder.global_tokens is None
    assert VTLAModel(load_config("tiny", ablation="wo_sftp")).future_tactile is None


def test_mask_tactile_at_inference_ignores_touch():
    model = tiny_model(recipe={"mask_tactile_at_inference": True})
    a = observation(model.cfg, batch=1, fraction=0.05, seed=0)
    b = observation(model.cfg, batch=1, fraction=0.05, seed=0)
    touch = observation(model.cfg, batch=1, fraction=0.6, seed=1)
    b.tactile, b.tactile_gate = touch.tactile, touch.tactile_gate
    assert not torch.equal(a.tactile, b.tactile)
    assert torch.allclose(model.sample_actions(a, seed=0), model.sample_actions(b, seed=0), atol=1e-6)
    plain = tiny_model()
    assert not torch.allclose(plain.sample_actions(a, seed=0), plain.sample_actions(b, seed=0))


def test_vtp_initialisation(tmp_path):
    source = tiny_model(seed=1)
    path = tmp_path / "vtp.safetensors"
    save_vtp_weights(source.tactile_encoder.vit, path)
    model = VTLAModel(load_config("tiny", overrides={
        "recipe": {"vtp_init": True}, "tactile": {"vtp_checkpoint": str(path)}}))
    before = model.tactile_encoder.global_tokens.detach().clone()
    model.initialize_for_training()
    for key, value in source.tactile_encoder.vtp_state_dict().items():
        assert torch.equal(model.tactile_encoder.vtp_state_dict()[key], value), key
    assert torch.equal(model.tactile_encoder.global_tokens, before)   # not part of VTP

    random_start = VTLAModel(load_config("tiny", ablation="wo_vtp", overrides={
        "tactile": {"vtp_checkpoint": str(path)}}))
    random_start.initialize_for_training()                             # w/o VTP: stays random
    assert not torch.equal(random_start.tactile_encoder.vit.patch_embed.weight,
                           source.tactile_encoder.vit.patch_embed.weight)

    with pytest.raises(ConfigError, match="vtp_checkpoint"):
        VTLAModel(load_config("tiny", overrides={"recipe": {"vtp_init": True}})).initialize_for_training()
    wider = VTLAModel(load_config("tiny", overrides={
        "recipe": {"vtp_init": True}, "tactile": {"vtp_checkpoint": str(path),
                                                  "encoder": {"width": 48, "mlp_dim": 96}}}))
    with pytest.raises(CheckpointMismatchError, match="vit.patch_embed.weight"):
        wider.initialize_for_training()


def test_from_scratch_the_state_bins_start_ordered_and_every_token_at_unit_size():
    bins = BuiltinTokenizer(256).state_bin_ids
    model = VTLAModel(load_config("tiny", ablation="wo_vtp"))
    model.initialize_for_training(bins)
    weight, width = model.embed_tokens.weight.detach(), model.embed_tokens.embedding_dim
    codes = torch.nn.functional.normalize(weight[list(bins)], dim=1)
    similarity = codes @ codes.T
    assert similarity.diagonal(1).mean() > 0.9            # neighbouring bins alike
    assert similarity.diagonal(64).abs().mean() < 0.1     # a quarter of the range apart: unalike
    scaled = weight * width ** 0.5                         # what the prompt feeds the backbone
    assert abs(float(scaled[list(bins)].pow(2).mean().sqrt()) - 1.0) < 1e-3
    assert abs(float(scaled[:bins.start].std()) - 1.0) < 0.15      # bytes: unit normal
    unordered = VTLAModel(load_config("tiny", ablation="wo_vtp"))
    unordered.initialize_for_training(None)               # a SentencePiece vocabulary: no bins
    codes = torch.nn.functional.normalize(unordered.embed_tokens.weight.detach()[list(bins)], dim=1)
    assert (codes @ codes.T).diagonal(1).mean().abs() < 0.1


def test_training_drops_the_tokens_nothing_attends_to_without_changing_the_flow_loss():
    """compute_loss runs the backbone on the prefix without inactive tactile patches and prompt
    padding (as sampling does); the flow loss equals the one over the whole prefix, and only the
    patch tokens the backbone holds predict future touch."""
    model = tiny_model().eval()
    obs = observation(model.cfg, batch=3, fraction=0.1, seed=5)
    actions = torch.randn(3, 50, 64, generator=torch.Generator().manual_seed(6))
    noise = torch.randn(3, 50, 64, generator=torch.Generator().manual_seed(7))
    tau = torch.tensor([0.2, 0.5, 0.9])
    future = _future_forces(3, seed=8)
    with torch.no_grad():
        compact = model.compute_loss(obs, actions, future, noise=noise, tau=tau)
        mask = model.action_mask
        noisy, target = interpolate(actions * mask, noise * mask, tau)
        prefix = model.embed_prefix(obs)
        assert int(prefix.valid.sum(dim=1).max()) < len(prefix)       # something is dropped
        _, velocity = model._joint(prefix, noisy, tau)
        whole = (velocity - target).pow(2)[..., mask].mean()
    assert float(compact["flow"]) == pytest.approx(float(whole), rel=1e-5)
    inactive = ~obs.tactile_gate                                    # touch at inactive patches
    hot = future.clone()                                            # does not enter the loss
    at_inactive = inactive[:, :, torch.from_numpy(default_layout().taxel_patch)]   # (B, 2, 268)
    hot[at_inactive[:, :, None].expand_as(hot)] = 9.0
    with torch.no_grad():
        changed = model.compute_loss(obs, actions, hot, noise=noise, tau=tau)
    assert torch.equal(changed["future_tactile"], compact["future_tactile"])
