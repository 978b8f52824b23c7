"""``config/teleop.yaml`` -> the typed configuration of every teleoperation part.

Unknown keys raise (a typo must not silently fall back to a default).
"""
from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np
import yaml

from star_msgs_py.paths import config_path

from .arm_teleop import ArmConfig
from .glove.model import GloveConfig
from .paddle import PaddleConfig
from .retarget.dexpilot import AutoCloseConfig, VectorWeights
from .retarget.glitches import GlitchConfig
from .retarget.solver import RetargetConfig


@dataclass(frozen=True)
class NodeConfig:
    """``config/teleop.yaml`` section ``node``: timeouts and hold behaviour of the glove node."""

    glove_timeout_s: float = 0.1
    tracker_timeout_s: float = 0.1
    ee_pose_max_age_s: float = 0.5
    hold_rate_hz: float = 30.0
    hands_require_engage: bool = True

    def __post_init__(self) -> None:
        if min(self.glove_timeout_s, self.tracker_timeout_s, self.ee_pose_max_age_s,
               self.hold_rate_hz) <= 0:
            raise ValueError("node timeouts and hold_rate_hz must be > 0")


@dataclass(frozen=True)
class TeleopConfig:
    glove: GloveConfig
    retarget: RetargetConfig
    arm: ArmConfig
    paddle: PaddleConfig
    node: NodeConfig


def _section(raw: dict, name: str, known: set[str]) -> dict[str, Any]:
    section = dict(raw.get(name) or {})
    unknown = set(section) - known
    if unknown:
        raise ValueError(f"teleop config section {name!r} has unknown keys {sorted(unknown)}; "
                         f"known: {sorted(known)}")
    return section


def _fields(cls) -> set[str]:
    return set(cls.__dataclass_fields__)


def load_teleop_config(path: str | Path | None = None) -> TeleopConfig:
    """Parse a teleop YAML (default: the config directory's ``teleop.yaml``)."""
    path = Path(path) if path is not None else config_path("teleop.yaml")
    with open(path, encoding="utf-8") as handle:
        raw = yaml.safe_load(handle) or {}
    unknown = set(raw) - {"glove", "retarget", "arm", "paddle", "node"}
    if unknown:
        raise ValueError(f"{path}: unknown sections {sorted(unknown)}")
    glove = _section(raw, "glove", _fields(GloveConfig))
    if "fingertip_offsets" in glove:
        glove["fingertip_offsets"] = {f: tuple(float(c) for c in v)
                                      for f, v in glove["fingertip_offsets"].items()}
    retarget = _section(raw, "retarget", (_fields(RetargetConfig) - {"vector_weights"})
                        | {"finger_vector_weight", "wrist_vector_weight"})
    weights = VectorWeights(finger=float(retarget.pop("finger_vector_weight", 1.0)),
                            wrist=float(retarget.pop("wrist_vector_weight", 15.0)))
    auto_close = _section(retarget, "auto_close", _fields(AutoCloseConfig))
    retarget["auto_close"] = AutoCloseConfig(**auto_close)
    retarget["glitches"] = GlitchConfig(**_section(retarget, "glitches", _fields(GlitchConfig)))
    retarget["orientation_weights"] = dict(retarget.get("orientation_weights") or {})
    arm = _section(raw, "arm", _fields(ArmConfig))
    if "tracker_world_in_base" in arm:
        calib = arm["tracker_world_in_base"]
        arm["tracker_world_in_base"] = np.array(list(calib["xyz"]) + list(calib["quat_xyzw"]), float)
    return TeleopConfig(
        glove=GloveConfig(**glove),
        retarget=RetargetConfig(vector_weights=weights, **retarget),
        arm=ArmConfig(**arm),
        paddle=PaddleConfig(**_section(raw, "paddle", _fields(PaddleConfig))),
        node=NodeConfig(**_section(raw, "node", _fields(NodeConfig))),
    )
