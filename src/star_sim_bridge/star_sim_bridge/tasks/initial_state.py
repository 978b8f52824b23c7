"""Seeded initial object poses of a task: the same (task, seed) always gives the same scene."""
from __future__ import annotations

import numpy as np

from star_msgs_py import rotations

from .spec import TaskSpec


def object_poses(spec: TaskSpec, seed: int) -> dict[str, tuple[np.ndarray, np.ndarray]]:
    """Object name -> (position (3,) with z above the table top, quaternion (4,) MJCF w x y z).

    First the ``permute`` group trades places, then every object gets its own offsets drawn
    uniformly from its ``randomize`` ranges (x, y in metres, yaw in radians about the vertical).
    """
    rng = np.random.default_rng(seed)
    nominal = {o["name"]: np.asarray(o["pos"], dtype=float) for o in spec.objects}
    if spec.permute:
        places = [nominal[name].copy() for name in spec.permute]
        for name, k in zip(spec.permute, rng.permutation(len(places))):
            nominal[name] = places[k]
    poses = {}
    for obj in spec.objects:
        ranges = obj.get("randomize", {})
        offset = {axis: rng.uniform(*ranges[axis]) if axis in ranges else 0.0
                  for axis in ("x", "y", "yaw")}
        position = nominal[obj["name"]] + [offset["x"], offset["y"], 0.0]
        w, x, y, z = np.asarray(obj.get("quat", [1.0, 0.0, 0.0, 0.0]), dtype=float)
        yaw = np.array([0.0, 0.0, np.sin(offset["yaw"] / 2), np.cos(offset["yaw"] / 2)])
        qx, qy, qz, qw = rotations.multiply(yaw, rotations.normalize([x, y, z, w]))
        poses[obj["name"]] = (position, np.array([qw, qx, qy, qz]))
    return poses
