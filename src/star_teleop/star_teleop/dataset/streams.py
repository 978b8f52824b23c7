"""The streams a training frame is built from: contract topic keys and what each one feeds.

State  = [left/right EE pose from */ee_pose | left/right hand joints from /joint_states];
action = [left/right EE target from */ee_command | hand targets from */joint_command];
plus the three cameras, both hands' tactile clouds and the instruction.
"""
from __future__ import annotations

from star_msgs_py.contract import CAMERAS, SIDES

CAMERA_STREAMS = {f"{camera}/image": camera for camera in CAMERAS}
TACTILE_STREAMS = {f"{side}_hand/tactile": side for side in SIDES}
STATE_POSE_STREAMS = {f"{side}_arm/ee_pose": side for side in SIDES}
JOINT_STATE_STREAM = "joint_states"
ACTION_POSE_STREAMS = {f"{side}_arm/ee_command": side for side in SIDES}
ACTION_HAND_STREAMS = {f"{side}_hand/joint_command": side for side in SIDES}
INSTRUCTION_STREAM = "instruction"

STREAMS: tuple[str, ...] = (*CAMERA_STREAMS, *TACTILE_STREAMS, JOINT_STATE_STREAM,
                            *STATE_POSE_STREAMS, *ACTION_POSE_STREAMS, *ACTION_HAND_STREAMS,
                            INSTRUCTION_STREAM)
"""Contract keys of every stream an exported frame uses."""

LATCHED_STREAMS = frozenset({INSTRUCTION_STREAM})
"""Streams that hold until replaced: they do not bound the episode's tick range."""

PHASE_STREAMS = frozenset({*CAMERA_STREAMS, *TACTILE_STREAMS, *STATE_POSE_STREAMS})
"""Observation streams sampled at the control rate (together, in the sim): the ticks sit half a
period off their common phase (``alignment.tick_times``)."""

EPISODE_STATUS = "episode/status"
"""The sim's episode status (task, seed, episode start, subtasks), when recorded: episode
attributes, not a frame stream."""
