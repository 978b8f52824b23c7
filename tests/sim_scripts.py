"""Scripted scenes for sim tests: pose a hand in a thumb-index pinch at a chosen point.

Everything goes through ``Simulation.teleport`` (state set directly and recomputed, contacts
included), so the task detectors see exactly the scripted situation.
"""
from __future__ import annotations

import mujoco
import numpy as np

from star_msgs_py import rotations
from star_msgs_py.contract import hand_frame
from star_sim_bridge.description.robot import arm_joint_names
from star_sim_bridge.simulator import Simulation

# Thumb and index pads facing each other 5 mm apart (an opposed pinch: thumb in opposition).
PINCH = {"thumb_cmc_roll": 1.59, "thumb_cmc_yaw": -0.02, "thumb_mcp": 0.30, "index_mcp": 0.65}


def site_pos(sim: Simulation, name: str) -> np.ndarray:
    return sim.data.site_xpos[mujoco.mj_name2id(sim.model, mujoco.mjtObj.mjOBJ_SITE, name)].copy()


def pinch_point(sim: Simulation, side: str) -> np.ndarray:
    return (site_pos(sim, f"{side}_thumb_tip") + site_pos(sim, f"{side}_index_tip")) / 2


def pinch_at(sim: Simulation, side: str, point=None) -> np.ndarray:
    """Close ``side``'s hand to the pinch and, if ``point`` is given, move the arm (IK, then
    teleport) so the pinch lands there; returns the pinch point (world = base_link at reset)."""
    sim.teleport(joints={f"{side}_{j}": v for j, v in PINCH.items()})
    if point is not None:
        hand = mujoco.mj_name2id(sim.model, mujoco.mjtObj.mjOBJ_BODY, hand_frame(side))
        rot = sim.data.xmat[hand].reshape(3, 3)
        offset = rot.T @ (pinch_point(sim, side) - sim.data.xpos[hand])
        target = np.concatenate([np.asarray(point) - rot @ offset, sim.ee_pose(side)[3:]])
        result = sim.ik[side].solve(sim.pin_configuration(), target)
        assert result.converged, result
        sim.teleport(joints=dict(zip(arm_joint_names(side), result.q_arm)))
    return pinch_point(sim, side)


def open_hand(sim: Simulation, side: str) -> None:
    sim.teleport(joints={f"{side}_{j}": 0.0 for j in PINCH})


def flipped(quat_wxyz=(1.0, 0.0, 0.0, 0.0)) -> np.ndarray:
    """An MJCF quaternion turned 180 degrees about the world x axis."""
    w, x, y, z = quat_wxyz
    qx, qy, qz, qw = rotations.multiply([1.0, 0.0, 0.0, 0.0], [x, y, z, w])
    return np.array([qw, qx, qy, qz])
