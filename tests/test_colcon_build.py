"""colcon builds the four ament_python packages and installs every executable for ``ros2 run``."""
import os
import re
import shutil
import subprocess
import sys
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parent.parent
PACKAGES = ["star_msgs_py", "star_teleop", "star_sim_bridge", "star_policy"]


def ros2_run_executables(package: str) -> list[str]:
    """Short console-script names (the ``ros2 run`` ones) declared in a package's setup.py."""
    text = (ROOT / "src" / package / "setup.py").read_text()
    return re.findall(r'"([a-z_][a-z0-9_]*) = [\w.]+:\w+"', text)


@pytest.mark.slow
def test_colcon_build_installs_every_executable(tmp_path):
    colcon = shutil.which("colcon", path=str(Path(sys.executable).parent)) or shutil.which("colcon")
    assert colcon, "colcon (colcon-common-extensions) must be installed in the venv"
    env = dict(os.environ, PYTHONDONTWRITEBYTECODE="1")
    build = subprocess.run(
        [colcon, "--log-base", str(tmp_path / "log"), "build", "--base-paths", str(ROOT / "src"),
         "--build-base", str(tmp_path / "build"), "--install-base", str(tmp_path / "install"),
         "--event-handlers", "console_cohesion-", "summary+"],
        cwd=tmp_path, env=env, capture_output=True, text=True, timeout=600)
    assert build.returncode == 0, build.stdout[-4000:] + build.stderr[-4000:]
    for package in PACKAGES:
        assert (tmp_path / "install" / package / "share" / package / "package.xml").is_file()
    assert (tmp_path / "install/star_msgs_py/share/star_msgs_py/config/taxels.yaml").is_file()
    executables = {p: ros2_run_executables(p) for p in PACKAGES}
    assert executables["star_policy"] == ["infer"] or "infer" in executables["star_policy"]
    assert {"glove", "record"} <= set(executables["star_teleop"])
    assert "sim" in executables["star_sim_bridge"]
    for package, names in executables.items():
        for name in names:
            exe = tmp_path / "install" / package / "lib" / package / name
            assert exe.is_file() and os.access(exe, os.X_OK), f"{exe} missing"
            # Run it the way a Jazzy user does after `source install/setup.bash`, from the
            # installed copy (not the venv's editable one).
            run = subprocess.run(
                ["bash", "-c", f"source {tmp_path}/install/setup.bash && {exe} --help && "
                               f"python -c 'import {package}; print({package}.__file__)'"],
                cwd=tmp_path, env=env, capture_output=True, text=True, timeout=120)
            assert run.returncode == 0, f"{package} {name} --help failed:\n{run.stderr[-3000:]}"
            assert "usage" in run.stdout.lower(), run.stdout
            assert str(tmp_path / "install") in run.stdout.splitlines()[-1]
