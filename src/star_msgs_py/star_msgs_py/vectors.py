"""The 64-dim state/action layout (docs/contract.md) and the form the model predicts actions in.

Layout (34 active dims, then 30 zeros)::

    [ left EE xyz + quat xyzw (7) | right EE (7) | left hand (10) | right hand (10) | 0 x 30 ]

The policy predicts action chunks in this layout as absolute targets: EE poses in the robot
base frame, hand joint positions (:func:`as_targets`). Not relative to the current state, as the
paper's actions are, because the robot's servos are blocked by what it touches: a blocked arm or
finger lags its command by the push (a hand's command leads the measured joint by 0.04 rad in a
5 N pinch), so a target relative to the measured state encodes that lag, and a policy that re-adds
it at every chunk pushes further each time. Trained on earbud demonstrations with relative
targets, the pinch crept to 1.4 rad (demonstrations: at most 0.32) and the pads pressed the
table at 25-50 N (demonstrations: 2-5 N); with absolute targets both stayed in range
(docs/results.md).
"""
from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from . import rotations
from .contract import HAND_ACTUATED_JOINTS, SIDES, STATE_DIM
from .errors import ShapeError, require_finite

HAND_DOF = len(HAND_ACTUATED_JOINTS)
POSE_DIM = 7
ACTIVE_DIM = 2 * POSE_DIM + 2 * HAND_DOF  # 34

EE_SLICES: dict[str, slice] = {"left": slice(0, 7), "right": slice(7, 14)}
HAND_SLICES: dict[str, slice] = {"left": slice(14, 24), "right": slice(24, 34)}
ACTIVE_SLICE = slice(0, ACTIVE_DIM)
ACTIVE_MASK = np.zeros(STATE_DIM, dtype=bool)
ACTIVE_MASK[ACTIVE_SLICE] = True


def dim_names() -> list[str]:
    """A name for every one of the 64 dims (``left_ee_x``, ..., ``right_little_mcp``, ``pad_34`` .. ``pad_63``)."""
    names: list[str] = []
    for side in SIDES:
        names += [f"{side}_ee_{c}" for c in ("x", "y", "z", "qx", "qy", "qz", "qw")]
    for side in SIDES:
        names += [f"{side}_{j}" for j in HAND_ACTUATED_JOINTS]
    names += [f"pad_{i}" for i in range(ACTIVE_DIM, STATE_DIM)]
    return names


@dataclass
class RobotVector:
    """The active parts of a state or action: two EE poses and two hands' joint positions."""

    left_ee: np.ndarray    # (7,) xyz + quaternion xyzw
    right_ee: np.ndarray   # (7,)
    left_hand: np.ndarray  # (10,)
    right_hand: np.ndarray  # (10,)


def pack(parts: RobotVector) -> np.ndarray:
    """Build the (64,) float32 vector; quaternions are normalized with w >= 0, padding is zero."""
    out = np.zeros(STATE_DIM, dtype=np.float32)
    for side in SIDES:
        ee = np.asarray(getattr(parts, f"{side}_ee"), dtype=np.float64)
        hand = np.asarray(getattr(parts, f"{side}_hand"), dtype=np.float64)
        if ee.shape != (POSE_DIM,):
            raise ShapeError(f"{side}_ee must have shape (7,), got {ee.shape}")
        if hand.shape != (HAND_DOF,):
            raise ShapeError(f"{side}_hand must have shape ({HAND_DOF},), got {hand.shape}")
        require_finite(ee, f"{side}_ee")
        require_finite(hand, f"{side}_hand")
        quat = rotations.canonical(rotations.normalize(ee[3:], what=f"{side}_ee quaternion"))
        out[EE_SLICES[side]] = np.concatenate([ee[:3], quat])
        out[HAND_SLICES[side]] = hand
    return out


def unpack(vector: np.ndarray) -> RobotVector:
    """Split a (64,) vector into its parts; non-zero padding or NaN raises."""
    v = check_vector(vector)
    return RobotVector(*(v[s].copy() for s in (EE_SLICES["left"], EE_SLICES["right"],
                                                HAND_SLICES["left"], HAND_SLICES["right"])))


def check_vector(vector: np.ndarray, *, what: str = "state/action vector") -> np.ndarray:
    """Validate (..., 64): finite, padding zero. Returns it as float32."""
    v = np.asarray(vector, dtype=np.float32)
    if v.shape[-1:] != (STATE_DIM,):
        raise ShapeError(f"{what} must end in dimension {STATE_DIM}, got shape {v.shape}")
    require_finite(v, what)
    if np.any(v[..., ACTIVE_DIM:] != 0.0):
        raise ShapeError(f"{what} has non-zero padding dims {ACTIVE_DIM}..{STATE_DIM - 1}")
    return v


def as_targets(vectors: np.ndarray) -> np.ndarray:
    """Vector(s) (..., 64) as the targets the robot is sent: finite, padding zero, each EE
    quaternion unit length with w >= 0. The model predicts this form directly, absolute targets in
    the robot base frame (module docstring); its raw quaternions need the normalization."""
    v = check_vector(vectors).astype(np.float64)
    for side in SIDES:
        quat = slice(EE_SLICES[side].start + 3, EE_SLICES[side].stop)
        v[..., quat] = rotations.canonical(rotations.normalize(v[..., quat],
                                                               what=f"{side} EE quaternion"))
    return v.astype(np.float32)
