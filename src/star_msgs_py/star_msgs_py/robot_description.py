"""Where the robot description lives, and what every kinematics user must read from it.

The MJCF files in config/robot/ are the one source of truth for MuJoCo and pinocchio
(``pinocchio.buildModelFromMJCF`` turns sites into frames). Pinocchio does not carry MJCF joint
equalities over, so the passive-joint couplings are read here and applied by the caller.
"""
from __future__ import annotations

import xml.etree.ElementTree as ET
from dataclasses import dataclass
from pathlib import Path

from .contract import check_side
from .paths import config_path


def hand_model_path(side: str) -> Path:
    """Standalone MJCF of one hand, base fixed at the world origin."""
    check_side(side)
    return config_path("robot", f"star_hand_{side}.xml")


def robot_model_path() -> Path:
    """MJCF of the whole robot (base, legs, waist, head, arms, hands, cameras), base_link free."""
    return config_path("robot", "star_robot.xml")


@dataclass(frozen=True)
class JointCoupling:
    """``q[passive] = offset + ratio * q[driver]`` (an MJCF joint equality, linear part)."""

    passive: str
    driver: str
    ratio: float
    offset: float = 0.0


def joint_couplings(mjcf_path: str | Path) -> list[JointCoupling]:
    """The linear joint equalities of an MJCF; higher-order polycoef terms raise."""
    root = ET.parse(mjcf_path).getroot()
    couplings = []
    for equality in root.iter("equality"):
        for joint in equality.iter("joint"):
            coef = [float(c) for c in joint.get("polycoef", "0 1 0 0 0").split()]
            if any(abs(c) > 0 for c in coef[2:]):
                raise ValueError(f"{mjcf_path}: coupling of {joint.get('joint1')} is not linear")
            couplings.append(JointCoupling(joint.get("joint1"), joint.get("joint2"),
                                           coef[1], coef[0]))
    return couplings
