"""The VTLA model: prefix (images, tactile, prompt) + action suffix, flow matching, cached sampling.

``compute_loss`` runs prefix and suffix jointly (flow loss + future tactile loss);
``sample_actions`` encodes the prefix once, keeps its keys/values, and integrates the flow over
the action suffix with forward Euler, reusing that cache at every step.
"""
from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass, fields

import torch
from torch import nn

from star_msgs_py.errors import NonFiniteError, ShapeError
from star_msgs_py.taxels import TaxelLayout, default_layout
from star_msgs_py.vectors import ACTIVE_MASK

from .attention_mask import Tokens, TokenKind, build_mask
from .config import ConfigError, ModelConfig
from .flow import interpolate, sample_time, time_embedding
from .gemma import AttentionMask, KVCache, MixtureDecoder
from .heads import FutureTactileHeads, ForcePatchTargets
from .rtc import RTCGuide, guided_euler
from .tactile import NUM_HANDS, TactileEncoder, load_vtp_weights
from .vision import ImageEncoder


@dataclass
class Observation:
    """Model inputs for a batch of B samples (torch tensors on the model's device).

    images: (B, V, 3, S, S) float in [-1, 1], views in ``config.vision.cameras`` order;
    image_mask: (B, V) bool, False for a missing view; tactile: (B, 2, 224, 224, 3) float32
    tactile images (star_msgs_py.taxels; left, right); tactile_gate: (B, 2, 196) bool contact
    gate (``TaxelLayout.gate_from_image``); tokens / token_mask: (B, L) prompt (tokenizer.py).
    """

    images: torch.Tensor
    image_mask: torch.Tensor
    tokens: torch.Tensor
    token_mask: torch.Tensor
    tactile: torch.Tensor | None = None
    tactile_gate: torch.Tensor | None = None

    @property
    def batch_size(self) -> int:
        return self.images.shape[0]

    def to(self, device: torch.device | str) -> "Observation":
        return Observation(**{f.name: None if getattr(self, f.name) is None
                              else getattr(self, f.name).to(device) for f in fields(self)})


@dataclass
class PrefixCache:
    """Per-layer prefix keys/values plus the prefix tokens' bookkeeping (for the suffix mask)."""

    kv: KVCache
    tokens: Tokens
    suffix_start: int | torch.Tensor   # (B,) with openpi positions


def ordered_code(n: int, width: int, max_cycles: float = 32.0) -> torch.Tensor:
    """(n, width) unit-RMS codes of n ordered values: sines and cosines of the value at
    ``width / 2`` frequencies from 1/2 to ``max_cycles`` cycles over the range (geometric), so
    codes of neighbouring values are alike and far ones unalike."""
    value = torch.linspace(0.0, 1.0, n)[:, None]
    cycles = torch.logspace(math.log10(0.5), math.log10(max_cycles), width // 2)
    angle = 2.0 * math.pi * value * cycles
    code = torch.cat([torch.sin(angle), torch.cos(angle)], dim=1)
    code = nn.functional.pad(code, (0, width - code.shape[1]))
    return code / code.pow(2).mean(dim=1, keepdim=True).sqrt()


class VTLAModel(nn.Module):
    """pi0.5-style VLM + action expert with sparse-global tactile tokens and future tactile heads."""

    def __init__(self, cfg: ModelConfig, layout: TaxelLayout | None = None):
        super().__init__()
        self.cfg = cfg.validate()
        layout = layout or default_layout()
        if cfg.recipe.use_tactile and layout.num_patches != cfg.tactile.patches_per_hand:
            raise ConfigError(f"taxel layout has {layout.num_patches} patches per hand, the "
                              f"tactile encoder makes {cfg.tactile.patches_per_hand}")
        width, expert = cfg.backbone.width, cfg.expert.width
        self.image_encoder = ImageEncoder(cfg.vision, width)
        self.tactile_encoder = (TactileEncoder(cfg.tactile, width,
                                               global_token=cfg.recipe.global_tactile)
                                if cfg.recipe.use_tactile else None)
        self.embed_tokens = nn.Embedding(cfg.vocab_size, width)
        self.decoder = MixtureDecoder(cfg.backbone, cfg.expert)
        self.action_in = nn.Linear(cfg.action_dim, expert)
        self.action_out = nn.Linear(expert, cfg.action_dim)
        self.time_mlp = nn.Sequential(nn.Linear(expert, expert), nn.SiLU(),
                                      nn.Linear(expert, expert), nn.SiLU())
        steps = cfg.recipe.future_steps
        if steps:
            patch_pixels = cfg.tactile.encoder.patch_size ** 2
            self.future_tactile = FutureTactileHeads(width, len(steps), patch_pixels)
            self.force_targets = ForcePatchTargets(cfg, layout)
        else:
            self.future_tactile = self.force_targets = None
        self.register_buffer("action_mask", torch.as_tensor(ACTIVE_MASK.copy()), persistent=False)

    # -- set-up ---------------------------------------------------------------------------------
    def initialize_for_training(self, state_bin_ids: Sequence[int] | None = None) -> None:
        """Initialise a model trained from scratch: token embeddings, then the recipe's tactile
        encoder from VTP weights when configured.

        Token embeddings start at ``width ** -0.5``, unit size after the ``sqrt(width)``
        multiplier (``nn.Embedding``'s unit normal made every prompt token ``sqrt(width)`` times
        that, so large that training left them where they started), and the state bins
        ``state_bin_ids`` (the built-in tokenizer's, in bin order) an ordered code
        (:func:`ordered_code`): bins near each other start near each other, as number tokens do
        in a pretrained language model, where random codes stayed unrelated after training.

        With ``recipe.vtp_init`` the file ``tactile.vtp_checkpoint`` must exist; without it
        (ablation "w/o VTP") the encoder keeps its random initialisation.
        """
        width = self.embed_tokens.embedding_dim
        with torch.no_grad():
            nn.init.normal_(self.embed_tokens.weight, std=width ** -0.5)
            if state_bin_ids is not None:
                ids = torch.as_tensor(list(state_bin_ids))
                self.embed_tokens.weight[ids] = ordered_code(len(ids), width) * width ** -0.5
        if self.tactile_encoder is None or not self.cfg.recipe.vtp_init:
            return
        if not self.cfg.tactile.vtp_checkpoint:
            raise ConfigError("recipe.vtp_init is true but tactile.vtp_checkpoint is not set: "
                              "give the VTP checkpoint, or use the 'wo_vtp' ablation")
        load_vtp_weights(self.tactile_encoder, self.cfg.tactile.vtp_checkpoint)

    @property
    def dtype(self) -> torch.dtype:
        return self.action_in.weight.dtype

    @property
    def device(self) -> torch.device:
        return self.action_in.weight.device

    def num_parameters(self) -> int:
        return sum(p.numel() for p in self.parameters())

    # -- inputs ---------------------------------------------------------------------------------
    def check_observation(self, obs: Observation) -> None:
        """Raise ShapeError / NonFiniteError naming the first bad field."""
        c, b = self.cfg, obs.batch_size
        views, size = len(c.vision.cameras), c.vision.image_size
        expect = {"images": (b, views, 3, size, size), "image_mask": (b, views),
                  "tokens": (b, c.max_token_len), "token_mask": (b, c.max_token_len)}
        if c.recipe.use_tactile:
            t = c.tactile.image_size
            expect |= {"tactile": (b, NUM_HANDS, t, t, 3),
                       "tactile_gate": (b, NUM_HANDS, c.tactile.patches_per_hand)}
        for name, shape in expect.items():
            value = getattr(obs, name)
            if value is None or tuple(value.shape) != shape:
                got = None if value is None else tuple(value.shape)
                raise ShapeError(f"observation.{name} must have shape {shape}, got {got}")
        for name in ("image_mask", "token_mask") + (("tactile_gate",) if c.recipe.use_tactile else ()):
            if getattr(obs, name).dtype != torch.bool:
                raise ShapeError(f"observation.{name} must be bool, got {getattr(obs, name).dtype}")
        for name in ("images", "tactile"):
            value = getattr(obs, name)
            if value is not None and name in expect and not bool(torch.isfinite(value).all()):
                raise NonFiniteError(f"observation.{name} holds NaN or inf")
        if obs.tokens.dtype != torch.long or int(obs.tokens.min()) < 0 \
                or int(obs.tokens.max()) >= c.vocab_size:
            raise ShapeError(f"observation.tokens must be int64 ids in [0, {c.vocab_size})")

    def embed_prefix(self, obs: Observation, *, inference: bool = False) -> Tokens:
        """Prefix tokens in order: views, then per hand [global,] 196 patches, then the prompt."""
        self.check_observation(obs)
        c = self.cfg
        segments = []
        images = self.image_encoder(obs.images)
        n = c.vision.tokens_per_view
        for v in range(len(c.vision.cameras)):
            segments.append(Tokens.segment(images[:, v * n:(v + 1) * n], TokenKind.IMAGE,
                                           obs.image_mask[:, v:v + 1]))
        if self.tactile_encoder is not None:
            hide = inference and c.recipe.mask_tactile_at_inference
            global_tokens, patches = self.tactile_encoder(obs.tactile)
            for hand in range(NUM_HANDS):
                if global_tokens is not None:
                    valid = obs.tactile_gate.new_full((obs.batch_size, 1), not hide)
                    segments.append(Tokens.segment(global_tokens[:, hand:hand + 1],
                                                   TokenKind.TACTILE_GLOBAL, valid, hand))
                gate = obs.tactile_gate[:, hand]
                if not c.recipe.sparse_tactile:
                    gate = torch.ones_like(gate)
                segments.append(Tokens.segment(patches[:, hand], TokenKind.TACTILE_PATCH,
                                               gate & (not hide), hand))
        language = self.embed_tokens(obs.tokens) * math.sqrt(c.backbone.width)
        segments.append(Tokens.segment(language.to(self.dtype), TokenKind.LANGUAGE, obs.token_mask))
        tokens = Tokens.concat(segments)
        if c.token_positions == "openpi":
            tokens.positions = openpi_positions(tokens)
        return tokens

    def suffix_start(self, prefix: Tokens) -> int | torch.Tensor:
        """The first action position: after the whole prefix, or (openpi) its largest position + 1
        (the same for a compacted prefix, which keeps the last real prompt token)."""
        if self.cfg.token_positions == "openpi":
            return prefix.positions.max(dim=1).values + 1
        return len(prefix)

    def embed_suffix(self, noisy_actions: torch.Tensor, tau: torch.Tensor,
                     start: int | torch.Tensor) -> tuple[Tokens, torch.Tensor]:
        """Action tokens (positions from ``start``) and the time condition of the expert's adaRMS."""
        emb = self.action_in(noisy_actions.to(self.dtype))
        cond = self.time_mlp(time_embedding(tau, self.cfg.expert.width).to(self.dtype))
        return _action_tokens(emb, start), cond

    # -- velocity -------------------------------------------------------------------------------
    def _joint(self, prefix: Tokens, noisy_actions: torch.Tensor, tau: torch.Tensor,
               start: int | torch.Tensor | None = None):
        """Prefix and suffix through the decoder together: (prefix outputs, velocity); the
        actions' positions from ``start`` (default: after this prefix)."""
        start = self.suffix_start(prefix) if start is None else start
        suffix, cond = self.embed_suffix(noisy_actions, tau, start)
        everything = Tokens.cat(prefix.bookkeeping(), suffix.bookkeeping())
        prefix_out, suffix_out, _ = self.decoder(
            prefix.embeddings, suffix.embeddings, self._mask(everything, everything),
            everything.positions, cond)
        return prefix_out, self._velocity(suffix_out)

    def _velocity(self, suffix_out: torch.Tensor) -> torch.Tensor:
        return self.action_out(suffix_out).float() * self.action_mask

    def encode_prefix(self, prefix: Tokens, *, suffix_start: int | None = None) -> PrefixCache:
        """Run the prefix once and keep every layer's keys/values."""
        _, _, kv = self.decoder(prefix.embeddings, None, self._mask(prefix, prefix),
                                prefix.positions, return_cache=True)
        start = self.suffix_start(prefix) if suffix_start is None else suffix_start
        return PrefixCache(kv, prefix.bookkeeping(), start)

    def velocity_cached(self, cache: PrefixCache, noisy_actions: torch.Tensor, tau: torch.Tensor,
                        mask: AttentionMask | None = None) -> torch.Tensor:
        """The flow velocity (B, H, 64) from the action suffix alone, against the prefix cache."""
        suffix, cond = self.embed_suffix(noisy_actions, tau, cache.suffix_start)
        mask = self.suffix_mask(cache) if mask is None else mask
        _, suffix_out, _ = self.decoder(None, suffix.embeddings, mask, suffix.positions, cond,
                                        cache=cache.kv)
        return self._velocity(suffix_out)

    def _mask(self, queries: Tokens, keys: Tokens) -> AttentionMask:
        return build_mask(queries, keys, self.dtype, isolate_tactile=self.cfg.recipe.isolate_tactile)

    def suffix_mask(self, cache: PrefixCache) -> AttentionMask:
        """The mask of the action tokens over the cached prefix and themselves (same every step)."""
        b, h = cache.tokens.kind.shape[0], self.cfg.action_horizon
        suffix = _action_tokens(torch.empty(b, h, 0, device=self.device), cache.suffix_start)
        return self._mask(suffix, Tokens.cat(cache.tokens, suffix))

    # -- training -------------------------------------------------------------------------------
    def forward(self, *args, **kwargs) -> dict[str, torch.Tensor]:
        """The training objective (:meth:`compute_loss`): what DDP and FSDP wrappers call."""
        return self.compute_loss(*args, **kwargs)

    def compute_loss(self, obs: Observation, actions: torch.Tensor,
                     future_tactile_forces: torch.Tensor | None = None, *,
                     noise: torch.Tensor | None = None, tau: torch.Tensor | None = None,
                     action_valid: torch.Tensor | None = None,
                     valid_steps: float | None = None,
                     touched_patches: float | None = None) -> dict[str, torch.Tensor]:
        """Flow-matching loss (active action dims) plus the weighted future tactile loss.

        actions: (B, H, 64) normalized; future_tactile_forces: (B, 2, H, 268) taxel forces in
        newtons at steps 1..H after the observation (needed when the recipe predicts them);
        action_valid: (B, H) bool, False for chunk steps past the end of the episode (padding,
        left out of the flow loss; default all valid); valid_steps: what the masked flow loss is
        divided by (default: this batch's count of valid steps; data-parallel training passes
        the global batch's count over the number of processes, so the averaged gradients are
        the global batch's); touched_patches: likewise what the future tactile loss is divided by
        (default: this batch's :meth:`predicting_patches`).
        Returns ``{"loss", "flow", "future_tactile"}`` (the last only when predicted).
        """
        c, b = self.cfg, obs.batch_size
        shape = (b, c.action_horizon, c.action_dim)
        if tuple(actions.shape) != shape:
            raise ShapeError(f"actions must have shape {shape}, got {tuple(actions.shape)}")
        if not bool(torch.isfinite(actions).all()):
            raise NonFiniteError("actions hold NaN or inf")
        actions = actions.float() * self.action_mask
        noise = torch.randn(shape, device=self.device) if noise is None else noise.float()
        noise = noise * self.action_mask
        tau = sample_time(b, c.flow, self.device) if tau is None else tau.float()
        noisy, target = interpolate(actions, noise, tau)
        full = self.embed_prefix(obs)
        order = full.valid_order()        # as in sampling: the tokens nothing may attend to go
        prefix = full.select_valid(order)
        prefix_out, velocity = self._joint(prefix, noisy, tau, self.suffix_start(full))
        per_step = (velocity - target).pow(2)[..., self.action_mask].mean(dim=-1)   # (B, H)
        if action_valid is None:
            flow = per_step.mean()
        else:
            if tuple(action_valid.shape) != shape[:2]:
                raise ShapeError(f"action_valid must have shape {shape[:2]}, got "
                                 f"{tuple(action_valid.shape)}")
            weight = action_valid.to(per_step.dtype)
            denominator = weight.sum().clamp(min=1.0) if valid_steps is None else valid_steps
            flow = (per_step * weight).sum() / denominator
        out = {"flow": flow, "loss": flow}
        if self.future_tactile is not None:
            if future_tactile_forces is None:
                raise ValueError(f"recipe.future_tactile={c.recipe.future_tactile!r} needs "
                                 "future_tactile_forces (B, 2, H, 268)")
            if not bool(torch.isfinite(future_tactile_forces).all()):
                raise NonFiniteError("future_tactile_forces hold NaN or inf")
            steps = torch.as_tensor(c.recipe.future_steps, device=self.device) - 1
            target_patches = self.force_targets(future_tactile_forces[:, :, steps])
            width = prefix_out.shape[-1]
            outputs = prefix_out.new_zeros(b, len(full), width).scatter(
                1, order[..., None].expand(-1, -1, width), prefix_out)
            is_patch = full.kind[0] == TokenKind.TACTILE_PATCH
            predicted = self.future_tactile(outputs[:, is_patch].reshape(b, NUM_HANDS, -1, width))
            tactile = self.force_targets.loss(predicted, target_patches, self._held_patches(obs),
                                              touched_patches)
            out["future_tactile"] = tactile
            out["loss"] = flow + c.recipe.future_tactile_weight * tactile
        return out

    def predicting_patches(self, obs: Observation) -> int:
        """How many (patch with taxels, future step) targets the future tactile loss of ``obs``
        averages over: the patch tokens the backbone holds (activated ones with the sparse
        recipe, every one without), times the predicted steps."""
        held = self._held_patches(obs) & self.force_targets.patch_has_taxel
        return int(held.sum()) * len(self.cfg.recipe.future_steps)

    def _held_patches(self, obs: Observation) -> torch.Tensor:
        """(B, 2, 196) bool: the patch tokens training keeps in the backbone (key-valid)."""
        gate = obs.tactile_gate.to(self.device)
        return gate if self.cfg.recipe.sparse_tactile else torch.ones_like(gate)

    # -- inference ------------------------------------------------------------------------------
    @torch.no_grad()
    def sample_actions(self, obs: Observation, num_steps: int | None = None, *,
                       noise: torch.Tensor | None = None, seed: int | None = None,
                       use_cache: bool = True, compact_prefix: bool = True,
                       rtc: RTCGuide | None = None) -> torch.Tensor:
        """Denoise an action chunk (B, H, 64) float32 (normalized; padding dims zero).

        The prefix is encoded once; each of the ``num_steps`` Euler steps runs only the 50 action
        tokens against the cached keys/values (``use_cache=False`` recomputes the whole sequence
        every step: the reference the cache is tested and benchmarked against). With
        ``compact_prefix`` the tokens no query may attend to (inactive tactile patches, prompt
        padding, missing views) are dropped before caching: the result is the same, cheaper.
        Noise comes from ``noise``, else a generator seeded with ``seed``, else the global RNG.
        ``rtc``: real-time chunking, the chunk inpainted toward the executing one (:mod:`.rtc`;
        one vector-Jacobian product per step); None is the plain path, untouched.
        """
        c = self.cfg
        num_steps = c.flow.num_steps if num_steps is None else int(num_steps)
        if num_steps < 1:
            raise ValueError(f"num_steps must be >= 1, got {num_steps}")
        b = obs.batch_size
        shape = (b, c.action_horizon, c.action_dim)
        if noise is None:
            generator = None
            if seed is not None:
                generator = torch.Generator(device=self.device).manual_seed(int(seed))
            noise = torch.randn(shape, generator=generator, device=self.device)
        elif tuple(noise.shape) != shape:
            raise ShapeError(f"noise must have shape {shape}, got {tuple(noise.shape)}")
        x = noise.float().to(self.device) * self.action_mask
        prefix = self.embed_prefix(obs, inference=True)
        dt = 1.0 / num_steps
        times = [torch.full((b,), k * dt, device=self.device) for k in range(num_steps)]
        if not use_cache:
            if rtc is not None:
                return guided_euler(lambda a, tau: self._joint(prefix, a, tau)[1], x, times, dt,
                                    rtc, self.action_mask)
            for tau in times:
                x = x + dt * self._joint(prefix, x, tau)[1]
            return x
        start = self.suffix_start(prefix)
        if compact_prefix:
            prefix = prefix.select_valid()
        cache = self.encode_prefix(prefix, suffix_start=start)
        mask = self.suffix_mask(cache)
        if rtc is not None:
            return guided_euler(lambda a, tau: self.velocity_cached(cache, a, tau, mask), x, times,
                                dt, rtc, self.action_mask)
        for tau in times:
            x = x + dt * self.velocity_cached(cache, x, tau, mask)
        return x


def openpi_positions(tokens: Tokens) -> torch.Tensor:
    """(B, N) positions as pi0.5 numbers them (``cumsum(pad_mask) - 1``): prompt padding and
    missing views take none; tactile tokens always do, so the contact gate never moves a token."""
    tactile = (tokens.kind == TokenKind.TACTILE_PATCH) | (tokens.kind == TokenKind.TACTILE_GLOBAL)
    return torch.cumsum((tokens.valid | tactile).long(), dim=1) - 1


def _action_tokens(embeddings: torch.Tensor, start: int | torch.Tensor) -> Tokens:
    """The action suffix: all valid, positions from ``start`` (after the dense prefix)."""
    valid = torch.ones(embeddings.shape[:2], dtype=torch.bool, device=embeddings.device)
    return Tokens.concat([Tokens.segment(embeddings, TokenKind.ACTION, valid)], start=start)
