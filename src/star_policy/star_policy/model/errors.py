"""Errors of the model package; all are ``ValueError`` so callers can catch one type."""
from __future__ import annotations

from collections.abc import Sequence


class CheckpointMismatchError(ValueError):
    """Weights do not fit the model: lists the missing, unexpected and mis-shaped keys."""

    def __init__(self, what: str, missing: Sequence[str] = (), unexpected: Sequence[str] = (),
                 shapes: Sequence[str] = (), config: Sequence[str] = ()):
        self.missing, self.unexpected = list(missing), list(unexpected)
        self.shapes, self.config = list(shapes), list(config)
        parts = []
        for label, keys in (("config keys differ", self.config), ("missing keys", self.missing),
                            ("unexpected keys", self.unexpected),
                            ("shape mismatches", self.shapes)):
            if keys:
                parts.append(f"{label}: {_short(keys)}")
        super().__init__(f"{what} does not match the model: " + "; ".join(parts))


def _short(keys: Sequence[str], limit: int = 20) -> str:
    shown = ", ".join(keys[:limit])
    return shown + (f", ... ({len(keys) - limit} more)" if len(keys) > limit else "")


class CheckpointFileError(ValueError):
    """A checkpoint's file cannot be read (truncated, not safetensors): names the file."""


class PromptTooLongError(ValueError):
    """The prompt (instruction + state) does not fit the model's language token budget."""


def require_matching_state(what: str, expected: dict, loaded: dict) -> None:
    """Raise :class:`CheckpointMismatchError` unless ``loaded`` has exactly ``expected``'s keys and shapes."""
    missing = sorted(set(expected) - set(loaded))
    unexpected = sorted(set(loaded) - set(expected))
    shapes = sorted(f"{k}: file {tuple(loaded[k].shape)} != model {tuple(expected[k].shape)}"
                    for k in set(expected) & set(loaded)
                    if tuple(loaded[k].shape) != tuple(expected[k].shape))
    if missing or unexpected or shapes:
        raise CheckpointMismatchError(what, missing, unexpected, shapes)
