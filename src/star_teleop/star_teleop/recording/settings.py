"""Recorder settings: the ``recorder:`` section of config/recorder.yaml, validated."""
from __future__ import annotations

from dataclasses import dataclass, fields, replace
from pathlib import Path

import yaml

from star_msgs_py.contract import TOPICS
from star_msgs_py.paths import config_path

COMPRESSIONS = ("none", "lz4", "zstd")


@dataclass(frozen=True)
class RecorderSettings:
    """How and what the recorder writes; every field is also a node parameter."""

    output_dir: str = "~/star_episodes"
    episode_prefix: str = ""
    topics: tuple[str, ...] = ()
    compression: str = "none"
    chunk_size_mb: float = 4.0
    flush_period_s: float = 0.5
    fsync: bool = False
    chunk_crc: bool = False
    direct_io: bool = True
    queue_max_mb: float = 1024.0
    subscription_depth: int = 100
    min_free_space_mb: float = 1024.0

    def __post_init__(self) -> None:
        if self.compression not in COMPRESSIONS:
            raise ValueError(f"recorder compression must be one of {COMPRESSIONS}, "
                             f"got {self.compression!r}")
        unknown = [key for key in self.topics if key not in TOPICS]
        if unknown:
            raise ValueError(f"recorder topics {unknown} are not contract keys; known: "
                             f"{sorted(TOPICS)}")
        for name in ("chunk_size_mb", "flush_period_s", "queue_max_mb"):
            if not getattr(self, name) > 0:
                raise ValueError(f"recorder {name} must be positive, got {getattr(self, name)}")
        if self.subscription_depth < 1 or self.min_free_space_mb < 0:
            raise ValueError("recorder subscription_depth must be >= 1 and min_free_space_mb >= 0")

    @property
    def output_path(self) -> Path:
        return Path(self.output_dir).expanduser()

    @classmethod
    def from_file(cls, path: str | Path | None = None) -> "RecorderSettings":
        """Read the ``recorder:`` section (default file: config/recorder.yaml)."""
        path = Path(path) if path else config_path("recorder.yaml")
        with open(path, encoding="utf-8") as handle:
            section = (yaml.safe_load(handle) or {}).get("recorder") or {}
        known = {f.name for f in fields(cls)}
        unknown = sorted(set(section) - known)
        if unknown:
            raise ValueError(f"{path}: unknown recorder settings {unknown}; known: {sorted(known)}")
        if "topics" in section:
            section["topics"] = tuple(section["topics"] or ())
        return cls(**section)

    def with_overrides(self, **overrides) -> "RecorderSettings":
        """A copy with the given fields replaced (None values are ignored)."""
        return replace(self, **{k: v for k, v in overrides.items() if v is not None})
