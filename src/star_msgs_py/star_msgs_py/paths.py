"""Find the project's ``config/`` directory in a source checkout, a pip venv or a colcon install."""
from __future__ import annotations

import os
from functools import lru_cache
from pathlib import Path

_MARKER = "taxels.yaml"


@lru_cache(maxsize=1)
def config_dir() -> Path:
    """Return the config directory: ``$STAR_CONFIG_DIR``, else the checkout's, else the installed share.

    The source tree wins over an installed copy so an editable install always reads the files
    being edited; colcon installs carry a copy under ``share/star_msgs_py/config``.
    """
    override = os.environ.get("STAR_CONFIG_DIR")
    if override:
        path = Path(override)
        if not (path / _MARKER).is_file():
            raise FileNotFoundError(f"STAR_CONFIG_DIR={override} has no {_MARKER}")
        return path
    here = Path(__file__).resolve()
    for parent in here.parents:
        candidate = parent / "config"
        if (candidate / _MARKER).is_file():
            return candidate
        candidate = parent / "share" / "star_msgs_py" / "config"
        if (candidate / _MARKER).is_file():
            return candidate
    for prefix in os.environ.get("AMENT_PREFIX_PATH", "").split(os.pathsep):
        candidate = Path(prefix) / "share" / "star_msgs_py" / "config"
        if prefix and (candidate / _MARKER).is_file():
            return candidate
    raise FileNotFoundError(
        "cannot find the STAR config directory; set STAR_CONFIG_DIR to the repository's config/")


def config_path(*parts: str) -> Path:
    """Path of a file below the config directory; raises FileNotFoundError naming it if absent."""
    path = config_dir().joinpath(*parts)
    if not path.exists():
        raise FileNotFoundError(f"config file not found: {path}")
    return path
