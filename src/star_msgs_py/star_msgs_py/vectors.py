"""The 64-dim state/action layout (docs/contract.md) and the form the model predicts actions in.

Layout (34 active dims, then 30 zeros)::

    [ left EE xyz + quat xyzw (7) | right EE (7) | left hand (10) | right hand (10) | 0 x 30 ]

Model form, w.r.t. the current state ``s`` (the action chunks the policy predicts):

* EE position: ``p_rel = p - p_s`` (metres, in the robot base frame);
* EE orientation: ``q_rel = conj(q_s) * q`` (rotation in the current EE frame), sign with w >= 0;
* hand joints: absolute targets ``j`` (see :func:`to_relative` for why); padding stays zero.

``to_absolute`` inverts it exactly: ``q = q_s * q_rel``.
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


def to_relative(vectors: np.ndarray, state: np.ndarray) -> np.ndarray:
    """Express absolute state/action vector(s) (..., 64) as the model predicts them from the
    current state (64,): EE poses relative to the current ones, hand joints absolute.

    Why hand joints absolute (as openpi's grippers): a hand's joints are position servos that
    an object blocks. Under contact the command leads the measured joint by the squeeze
    (0.04 rad for a 5 N pinch), so a target relative to the measured joint encodes force, and a
    policy that reproduces it where nothing blocks the finger closes it a little more at every
    chunk: trained on 4 earbud demonstrations, the pinch crept to 1.4 rad in steps, where the
    demonstrations never pass 0.32. An absolute target is where the finger is sent, blocked or
    not."""
    v = check_vector(vectors).astype(np.float64)
    s = check_vector(state, what="current state").astype(np.float64)
    if s.shape != (STATE_DIM,):
        raise ShapeError(f"current state must have shape ({STATE_DIM},), got {s.shape}")
    out = np.zeros_like(v)
    for side in SIDES:
        ee = EE_SLICES[side]
        p, q = v[..., ee][..., :3], v[..., ee][..., 3:]
        ps, qs = s[ee][:3], s[ee][3:]
        qs = rotations.normalize(qs, what=f"current {side} EE quaternion")
        q = rotations.normalize(q, what=f"{side} EE quaternion")
        out[..., ee.start:ee.start + 3] = p - ps
        out[..., ee.start + 3:ee.stop] = rotations.canonical(
            rotations.multiply(rotations.conjugate(qs), q))
        hand = HAND_SLICES[side]
        out[..., hand] = v[..., hand]
    return out.astype(np.float32)


def to_absolute(relative: np.ndarray, state: np.ndarray) -> np.ndarray:
    """Inverse of :func:`to_relative`: absolute vector(s) (..., 64) from relative ones."""
    r = check_vector(relative, what="relative vector").astype(np.float64)
    s = check_vector(state, what="current state").astype(np.float64)
    if s.shape != (STATE_DIM,):
        raise ShapeError(f"current state must have shape ({STATE_DIM},), got {s.shape}")
    out = np.zeros_like(r)
    for side in SIDES:
        ee = EE_SLICES[side]
        qs = rotations.normalize(s[ee][3:], what=f"current {side} EE quaternion")
        q_rel = rotations.normalize(r[..., ee][..., 3:], what=f"relative {side} EE quaternion")
        out[..., ee.start:ee.start + 3] = r[..., ee][..., :3] + s[ee][:3]
        out[..., ee.start + 3:ee.stop] = rotations.canonical(rotations.multiply(qs, q_rel))
        hand = HAND_SLICES[side]
        out[..., hand] = r[..., hand]
    return out.astype(np.float32)
