"""Prompt tokenizers and the pi0.5 prompt: instruction plus the state discretized to bins, as text.

* :class:`BuiltinTokenizer` (default, nothing to download): UTF-8 bytes, plus one token per
  space-prefixed state bin " 0" ... " 255" so the 64-dim state costs 64 tokens.
* :class:`SentencePieceTokenizer`: PaliGemma's SentencePiece model (``paligemma_tokenizer.model``)
  or any other SentencePiece model, from a path the user gives.

Prompt (pi0.5): ``"Task: {instruction}, State: {b0 b1 ... b63};\\nAction: "`` with BOS first,
right-padded to ``max_token_len``. A prompt that does not fit raises instead of truncating: a
truncated prompt would silently drop state dims.
"""
from __future__ import annotations

import json
import re
import shutil
from pathlib import Path
from typing import Protocol

import numpy as np

from .errors import PromptTooLongError

TOKENIZER_JSON = "tokenizer.json"
SENTENCEPIECE_FILE = "tokenizer.model"


class Tokenizer(Protocol):
    vocab_size: int
    bos_id: int
    pad_id: int

    @property
    def state_bin_ids(self) -> range | None:
        """Token ids of the state bins 0 .. num_bins - 1, in order (None: not separate tokens)."""
        ...

    def encode(self, text: str) -> list[int]: ...

    def decode(self, ids: list[int]) -> str: ...

    def save(self, directory: Path) -> None: ...


class BuiltinTokenizer:
    """Bytes + state-bin tokens; deterministic and self-contained (vocab 515 for 256 bins)."""

    PAD, BOS, EOS = 0, 1, 2
    _BYTES = 3
    _NUMBER = re.compile(r" (0|[1-9][0-9]{0,2})(?![0-9])")

    def __init__(self, num_bins: int = 256):
        self.num_bins = num_bins
        self._numbers = self._BYTES + 256
        self.vocab_size = self._numbers + num_bins
        self.bos_id, self.pad_id = self.BOS, self.PAD

    @property
    def state_bin_ids(self) -> range:
        return range(self._numbers, self._numbers + self.num_bins)

    def encode(self, text: str) -> list[int]:
        ids: list[int] = []
        last = 0
        for match in self._NUMBER.finditer(text):
            value = int(match.group(1))
            if value >= self.num_bins:
                continue
            ids += [self._BYTES + b for b in text[last:match.start()].encode("utf-8")]
            ids.append(self._numbers + value)
            last = match.end()
        return ids + [self._BYTES + b for b in text[last:].encode("utf-8")]

    def decode(self, ids: list[int]) -> str:
        out, pending = [], bytearray()
        for i in ids:
            if self._BYTES <= i < self._numbers:
                pending.append(i - self._BYTES)
                continue
            out.append(pending.decode("utf-8", errors="replace"))
            pending = bytearray()
            if i >= self._numbers:
                out.append(f" {i - self._numbers}")
        out.append(pending.decode("utf-8", errors="replace"))
        return "".join(out)

    def save(self, directory: Path) -> None:
        _write_json(Path(directory) / TOKENIZER_JSON, {"kind": "builtin", "num_bins": self.num_bins})


class SentencePieceTokenizer:
    """A SentencePiece model file (e.g. PaliGemma's), loaded with the ``sentencepiece`` package."""

    def __init__(self, model_file: str | Path):
        import sentencepiece

        self.model_file = Path(model_file)
        if not self.model_file.is_file():
            raise FileNotFoundError(f"SentencePiece model not found: {self.model_file}")
        self._sp = sentencepiece.SentencePieceProcessor(model_file=str(self.model_file))
        self.vocab_size = self._sp.get_piece_size()
        self.bos_id = self._sp.bos_id()
        self.pad_id = max(self._sp.pad_id(), 0)
        if self.bos_id < 0:
            raise ValueError(f"{self.model_file}: the SentencePiece model has no BOS token")

    @property
    def state_bin_ids(self) -> None:
        return None           # bins are written as digits, pieces of the model's own vocabulary

    def encode(self, text: str) -> list[int]:
        return list(self._sp.encode(text))

    def decode(self, ids: list[int]) -> str:
        return self._sp.decode(list(ids))

    def save(self, directory: Path) -> None:
        shutil.copyfile(self.model_file, Path(directory) / SENTENCEPIECE_FILE)
        _write_json(Path(directory) / TOKENIZER_JSON,
                    {"kind": "sentencepiece", "model_file": SENTENCEPIECE_FILE})


def load_tokenizer(directory: str | Path) -> Tokenizer:
    """The tokenizer a checkpoint directory describes in tokenizer.json."""
    directory = Path(directory)
    spec = json.loads((directory / TOKENIZER_JSON).read_text(encoding="utf-8"))
    if spec.get("kind") == "builtin":
        return BuiltinTokenizer(int(spec["num_bins"]))
    if spec.get("kind") == "sentencepiece":
        return SentencePieceTokenizer(directory / spec["model_file"])
    raise ValueError(f"{directory / TOKENIZER_JSON}: unknown tokenizer kind {spec.get('kind')!r}")


def make_tokenizer(sentencepiece_model: str | Path | None = None, num_bins: int = 256) -> Tokenizer:
    """The tokenizer for a new model: a SentencePiece file (e.g. PaliGemma's) if given, else built-in."""
    if sentencepiece_model:
        return SentencePieceTokenizer(sentencepiece_model)
    return BuiltinTokenizer(num_bins)


def _write_json(path: Path, data: dict) -> None:
    path.write_text(json.dumps(data, indent=2) + "\n", encoding="utf-8")


def discretize_state(normalized_state: np.ndarray, num_bins: int = 256) -> np.ndarray:
    """Bin a normalized state (values in [-1, 1], clipped) into ``num_bins`` integers (pi0.5)."""
    edges = np.linspace(-1.0, 1.0, num_bins + 1)[:-1]
    return np.digitize(np.clip(normalized_state, -1.0, 1.0), edges) - 1


def prompt_text(instruction: str, state_bins: np.ndarray) -> str:
    """The pi0.5 prompt string for one sample."""
    task = instruction.strip().replace("_", " ").replace("\n", " ")
    return f"Task: {task}, State: {' '.join(str(int(b)) for b in state_bins)};\nAction: "


class PromptEncoder:
    """Instruction + normalized state -> (token ids, mask), both (max_token_len,)."""

    def __init__(self, tokenizer: Tokenizer, max_token_len: int, num_bins: int = 256):
        self.tokenizer, self.max_token_len, self.num_bins = tokenizer, max_token_len, num_bins

    def __call__(self, instruction: str, normalized_state: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        text = prompt_text(instruction, discretize_state(normalized_state, self.num_bins))
        ids = [self.tokenizer.bos_id] + self.tokenizer.encode(text)
        if len(ids) > self.max_token_len:
            raise PromptTooLongError(
                f"prompt is {len(ids)} tokens, the model takes {self.max_token_len}; shorten the "
                f"instruction ({len(instruction)} characters): {instruction[:60]!r}")
        tokens = np.full(self.max_token_len, self.tokenizer.pad_id, dtype=np.int64)
        tokens[:len(ids)] = ids
        mask = np.zeros(self.max_token_len, dtype=bool)
        mask[:len(ids)] = True
        return tokens, mask
