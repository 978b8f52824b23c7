"""Scripted experts for the simulated tasks (no ROS); see :mod:`.script` for how a script plays."""
from .legacy_pick import (NoExpertError, ScriptedPlan, Waypoint, load_expert_config,  # noqa: F401
                          plan_episode)
