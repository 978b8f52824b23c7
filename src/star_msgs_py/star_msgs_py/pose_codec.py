"""geometry_msgs codecs: PoseStamped <-> 7-vector ``[x, y, z, qx, qy, qz, qw]`` (quaternion
normalized), PoseArray <-> (N, 7) and Twist <-> 6-vector."""
from __future__ import annotations

import numpy as np
from geometry_msgs.msg import PoseArray, PoseStamped, Twist

from . import rotations
from .errors import ShapeError, require_finite
from .stamps import ns_to_stamp


def encode_pose(pose: np.ndarray, *, stamp_ns: int = 0, frame_id: str = "") -> PoseStamped:
    """A PoseStamped from a 7-vector; the quaternion is normalized, NaN/zero-norm raises."""
    v = np.asarray(pose, dtype=np.float64)
    if v.shape != (7,):
        raise ShapeError(f"pose must have shape (7,) = xyz + quaternion xyzw, got {v.shape}")
    require_finite(v, "pose")
    q = rotations.normalize(v[3:], what="pose quaternion")
    msg = PoseStamped()
    msg.header.stamp = ns_to_stamp(stamp_ns)
    msg.header.frame_id = frame_id
    msg.pose.position.x, msg.pose.position.y, msg.pose.position.z = (float(c) for c in v[:3])
    o = msg.pose.orientation
    o.x, o.y, o.z, o.w = (float(c) for c in q)
    return msg


def decode_pose(msg: PoseStamped) -> np.ndarray:
    """The (7,) float64 pose of a PoseStamped, quaternion normalized; NaN/zero-norm raises."""
    p, o = msg.pose.position, msg.pose.orientation
    v = np.array([p.x, p.y, p.z, o.x, o.y, o.z, o.w], dtype=np.float64)
    require_finite(v, "PoseStamped")
    v[3:] = rotations.normalize(v[3:], what="PoseStamped orientation")
    return v


def encode_pose_array(poses: np.ndarray, *, stamp_ns: int = 0, frame_id: str = "") -> PoseArray:
    """A PoseArray from (N, 7) poses; each quaternion normalized, NaN/zero-norm raises."""
    rows = np.asarray(poses, dtype=np.float64).reshape(-1, 7)
    msg = PoseArray()
    msg.header.stamp = ns_to_stamp(stamp_ns)
    msg.header.frame_id = frame_id
    for row in rows:
        stamped = encode_pose(row)
        msg.poses.append(stamped.pose)
    return msg


def decode_pose_array(msg: PoseArray) -> np.ndarray:
    """The (N, 7) float64 poses of a PoseArray, quaternions normalized; NaN/zero-norm raises."""
    out = np.empty((len(msg.poses), 7))
    for k, pose in enumerate(msg.poses):
        wrapped = PoseStamped()
        wrapped.pose = pose
        out[k] = decode_pose(wrapped)
    return out


def decode_twist(msg: Twist) -> np.ndarray:
    """The (6,) ``[vx, vy, vz, wx, wy, wz]`` of a geometry_msgs/Twist; NaN/inf raises."""
    v = np.array([msg.linear.x, msg.linear.y, msg.linear.z,
                  msg.angular.x, msg.angular.y, msg.angular.z], dtype=np.float64)
    require_finite(v, "Twist")
    return v


def encode_twist(twist: np.ndarray) -> Twist:
    """A geometry_msgs/Twist from ``[vx, vy, vz, wx, wy, wz]``."""
    v = np.asarray(twist, dtype=np.float64)
    if v.shape != (6,):
        raise ShapeError(f"twist must have shape (6,), got {v.shape}")
    require_finite(v, "twist")
    msg = Twist()
    msg.linear.x, msg.linear.y, msg.linear.z = (float(c) for c in v[:3])
    msg.angular.x, msg.angular.y, msg.angular.z = (float(c) for c in v[3:])
    return msg
