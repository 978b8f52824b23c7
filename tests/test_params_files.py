"""config/params/<executable>.yaml: every parameter a node declares, with its default, in the
ros__parameters form; a node started with --params-file uses it; --help lists it."""
from __future__ import annotations

import importlib.util
import subprocess
import sys
from pathlib import Path

import pytest
import rclpy
import yaml
from rclpy.signals import SignalHandlerOptions

from policy_fixtures import tiny_checkpoint
from star_msgs_py.params_files import params_file, read_params_file

ROOT = Path(__file__).resolve().parents[1]
EXECUTABLES = ["sim", "glove", "replay", "record", "infer", "expert"]
# One parameter per node changed in a copy of its file (and what a node needs to start).
CHANGED = {"sim": ("seed", 7), "glove": ("engaged", True), "replay": ("duration_s", 3.0),
           "record": ("task", "from_the_file"), "infer": ("replan_steps", 5),
           "expert": ("hold_s", 2.5)}
NEEDED = {"replay": {"motion": "session", "delay_s": 3600.0}}


def _write_params_module():
    spec = importlib.util.spec_from_file_location("write_params", ROOT / "scripts" /
                                                  "write_params.py")
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    return module


def test_the_files_are_what_the_nodes_declare():
    assert _write_params_module().main(["--check"]) == 0


def _build(exe: str, context):
    if exe == "sim":
        from star_sim_bridge.sim_node import SimNode
        return SimNode(context=context)
    if exe == "glove":
        from star_teleop.glove_node import GloveTeleopNode
        return GloveTeleopNode(context=context)
    if exe == "replay":
        from star_teleop.replay_node import ReplayNode
        return ReplayNode(context=context)
    if exe == "record":
        from star_teleop.record_node import RecorderNode
        return RecorderNode(context=context)
    if exe == "infer":
        from star_policy.infer_node import PolicyNode
        return PolicyNode(context=context)
    from star_sim_bridge.expert_node import ExpertNode
    return ExpertNode(context=context)


@pytest.mark.parametrize("exe", EXECUTABLES)
def test_a_node_started_with_its_params_file_uses_it(exe, tmp_path):
    node_name, entries = read_params_file(params_file(exe))
    doc = yaml.safe_load(params_file(exe).read_text())
    name, value = CHANGED[exe]
    doc[node_name]["ros__parameters"].update({name: value, **NEEDED.get(exe, {})})
    copy = tmp_path / f"{exe}.yaml"
    copy.write_text(yaml.safe_dump(doc))
    args = ["--ros-args", "--params-file", str(copy)]
    if exe == "infer":
        args += ["-p", f"checkpoint:={tiny_checkpoint(tmp_path / 'ckpt')}"]
    context = rclpy.Context()
    rclpy.init(context=context, args=args, signal_handler_options=SignalHandlerOptions.NO)
    node = _build(exe, context)
    try:
        assert node.get_name() == node_name
        assert node.get_parameter(name).value == value
        assert all(node.has_parameter(e.name) for e in entries)
    finally:
        node.destroy_node()
        context.try_shutdown()


def test_help_lists_the_parameters_with_their_meaning():
    out = subprocess.run([str(Path(sys.executable).parent / "star-record"), "--help"],
                         capture_output=True, text=True, timeout=120).stdout
    line = next(l for l in out.splitlines() if l.strip().startswith("max_clock_offset_s"))
    assert "300.0" in line and "refuse a start" in line
    assert "--params-file" in out and "compression" in out
