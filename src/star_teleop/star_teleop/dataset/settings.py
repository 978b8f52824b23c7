"""Export settings: the ``export:`` section of config/recorder.yaml, validated."""
from __future__ import annotations

import math
from dataclasses import dataclass, field
from pathlib import Path

import yaml

from star_msgs_py.paths import config_path

from .streams import STREAMS


@dataclass(frozen=True)
class ExportSettings:
    """Stored image size (None = native), image compression, and each stream's max age."""

    image_size: tuple[int, int] | None = (224, 224)
    image_compression_level: int = 4
    max_age_s: dict[str, float] = field(default_factory=dict)

    def __post_init__(self) -> None:
        missing = sorted(set(STREAMS) - set(self.max_age_s))
        unknown = sorted(set(self.max_age_s) - set(STREAMS))
        if missing or unknown:
            raise ValueError(f"export max_age_s needs exactly the streams {sorted(STREAMS)}; "
                             f"missing {missing}, unknown {unknown}")
        for key, age in self.max_age_s.items():
            if not (age > 0 or math.isinf(age)):
                raise ValueError(f"export max_age_s[{key!r}] must be positive, got {age}")
        if self.image_size is not None and (len(self.image_size) != 2
                                            or min(self.image_size) < 1):
            raise ValueError(f"export image_size must be [width, height] or null, "
                             f"got {self.image_size}")
        if not 0 <= self.image_compression_level <= 9:
            raise ValueError("export image_compression_level must be in 0..9")

    @classmethod
    def from_file(cls, path: str | Path | None = None) -> "ExportSettings":
        """Read the ``export:`` section (default file: config/recorder.yaml)."""
        path = Path(path) if path else config_path("recorder.yaml")
        with open(path, encoding="utf-8") as handle:
            section = dict((yaml.safe_load(handle) or {}).get("export") or {})
        size = section.get("image_size", (224, 224))
        section["image_size"] = None if size is None else tuple(int(v) for v in size)
        section["max_age_s"] = {str(k): float(v) for k, v in (section.get("max_age_s") or {}).items()}
        return cls(**section)
