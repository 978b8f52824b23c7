"""The launch files in launch/ name only executables, node names and parameters that exist.

The ``launch`` package is not on PyPI, so they cannot run here: each file is read as Python
source (ast) and every ``launch_ros.actions.Node(...)`` is checked against the package's
console scripts (setup.py) and the executable's config/params file (what the node declares,
tests/test_params_files.py); every LaunchConfiguration must be a declared launch argument."""
from __future__ import annotations

import ast
import re
from pathlib import Path

import pytest

from star_msgs_py.params_files import params_file, read_params_file

ROOT = Path(__file__).resolve().parents[1]
LAUNCH_FILES = sorted((ROOT / "launch").glob("*.launch.py"))


def console_scripts(package: str) -> set[str]:
    text = (ROOT / "src" / package / "setup.py").read_text()
    return set(re.findall(r'"([\w-]+) = [\w.]+:\w+"', text))


def calls(tree: ast.AST, name: str) -> list[ast.Call]:
    return [n for n in ast.walk(tree) if isinstance(n, ast.Call)
            and getattr(n.func, "id", getattr(n.func, "attr", None)) == name]


def keyword(call: ast.Call, name: str):
    return next((k.value for k in call.keywords if k.arg == name), None)


def test_there_are_launch_files():
    assert {p.name for p in LAUNCH_FILES} >= {"sim_teleop_record.launch.py",
                                                "sim_policy.launch.py"}


@pytest.mark.parametrize("path", LAUNCH_FILES, ids=lambda p: p.name)
def test_every_node_executable_and_parameter_exists(path):
    tree = ast.parse(path.read_text())
    nodes = calls(tree, "Node")
    assert nodes, "no launch_ros Node in the file"
    for node in nodes:
        package = ast.literal_eval(keyword(node, "package"))
        executable = ast.literal_eval(keyword(node, "executable"))
        assert executable in console_scripts(package), (package, executable)
        declared_name, entries = read_params_file(params_file(executable))
        name = keyword(node, "name")
        assert name is None or ast.literal_eval(name) == declared_name
        declared = {e.name for e in entries}
        for group in keyword(node, "parameters").elts:
            for key in group.keys:
                assert ast.literal_eval(key) in declared, (executable, ast.literal_eval(key))


@pytest.mark.parametrize("path", LAUNCH_FILES, ids=lambda p: p.name)
def test_every_launch_configuration_is_a_declared_argument(path):
    tree = ast.parse(path.read_text())
    declared = {ast.literal_eval(c.args[0]) for c in calls(tree, "DeclareLaunchArgument")}
    used = {ast.literal_eval(c.args[0]) for c in calls(tree, "LaunchConfiguration")}
    assert used <= declared, used - declared
