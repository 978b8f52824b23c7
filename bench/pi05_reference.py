"""star-convert-pi05 against openpi's own PyTorch pi0.5 (``PI0Pytorch``), at reduced size.

openpi's model needs transformers 4.53.2 with openpi's ``transformers_replace`` files copied
over it (adaRMS Gemma, PaliGemma without the image-feature scaling), which is not a dependency
of this project; so this is a bench, run by hand::

    pip install --target /tmp/tfref transformers==4.53.2
    cp -r <openpi>/src/openpi/models_pytorch/transformers_replace/* /tmp/tfref/transformers/
    PYTHONPATH=/tmp/tfref:<openpi>/src python bench/pi05_reference.py

It builds a randomly initialised ``PI0Pytorch`` (pi05) with the paper preset's structure shrunk
in width and depth (its adaRMS ``dense`` layers randomised: openpi zero-initialises them),
saves its state dict with ``safetensors.torch.save_model`` as openpi's conversion script does,
converts it, and samples 10-step action chunks from both models from the same noise, prompt
and images (one sample with a padded prompt and a missing view). Only openpi's JAX-side
``openpi.models.gemma.get_config`` (sizes) and its image preprocessing are stood in for.
"""
from __future__ import annotations

import dataclasses
import sys
import tempfile
import types
from pathlib import Path

import torch
from safetensors.torch import save_model
from transformers import PaliGemmaConfig
import transformers.models.auto as auto

from star_policy.convert_pi05 import convert_pi05
from star_policy.model.checkpoint import load_checkpoint
from star_policy.model.config import load_config
from star_policy.model.vtla import Observation

VOCAB = 257152


@dataclasses.dataclass
class GemmaSizes:
    """openpi.models.gemma.Config's fields that PaliGemmaWithExpertModel reads."""

    width: int
    depth: int
    mlp_dim: int
    num_heads: int
    num_kv_heads: int
    head_dim: int


SIZES = {"vlm": GemmaSizes(64, 3, 128, 4, 1, 16), "expert": GemmaSizes(32, 3, 64, 4, 1, 16)}
VISION = dict(hidden_size=48, num_hidden_layers=2, num_attention_heads=4, image_size=56, patch_size=14,
              vision_use_head=False)   # as PaliGemmaConfig's default vision config


def stand_ins() -> None:
    """openpi's JAX gemma sizes and its image preprocessing, the only non-PyTorch imports."""
    gemma = types.ModuleType("openpi.models.gemma")
    gemma.get_config = lambda variant: SIZES[variant]
    import openpi.models
    import openpi.models_pytorch
    sys.modules["openpi.models.gemma"] = openpi.models.gemma = gemma
    pre = types.ModuleType("openpi.models_pytorch.preprocessing_pytorch")
    sys.modules[pre.__name__] = openpi.models_pytorch.preprocessing_pytorch = pre
    class SmallVision(dict):
        def __getitem__(self, key):
            if key == "paligemma":
                return lambda: PaliGemmaConfig(vision_config=dict(VISION))
            return auto.CONFIG_MAPPING[key]

    import openpi.models_pytorch.gemma_pytorch as gemma_pytorch
    gemma_pytorch.CONFIG_MAPPING = SmallVision()


def openpi_model(seed: int):
    from openpi.models_pytorch.pi0_pytorch import PI0Pytorch
    config = types.SimpleNamespace(pi05=True, paligemma_variant="vlm", action_expert_variant="expert",
                                   dtype="float32", action_dim=32, action_horizon=50,
                                   pytorch_compile_mode=None)
    torch.manual_seed(seed)
    model = PI0Pytorch(config)
    vlm = SIZES["vlm"].width
    # openpi fixes projection_dim to Gemma-2B's 2048; at reduced width the projector is vlm wide.
    model.paligemma_with_expert.paligemma.model.multi_modal_projector.linear = \
        torch.nn.Linear(VISION["hidden_size"], vlm)
    with torch.no_grad():
        for name, p in model.named_parameters():
            if ".dense." in name or ("language_model" in name and "norm" in name):
                p.normal_(0.0, 0.1)
    return model.eval()


def star_config():
    v, e = SIZES["vlm"], SIZES["expert"]
    return load_config("paper", overrides={
        "vision": {"image_size": VISION["image_size"], "encoder": {
            "patch_size": 14, "width": VISION["hidden_size"], "depth": VISION["num_hidden_layers"],
            "mlp_dim": 4304, "num_heads": VISION["num_attention_heads"]}},
        "backbone": dataclasses.asdict(v), "expert": dataclasses.asdict(e), "vocab_size": VOCAB,
        "max_token_len": 16,
        "recipe": {"use_tactile": False, "future_tactile": "none", "vtp_init": False}})


def observation(cfg, seed: int = 1) -> Observation:
    g = torch.Generator().manual_seed(seed)
    n, size = cfg.max_token_len, cfg.vision.image_size
    return Observation(images=torch.rand(2, 3, 3, size, size, generator=g) * 2 - 1,
                       image_mask=torch.tensor([[True, True, True], [True, False, True]]),
                       tokens=torch.randint(3, 5000, (2, n), generator=g),
                       token_mask=torch.arange(n)[None] < torch.tensor([[n], [6]]))


def main() -> int:
    stand_ins()
    reference = openpi_model(seed=0)
    cfg = star_config()
    obs = observation(cfg)
    noise = torch.randn(2, 50, 64, generator=torch.Generator().manual_seed(2))
    noise[..., 32:] = 0.0
    reference._preprocess_observation = lambda o, train: (
        list(obs.images.unbind(1)), list(obs.image_mask.unbind(1)), obs.tokens, obs.token_mask, None)
    with tempfile.TemporaryDirectory() as tmp:
        save_model(reference, f"{tmp}/model.safetensors")
        result = convert_pi05(f"{tmp}/model.safetensors", Path(tmp) / "ckpt", cfg)
        ours = load_checkpoint(Path(tmp) / "ckpt").model
    with torch.no_grad():
        expected = reference.sample_actions(torch.device("cpu"), types.SimpleNamespace(state=torch.zeros(2, 32)),
                                            noise=noise[..., :32].clone(), num_steps=10)
        got = ours.sample_actions(obs, noise=noise)
    diff = (got[..., :32] - expected).abs()
    print(f"mapped {len(result.mapped)} tensors, initialised {len(result.initialised)}; "
          f"openpi chunk max |a| {expected.abs().max():.3f}; max |difference| per sample "
          f"{diff.amax(dim=(1, 2)).tolist()} (sample 1: padded prompt, missing view); padded dims "
          f"max |a| {got[..., 32:].abs().max():.1e}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
