"""A tracked 21-keypoint hand skeleton -> the retargeter's input (fingertip poses, wrist frame).

Vision hand trackers (MediaPipe Hands, and most others) give 21 joint positions per frame in
the MediaPipe/MANO order: wrist, then per finger (thumb, index, middle, ring, little) four
points from the base to the tip. The retargeter wants what the skeleton glove gives: fingertip
positions (5, 3) and fingertip frames (5, 3, 3) in the wrist frame (x out of the palm, y towards
the thumb, z towards the middle finger; ``glove/model.py``). A fingertip frame's z runs along
the distal segment and its x (the pad normal) points where the finger bends the tip, i.e.
away from its proximal segment (the distal joint alone often bends too little to tell: the
middle finger's median 8 deg on the shipped recording, against 31 deg from the proximal); for a
finger held straight that direction is undefined, so it blends towards the palm normal (the
thumb: towards the index knuckle, which its pad faces).
"""
from __future__ import annotations

from pathlib import Path

import numpy as np

from star_msgs_py.errors import ShapeError, require_finite
from star_msgs_py.paths import config_path

NUM_KEYPOINTS = 21
WRIST, INDEX_MCP, MIDDLE_MCP = 0, 5, 9
TIPS = (4, 8, 12, 16, 20)            # thumb, index, middle, ring, little (retarget FINGERS order)
STRAIGHT_BLEND = 0.2                 # weight of the fallback pad direction (a bend of ~12 deg)
RECORDED = ("motions", "mediapipe_right_hand.npz")


def wrist_frame(keypoints: np.ndarray, side: str) -> np.ndarray:
    """The hand's keypoints (21, 3) in any frame -> the same in the wrist frame (21, 3).

    z: wrist towards the middle knuckle; y: towards the index knuckle (the thumb side) for a
    right hand, away from it for a left one (the glove frames mirror each other); x = y x z.
    """
    points = _checked(keypoints)
    z = _unit(points[MIDDLE_MCP] - points[WRIST])
    towards_index = points[INDEX_MCP] - points[MIDDLE_MCP]
    y = _unit(towards_index - (towards_index @ z) * z) * (1.0 if side == "right" else -1.0)
    rotation = np.stack([np.cross(y, z), y, z], axis=1)       # columns: wrist axes
    return (points - points[WRIST]) @ rotation


def fingertip_poses(keypoints: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Keypoints (21, 3) in the wrist frame -> fingertip positions (5, 3) and frames (5, 3, 3)."""
    points = _checked(keypoints)
    positions = points[list(TIPS)].copy()
    rotations = np.empty((len(TIPS), 3, 3))
    palm_normal = np.array([1.0, 0.0, 0.0])
    for f, tip in enumerate(TIPS):
        z = _unit(points[tip] - points[tip - 1])
        proximal = _unit(points[tip - 2] - points[tip - 3])
        bend = z - proximal                                # where the finger turned the tip
        fallback = points[INDEX_MCP] - points[tip] if f == 0 else palm_normal
        x = _perpendicular(bend, z) + STRAIGHT_BLEND * _unit(_perpendicular(fallback, z))
        x = _unit(_perpendicular(x, z))
        rotations[f] = np.stack([x, np.cross(z, x), z], axis=1)
    return positions, rotations


def load_recorded(path: Path | None = None) -> tuple[np.ndarray, float]:
    """The shipped recording of a real right hand (``config/motions/README.md``): keypoints
    (frames, 21, 3) in its wrist frame, and the frame rate in Hz."""
    with np.load(path or config_path(*RECORDED)) as data:
        return data["keypoints"].astype(np.float64), float(data["rate_hz"])


def recorded_frames(side: str = "right", path: Path | None = None
                    ) -> tuple[list[tuple[np.ndarray, np.ndarray]], float]:
    """The recording as the retargeter's per-frame input of ``side``: [(positions, rotations)],
    rate in Hz. For the left hand the right hand is mirrored (y -> -y: the glove's left wrist
    frame mirrors the right's)."""
    keypoints, rate = load_recorded(path)
    if side == "left":
        keypoints = keypoints * [1.0, -1.0, 1.0]
    return [fingertip_poses(k) for k in keypoints], rate


def _perpendicular(v: np.ndarray, axis: np.ndarray) -> np.ndarray:
    return v - (v @ axis) * axis


def _unit(v: np.ndarray) -> np.ndarray:
    norm = np.linalg.norm(v)
    if not norm > 1e-9:
        raise ValueError("degenerate hand keypoints: two that define a direction coincide")
    return v / norm


def _checked(keypoints: np.ndarray) -> np.ndarray:
    points = np.asarray(keypoints, dtype=np.float64)
    if points.shape != (NUM_KEYPOINTS, 3):
        raise ShapeError(f"hand keypoints must have shape ({NUM_KEYPOINTS}, 3), got {points.shape}")
    require_finite(points, "hand keypoints")
    return points
