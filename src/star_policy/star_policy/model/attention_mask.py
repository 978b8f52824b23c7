"""Token bookkeeping and the attention mask of docs/model.md (Design).

Every token carries a kind, a hand (tactile tokens: 0 left, 1 right; else -1), a RoPE position
and a key-valid flag. The rule, for query q and key k:

* k must be key-valid: not padding, not a missing camera, and not an inactive tactile patch
  (the contact gate; with the sparse-tactile recipe) -- for every query;
* a global tactile token attends only to its own hand's tactile tokens (patches and itself);
* with ``isolate_tactile`` (recipe switch, off by default) tactile patch tokens do too, so each
  hand's tactile tokens form a block the other tokens read but never write: the global token's
  output is then independent of vision, language and actions at every depth (without it, that
  holds in the first layer; later layers hear vision through the hand's patch tokens);
* every other prefix token attends to the whole prefix (bidirectional), globals included;
* action tokens attend to the whole prefix and to each other;
* prefix tokens never attend to action tokens.

Positions do not depend on the gate, so masking a token never moves another one.
"""
from __future__ import annotations

from dataclasses import dataclass
from enum import IntEnum

import torch

from .gemma import AttentionMask


class TokenKind(IntEnum):
    IMAGE = 0
    TACTILE_PATCH = 1
    TACTILE_GLOBAL = 2
    LANGUAGE = 3
    ACTION = 4


NO_HAND = -1


@dataclass
class Tokens:
    """A token sequence (B, N, D) with per-token kind, hand, position and key-valid flag (B, N)."""

    embeddings: torch.Tensor
    kind: torch.Tensor
    hand: torch.Tensor
    positions: torch.Tensor
    valid: torch.Tensor

    def __len__(self) -> int:
        return self.embeddings.shape[1]

    @staticmethod
    def segment(embeddings: torch.Tensor, kind: TokenKind, valid: torch.Tensor,
                hand: int = NO_HAND) -> "Tokens":
        """A run of same-kind tokens; positions are filled in by :meth:`concat`."""
        b, n = embeddings.shape[:2]

        def filled(value: int) -> torch.Tensor:
            return torch.full((b, n), int(value), dtype=torch.long, device=embeddings.device)

        return Tokens(embeddings, filled(kind), filled(hand), filled(0), valid.expand(b, n))

    @staticmethod
    def concat(segments: list["Tokens"], start: torch.Tensor | int = 0) -> "Tokens":
        """Join segments and number positions from ``start`` (B,) or int, in sequence order."""
        out = Tokens(*(torch.cat([getattr(s, f) for s in segments], dim=1)
                       for f in ("embeddings", "kind", "hand", "positions", "valid")))
        n = len(out)
        start = torch.as_tensor(start, device=out.kind.device).reshape(-1, 1)
        out.positions = start + torch.arange(n, device=out.kind.device)[None].expand_as(out.kind)
        return out

    def bookkeeping(self) -> "Tokens":
        """The same tokens without their embeddings (all a mask needs; joins any widths)."""
        return Tokens(self.embeddings[:, :, :0], self.kind, self.hand, self.positions, self.valid)

    @staticmethod
    def cat(first: "Tokens", second: "Tokens") -> "Tokens":
        """Join two sequences keeping their positions (e.g. a prefix and its action suffix)."""
        return Tokens(*(torch.cat([getattr(first, f), getattr(second, f)], dim=1)
                        for f in ("embeddings", "kind", "hand", "positions", "valid")))

    def valid_order(self) -> torch.Tensor:
        """(B, K) indices of each sample's valid tokens in order, then of invalid ones up to the
        batch's largest valid count K (what :meth:`select_valid` keeps)."""
        count = int(self.valid.sum(dim=1).max())
        return torch.argsort((~self.valid).to(torch.int8), dim=1, stable=True)[:, :count]

    def select_valid(self, order: torch.Tensor | None = None) -> "Tokens":
        """Drop tokens no query may attend to (exact: they influence nothing but themselves).

        Samples keep their own valid tokens in order, right-padded to the batch's largest count.
        """
        order = self.valid_order() if order is None else order
        emb = torch.gather(self.embeddings, 1,
                           order[..., None].expand(-1, -1, self.embeddings.shape[-1]))
        return Tokens(emb, *(torch.gather(t, 1, order)
                             for t in (self.kind, self.hand, self.positions, self.valid)))


def allowed_keys(queries: Tokens, keys: Tokens, isolate_tactile: bool = False) -> torch.Tensor:
    """(B, Q, K) bool: which key each query may attend to, by the rule in the module docstring."""
    qk, kk = queries.kind[:, :, None], keys.kind[:, None, :]
    own_hand_tactile = (((kk == TokenKind.TACTILE_PATCH) | (kk == TokenKind.TACTILE_GLOBAL))
                        & (keys.hand[:, None, :] == queries.hand[:, :, None]))
    tactile_only = qk == TokenKind.TACTILE_GLOBAL
    if isolate_tactile:
        tactile_only = tactile_only | (qk == TokenKind.TACTILE_PATCH)
    rule = torch.where(tactile_only, own_hand_tactile,
                       (qk == TokenKind.ACTION) | (kk != TokenKind.ACTION))
    return rule & keys.valid[:, None, :]


def build_mask(queries: Tokens, keys: Tokens, dtype: torch.dtype = torch.float32, *,
               isolate_tactile: bool = False) -> AttentionMask:
    """The attention bias for ``queries`` over ``keys`` in the compute dtype."""
    return AttentionMask.build(allowed_keys(queries, keys, isolate_tactile), dtype)
