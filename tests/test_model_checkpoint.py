"""Checkpoint directories: exact round trip, mismatches named, tokenizers, presets and config."""
from __future__ import annotations

import io

import numpy as np
import pytest
import torch
import yaml
from safetensors.torch import load_file, save_file

from model_fixtures import observation, raw_observation, tiny_model
from star_policy.model import presets
from star_policy.model.checkpoint import WEIGHTS, load_checkpoint, save_checkpoint, ship_checkpoint
from star_policy.model.config import ConfigError, load_config
from star_policy.model.errors import CheckpointMismatchError
from star_policy.model.normalization import NormStats, VectorStats
from star_policy.model.policy import VTLAPolicy
from star_policy.model.vtla import VTLAModel
from star_policy.model.tokenizer import (BuiltinTokenizer, PromptEncoder, SentencePieceTokenizer,
                                         discretize_state, make_tokenizer, prompt_text)


def _stats(seed: int = 0) -> NormStats:
    rng = np.random.default_rng(seed)
    data = np.zeros((500, 64))
    data[:, :34] = rng.normal(size=(500, 34)) * rng.uniform(0.1, 2.0, 34)
    return NormStats(VectorStats.from_data(data), VectorStats.from_data(data * 0.5))


def test_round_trip_is_exact(tmp_path):
    model = tiny_model()
    stats = _stats()
    save_checkpoint(tmp_path, model, stats, BuiltinTokenizer())
    assert sorted(p.name for p in tmp_path.iterdir()) == [
        "config.yaml", "model.safetensors", "norm_stats.json", "tokenizer.json"]
    ckpt = load_checkpoint(tmp_path, expected_config=model.cfg)
    assert ckpt.model.cfg == model.cfg
    saved, loaded = model.state_dict(), ckpt.model.state_dict()
    assert saved.keys() == loaded.keys()
    assert all(torch.equal(saved[k], loaded[k]) for k in saved)
    for field in ("mean", "std", "q01", "q99"):
        np.testing.assert_array_equal(getattr(ckpt.norm_stats.action, field),
                                      getattr(stats.action, field))
    obs = observation(model.cfg, batch=1)
    assert torch.equal(model.sample_actions(obs, seed=0), ckpt.model.sample_actions(obs, seed=0))
    raw = raw_observation(np.random.default_rng(0))
    a = VTLAPolicy(model, BuiltinTokenizer(), stats).infer(raw.images, raw.tactile_images,
                                                           raw.state, raw.instruction, seed=1)
    b = VTLAPolicy.from_checkpoint(tmp_path).infer(raw.images, raw.tactile_images, raw.state,
                                                   raw.instruction, seed=1)
    np.testing.assert_array_equal(a, b)


def test_a_checkpoint_run_with_tactile_masked_ignores_touch(tmp_path):
    """Tab. III "mask T": the same weights, every tactile token hidden when sampling."""
    model, stats = tiny_model(), _stats()
    save_checkpoint(tmp_path, model, stats, BuiltinTokenizer())
    raw = raw_observation(np.random.default_rng(0))
    other_touch = np.random.default_rng(1).integers(0, 256, raw.tactile_images.shape, np.uint8)

    def chunks(policy):
        return [policy.infer(raw.images, touch, raw.state, raw.instruction, seed=1)
                for touch in (raw.tactile_images, other_touch)]
    with_touch = chunks(VTLAPolicy.from_checkpoint(tmp_path))
    masked = chunks(VTLAPolicy.from_checkpoint(tmp_path, mask_tactile=True))
    assert not np.allclose(*with_touch)
    np.testing.assert_array_equal(*masked)
    save_checkpoint(tmp_path / "wo", VTLAModel(load_config("tiny", ablation="wo_tactile")), stats,
                    BuiltinTokenizer())
    with pytest.raises(ValueError, match="no tactile input"):
        VTLAPolicy.from_checkpoint(tmp_path / "wo", mask_tactile=True)


def test_a_shipped_checkpoint_holds_the_ema_weights_only(tmp_path):
    model, stats = tiny_model(), _stats()
    ema = {k: v + 0.5 if v.is_floating_point() else v for k, v in model.state_dict().items()}
    save_checkpoint(tmp_path / "run", model, stats, BuiltinTokenizer(), ema_state=ema)
    (tmp_path / "run" / "train_state.json").write_text('{"tasks": ["earbud_flipping"]}')
    save_file({"adam": torch.zeros(3)}, str(tmp_path / "run" / "train_state.safetensors"))
    shipped = ship_checkpoint(tmp_path / "run", tmp_path / "shipped", "# made by a test\n")
    assert sorted(p.name for p in shipped.iterdir()) == [
        "README.md", "config.yaml", "model.safetensors", "norm_stats.json", "tokenizer.json",
        "train_state.json"]
    loaded = load_checkpoint(shipped).model.state_dict()
    assert all(torch.equal(loaded[k], ema[k]) for k in ema)


def test_bf16_round_trip(tmp_path):
    model = tiny_model().to(torch.bfloat16)
    save_checkpoint(tmp_path, model, NormStats.identity(), BuiltinTokenizer())
    assert load_checkpoint(tmp_path).model.dtype == torch.bfloat16
    assert load_checkpoint(tmp_path, dtype=torch.float32).model.dtype == torch.float32


def test_mismatched_weights_name_the_keys(tmp_path):
    save_checkpoint(tmp_path, tiny_model(), NormStats.identity(), BuiltinTokenizer())
    config_file = tmp_path / "config.yaml"
    cfg = yaml.safe_load(config_file.read_text())
    cfg["backbone"]["mlp_dim"] = 96                      # the weights were trained with 64
    config_file.write_text(yaml.safe_dump(cfg))
    with pytest.raises(CheckpointMismatchError, match=r"decoder\.vlm\.0\.gate_up\.weight") as err:
        load_checkpoint(tmp_path)
    assert len(err.value.shapes) == 2 * 2 and not err.value.missing   # gate_up + down, 2 layers

    cfg["backbone"]["mlp_dim"] = 64
    config_file.write_text(yaml.safe_dump(cfg))
    state = load_file(str(tmp_path / WEIGHTS))
    del state["action_out.bias"]
    state["extra.weight"] = torch.zeros(1)
    save_file(state, str(tmp_path / WEIGHTS))
    with pytest.raises(CheckpointMismatchError) as err:
        load_checkpoint(tmp_path)
    assert err.value.missing == ["action_out.bias"] and err.value.unexpected == ["extra.weight"]


def test_expected_config_differences_are_listed(tmp_path):
    save_checkpoint(tmp_path, tiny_model(), NormStats.identity(), BuiltinTokenizer())
    wanted = load_config("tiny", ablation="dftp")
    with pytest.raises(CheckpointMismatchError, match="recipe.future_tactile"):
        load_checkpoint(tmp_path, expected_config=wanted)


def test_tokenizer_must_fit_the_embedding(tmp_path):
    model = tiny_model()
    with pytest.raises(CheckpointMismatchError, match="vocab_size"):
        save_checkpoint(tmp_path, model, NormStats.identity(), BuiltinTokenizer(num_bins=1000))


def test_builtin_tokenizer_and_the_prompt():
    tok = BuiltinTokenizer()
    text = prompt_text("Pick_up the cup\n", np.array([0, 17, 255, 128]))
    assert text == "Task: Pick up the cup, State: 0 17 255 128;\nAction: "
    ids = tok.encode(text)
    assert tok.decode(ids) == text
    assert len(ids) == len(text) - len(" 0 17 255 128") + 4        # one token per state bin
    for odd in ["héllo 256 007 1234 12a", " 0", "x 300 12"]:
        assert tok.decode(tok.encode(odd)) == odd
    state = np.zeros(64)
    state[:3] = [-1.0, 1.0, 0.999]
    bins = discretize_state(state)
    assert bins[0] == 0 and bins[1] == 255 and bins[2] == 255 and bins[3] == 128
    tokens, mask = PromptEncoder(tok, 128)("open the box", state)
    assert tokens.shape == mask.shape == (128,) and tokens[0] == tok.bos_id
    assert mask.sum() == 1 + len(tok.encode(prompt_text("open the box", bins)))
    assert not tokens[~mask].any()


def _train_sentencepiece(path) -> None:
    """A 300-piece SentencePiece model trained here, on prompts with random words (no download)."""
    import sentencepiece

    rng = np.random.default_rng(0)
    letters = np.array(list("abcdefghijklmnopqrstuvwxyz"))
    words = ["".join(rng.choice(letters, rng.integers(2, 9))) for _ in range(400)]
    lines = [prompt_text(" ".join(rng.choice(words, 6)), rng.integers(0, 256, 64)).strip()
             for _ in range(300)]
    model = io.BytesIO()
    sentencepiece.SentencePieceTrainer.train(
        sentence_iterator=iter(lines), model_writer=model, vocab_size=300, model_type="unigram",
        bos_id=1, eos_id=2, pad_id=0, unk_id=3, split_digits=True, minloglevel=2,
        normalization_rule_name="identity", remove_extra_whitespaces=False)   # keep "\n", like Gemma
    path.write_bytes(model.getvalue())


def test_sentencepiece_tokenizer_in_a_checkpoint(tmp_path):
    sp_file = tmp_path / "spm.model"
    _train_sentencepiece(sp_file)
    tok = make_tokenizer(sp_file)
    assert isinstance(tok, SentencePieceTokenizer) and isinstance(make_tokenizer(), BuiltinTokenizer)
    assert tok.vocab_size == 300 and tok.bos_id == 1
    text = prompt_text("flip the earbud", np.arange(64))
    assert tok.decode(tok.encode(text)) == text
    model = tiny_model(max_token_len=350)     # digits are single pieces here, as in Gemma's
    with pytest.raises(CheckpointMismatchError, match="vocab_size"):
        save_checkpoint(tmp_path / "small", tiny_model(vocab_size=200), NormStats.identity(), tok)
    save_checkpoint(tmp_path / "ckpt", model, NormStats.identity(), tok)
    assert (tmp_path / "ckpt" / "tokenizer.model").is_file()
    policy = VTLAPolicy.from_checkpoint(tmp_path / "ckpt")
    raw = raw_observation(np.random.default_rng(0), instruction="flip the earbud")
    actions = policy.infer(raw.images, raw.tactile_images, raw.state, raw.instruction, seed=0)
    assert actions.shape == (50, 64) and np.isfinite(actions).all()
    with pytest.raises(FileNotFoundError):
        SentencePieceTokenizer(tmp_path / "missing.model")


def test_presets_and_the_paper_preset_on_the_meta_device(capsys):
    paper = load_config("paper")
    assert paper.num_tokens == 1562
    assert (paper.vision.tokens_per_view, paper.tactile.patches_per_hand) == (256, 196)
    assert len(paper.vision.cameras) * 256 + 2 * 197 + 350 + 50 == paper.num_tokens
    counts = presets.parameter_counts("paper")
    assert 3.3e9 < counts["total"] < 3.6e9          # pi0.5 (~3.3 B) + tactile ViT-B + heads
    assert 0.39e9 < counts["image_encoder"] < 0.42e9  # SigLIP So400m/14
    assert presets.main(["paper"]) == 0
    assert "paper: 3," in capsys.readouterr().out
    assert load_config("cpu").backbone.depth == load_config("cpu").expert.depth


def test_the_sim_preset_sees_64_px_views_through_a_conv_stem():
    """The `sim` preset: 64 px views -> 4 x 4 tokens each through stride-2 convolutions (not one
    16 x 16 patch convolution), every STAR part kept; it samples a chunk from raw inputs."""
    from star_policy.model.vit import ViTEncoder

    cfg = load_config("sim", overrides={"recipe": {"vtp_init": False}})
    assert (cfg.vision.image_size, cfg.vision.tokens_per_view, cfg.vision.encoder.stem) == (64, 16, "conv")
    assert cfg.recipe.sparse_tactile and cfg.recipe.global_tactile and cfg.recipe.future_tactile == "sparse"
    stem = ViTEncoder(cfg.vision.encoder).patch_embed
    strides = [m.stride for m in stem if isinstance(m, torch.nn.Conv2d)]
    assert strides == [(2, 2)] * 4
    assert ViTEncoder(cfg.vision.encoder).patchify(torch.zeros(2, 3, 64, 64)).shape == (2, 16, 96)
    policy = VTLAPolicy(VTLAModel(cfg).eval(), BuiltinTokenizer(), _stats())
    raw = raw_observation(np.random.default_rng(0))
    chunk = policy.infer(raw.images, raw.tactile_images, raw.state, raw.instruction, seed=0)
    assert chunk.shape == (50, 64) and np.isfinite(chunk).all()
    with pytest.raises(ConfigError, match="power-of-two"):
        load_config("sim", overrides={"vision": {"encoder": {"patch_size": 12}}, "recipe": {"vtp_init": False}})


def test_bad_configs_are_refused():
    with pytest.raises(ConfigError, match="unknown config keys"):
        load_config("tiny", overrides={"backbone": {"widht": 3}})
    with pytest.raises(ConfigError, match="num_heads"):
        load_config("tiny", overrides={"expert": {"num_heads": 4}})
    with pytest.raises(ConfigError, match="future_tactile"):
        load_config("tiny", overrides={"recipe": {"future_tactile": "often"}})
    with pytest.raises(ConfigError, match="use_tactile"):
        load_config("tiny", overrides={"recipe": {"use_tactile": False}})
    with pytest.raises(ConfigError, match="unknown ablation"):
        load_config("tiny", ablation="wo_everything")
    with pytest.raises(ConfigError, match="unknown model preset"):
        load_config("huge")
