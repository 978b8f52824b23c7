"""Model configuration: sizes, flow, tactile recipe and ablation switches, loaded from config/model/*.yaml.

A preset YAML (``tiny``, ``cpu``, ``paper``) gives every field; ``ablations.yaml`` holds named
overlays for the rows of the paper's Tab. II and III. Unknown keys are errors, so a typo in a
YAML file never silently falls back to a default.
"""
from __future__ import annotations

import dataclasses
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import yaml

from star_msgs_py.contract import ACTION_HORIZON, CAMERAS, STATE_DIM
from star_msgs_py.paths import config_path


class ConfigError(ValueError):
    """A model configuration is malformed or internally inconsistent."""


@dataclass(frozen=True)
class ViTConfig:
    """A ViT encoder: patch size, width, depth, MLP width and heads.

    ``stem``: how pixels become patch tokens: "patch" (one strided convolution, SigLIP / MAE) or
    "conv" (a stack of stride-2 3x3 convolutions down to the same grid, Xiao et al. 2021: learns
    from far fewer images, what a policy trained from scratch on a few dozen demonstrations needs).
    """

    patch_size: int
    width: int
    depth: int
    mlp_dim: int
    num_heads: int
    stem: str = "patch"


@dataclass(frozen=True)
class VisionConfig:
    """SigLIP-style image encoder over ``image_size`` square views, one per camera."""

    encoder: ViTConfig
    image_size: int = 224
    cameras: tuple[str, ...] = tuple(CAMERAS)

    @property
    def tokens_per_view(self) -> int:
        return (self.image_size // self.encoder.patch_size) ** 2


@dataclass(frozen=True)
class TactileConfig:
    """Tactile ViT over the 224x224x3 tactile image (16x16 patches -> 196 tokens) and its projector."""

    encoder: ViTConfig
    image_size: int = 224
    projector_hidden: int = 0        # hidden width of the MLP projector; 0 = backbone width
    force_scale_n: float = 25.0      # channel 2 (newtons) is divided by this (sensor saturation)
    vtp_checkpoint: str | None = None  # safetensors file of a VTP-pretrained tactile encoder

    @property
    def patches_per_hand(self) -> int:
        return (self.image_size // self.encoder.patch_size) ** 2


@dataclass(frozen=True)
class GemmaConfig:
    """One Gemma-style decoder stream (the VLM backbone or the action expert)."""

    width: int
    depth: int
    mlp_dim: int
    num_heads: int
    num_kv_heads: int
    head_dim: int


@dataclass(frozen=True)
class FlowConfig:
    """Flow matching: shifted-Beta time sampling and Euler integration (see ``flow.py``)."""

    beta_alpha: float = 1.5
    beta_beta: float = 1.0
    time_scale: float = 0.999
    num_steps: int = 10


@dataclass(frozen=True)
class RecipeConfig:
    """STAR training recipe switches; every ablation of the paper's Tab. II/III is one of these.

    * ``use_tactile`` false: no tactile tokens at all (Tab. III "w/o T").
    * ``vtp_init`` false: the tactile encoder starts random (Tab. II "w/o VTP").
    * ``sparse_tactile`` false: inactive patch tokens stay attendable (Tab. II "w/o STTR").
    * ``global_tactile`` false: no per-hand global tactile token (Tab. II "w/o GTTR").
    * ``future_tactile``: "sparse" (T_S = 10..50), "dense" (T_D = 1..5, "w/ DFTP") or "none"
      ("w/o SFTP").
    * ``mask_tactile_at_inference``: every tactile token is masked when sampling (Tab. III "mask T").
    * ``isolate_tactile``: tactile patch tokens, like the global token, attend only to their own
      hand's tactile tokens (see attention_mask); off = the default mask (docs/model.md).
    """

    use_tactile: bool = True
    vtp_init: bool = True
    sparse_tactile: bool = True
    global_tactile: bool = True
    future_tactile: str = "sparse"
    future_tactile_weight: float = 1.0
    sparse_future_steps: tuple[int, ...] = (10, 20, 30, 40, 50)
    dense_future_steps: tuple[int, ...] = (1, 2, 3, 4, 5)
    mask_tactile_at_inference: bool = False
    isolate_tactile: bool = False

    @property
    def future_steps(self) -> tuple[int, ...]:
        """Future steps (1-based, 1 = the next control step) the tactile heads predict."""
        return {"sparse": self.sparse_future_steps, "dense": self.dense_future_steps,
                "none": ()}[self.future_tactile]


@dataclass(frozen=True)
class ModelConfig:
    """The whole VTLA model: encoders, the two decoder streams, prompt, flow and recipe."""

    name: str
    vision: VisionConfig
    tactile: TactileConfig
    backbone: GemmaConfig
    expert: GemmaConfig
    vocab_size: int
    max_token_len: int
    state_bins: int = 256
    action_dim: int = STATE_DIM
    action_horizon: int = ACTION_HORIZON
    flow: FlowConfig = field(default_factory=FlowConfig)
    recipe: RecipeConfig = field(default_factory=RecipeConfig)
    # RoPE positions: "sequence" numbers every token in order; "openpi" (pi0.5's convention,
    # what weights ported from it expect) skips prompt padding and missing views, so the actions
    # follow the last real prompt token (tactile tokens always take positions: the gate moves none).
    token_positions: str = "sequence"

    @property
    def num_prefix_tokens(self) -> int:
        """Prefix length before any masking: image, tactile (patches + globals) and language tokens."""
        tactile = 0
        if self.recipe.use_tactile:
            tactile = 2 * (self.tactile.patches_per_hand + int(self.recipe.global_tactile))
        return len(self.vision.cameras) * self.vision.tokens_per_view + tactile + self.max_token_len

    @property
    def num_tokens(self) -> int:
        return self.num_prefix_tokens + self.action_horizon

    def validate(self) -> "ModelConfig":
        """Raise :class:`ConfigError` naming the inconsistent fields; return self."""
        problems = []
        b, e = self.backbone, self.expert
        for attr in ("depth", "num_heads", "num_kv_heads", "head_dim"):
            if getattr(b, attr) != getattr(e, attr):
                problems.append(f"backbone.{attr}={getattr(b, attr)} != expert.{attr}="
                                f"{getattr(e, attr)} (the streams share attention per layer)")
        if b.num_heads % b.num_kv_heads:
            problems.append("backbone.num_heads must be a multiple of num_kv_heads")
        if b.head_dim % 2:
            problems.append("head_dim must be even (RoPE)")
        for name, vit, size in (("vision", self.vision.encoder, self.vision.image_size),
                                ("tactile", self.tactile.encoder, self.tactile.image_size)):
            if size % vit.patch_size:
                problems.append(f"{name}.image_size {size} is not a multiple of patch_size "
                                f"{vit.patch_size}")
            if vit.width % vit.num_heads:
                problems.append(f"{name}.encoder.width must be a multiple of num_heads")
            if vit.stem not in VIT_STEMS:
                problems.append(f"{name}.encoder.stem must be one of {list(VIT_STEMS)}, got "
                                f"{vit.stem!r}")
            elif vit.stem == "conv" and vit.patch_size & (vit.patch_size - 1):
                problems.append(f"{name}.encoder.stem conv needs a power-of-two patch_size, got "
                                f"{vit.patch_size}")
        if self.tactile.encoder.width % 4:
            problems.append("tactile.encoder.width must be a multiple of 4 (2D sin-cos embedding)")
        unknown = [c for c in self.vision.cameras if c not in CAMERAS]
        if unknown:
            problems.append(f"vision.cameras {unknown} are not contract cameras {list(CAMERAS)}")
        r = self.recipe
        if r.future_tactile not in ("sparse", "dense", "none"):
            problems.append(f"recipe.future_tactile must be sparse, dense or none, got "
                            f"{r.future_tactile!r}")
        elif any(not 1 <= t <= self.action_horizon for t in r.future_steps):
            problems.append(f"recipe future steps {r.future_steps} must lie in 1..{self.action_horizon}")
        if not r.use_tactile and (r.future_tactile != "none" or r.mask_tactile_at_inference):
            problems.append("recipe.use_tactile is false: set future_tactile: none and "
                            "mask_tactile_at_inference: false")
        if self.action_dim != STATE_DIM:
            problems.append(f"action_dim must be the contract's {STATE_DIM}")
        if self.token_positions not in TOKEN_POSITIONS:
            problems.append(f"token_positions must be one of {list(TOKEN_POSITIONS)}, got "
                            f"{self.token_positions!r}")
        if self.state_bins < 2:
            problems.append("state_bins must be >= 2")
        if problems:
            raise ConfigError(f"model config {self.name!r}: " + "; ".join(problems))
        return self

    # -- serialization ------------------------------------------------------------------------
    def to_dict(self) -> dict[str, Any]:
        return _to_plain(dataclasses.asdict(self))

    @classmethod
    def from_dict(cls, data: dict[str, Any]) -> "ModelConfig":
        return _build(cls, data, "").validate()


def _to_plain(value: Any) -> Any:
    if isinstance(value, dict):
        return {k: _to_plain(v) for k, v in value.items()}
    if isinstance(value, (list, tuple)):
        return [_to_plain(v) for v in value]
    return value


def _build(cls: type, data: Any, where: str) -> Any:
    """Construct dataclass ``cls`` from a plain dict, rejecting unknown and missing keys."""
    if not isinstance(data, dict):
        raise ConfigError(f"{where or 'config'}: expected a mapping, got {type(data).__name__}")
    fields = {f.name: f for f in dataclasses.fields(cls)}
    unknown = sorted(set(data) - set(fields))
    if unknown:
        raise ConfigError(f"unknown config keys: {[f'{where}{k}' for k in unknown]}")
    kwargs = {}
    for name, f in fields.items():
        if name not in data:
            if f.default is dataclasses.MISSING and f.default_factory is dataclasses.MISSING:
                raise ConfigError(f"missing config key: {where}{name}")
            continue
        value = data[name]
        sub = _NESTED.get((cls, name))
        if sub is not None:
            value = _build(sub, value, f"{where}{name}.")
        elif isinstance(value, list):
            value = tuple(value)
        kwargs[name] = value
    try:
        return cls(**kwargs)
    except TypeError as exc:
        raise ConfigError(f"{where or 'config'}: {exc}") from exc


_NESTED = {
    (VisionConfig, "encoder"): ViTConfig,
    (TactileConfig, "encoder"): ViTConfig,
    (ModelConfig, "vision"): VisionConfig,
    (ModelConfig, "tactile"): TactileConfig,
    (ModelConfig, "backbone"): GemmaConfig,
    (ModelConfig, "expert"): GemmaConfig,
    (ModelConfig, "flow"): FlowConfig,
    (ModelConfig, "recipe"): RecipeConfig,
}

PRESETS = ("tiny", "sim", "cpu", "paper")
VIT_STEMS = ("patch", "conv")
TOKEN_POSITIONS = ("sequence", "openpi")
DEFAULT_PRESET = "cpu"


def merge(base: dict[str, Any], overlay: dict[str, Any]) -> dict[str, Any]:
    """Recursive dict merge: ``overlay`` wins; nested mappings merge key by key."""
    out = dict(base)
    for key, value in overlay.items():
        if isinstance(value, dict) and isinstance(out.get(key), dict):
            out[key] = merge(out[key], value)
        else:
            out[key] = value
    return out


def ablation_names() -> list[str]:
    """Names of the ablation overlays in config/model/ablations.yaml."""
    return sorted(read_yaml(config_path("model", "ablations.yaml")))


def load_config(preset: str | Path = DEFAULT_PRESET, *, ablation: str | None = None,
                overrides: dict[str, Any] | None = None) -> ModelConfig:
    """Load a preset by name (config/model/<name>.yaml) or path, apply an ablation and overrides."""
    path = Path(preset)
    if path.suffix not in (".yaml", ".yml"):
        if str(preset) not in PRESETS:
            raise ConfigError(f"unknown model preset {preset!r}; presets: {list(PRESETS)}")
        path = config_path("model", f"{preset}.yaml")
    data = read_yaml(path)
    if ablation is not None:
        table = read_yaml(config_path("model", "ablations.yaml"))
        if ablation not in table:
            raise ConfigError(f"unknown ablation {ablation!r}; ablations: {sorted(table)}")
        data = merge(data, table[ablation])
        data["name"] = f"{data.get('name', path.stem)}+{ablation}"
    if overrides:
        data = merge(data, overrides)
    return ModelConfig.from_dict(data)


def read_yaml(path: Path) -> dict[str, Any]:
    with open(path, encoding="utf-8") as handle:
        data = yaml.safe_load(handle)
    if not isinstance(data, dict):
        raise ConfigError(f"{path}: expected a mapping at the top level")
    return data


def config_diff(a: ModelConfig | dict, b: ModelConfig | dict) -> list[str]:
    """Dotted keys whose values differ between two configs (the ``name`` field is ignored)."""
    da = a.to_dict() if isinstance(a, ModelConfig) else a
    db = b.to_dict() if isinstance(b, ModelConfig) else b
    out: list[str] = []

    def walk(x: Any, y: Any, prefix: str) -> None:
        if isinstance(x, dict) and isinstance(y, dict):
            for key in sorted(set(x) | set(y)):
                if prefix == "" and key == "name":
                    continue
                walk(x.get(key), y.get(key), f"{prefix}{key}.")
        elif _to_plain(x) != _to_plain(y):
            out.append(f"{prefix[:-1]} ({x!r} != {y!r})")

    walk(da, db, "")
    return out
