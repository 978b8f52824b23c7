"""Collision classes of the generated MJCF (contype / conaffinity bit masks).

MuJoCo collides two geoms when ``(contype1 & conaffinity2) or (contype2 & conaffinity1)``.
The robot never collides with itself or the floor (its base slides on planar joints), only with
the objects and furniture of a task; objects collide with everything.
"""
from __future__ import annotations

_OBJECT_BIT, _ROBOT_BIT, _FLOOR_BIT = 1, 2, 4

ROBOT = {"contype": str(_ROBOT_BIT), "conaffinity": "0"}
"""Robot links and taxels: touch objects, never each other."""

OBJECT = {"contype": str(_OBJECT_BIT), "conaffinity": str(_OBJECT_BIT | _ROBOT_BIT | _FLOOR_BIT)}
"""Task objects and furniture: touch the robot, each other and the floor."""

FLOOR = {"contype": str(_FLOOR_BIT), "conaffinity": "0"}
"""The ground plane: touched by objects only."""

VISUAL = {"contype": "0", "conaffinity": "0"}
"""Drawn, never collides (tactile pad skins, wheels, table legs, markers)."""
