"""ament_python package star_teleop (also pip-installable into a plain virtual environment).

Each executable has two console-script names: the short one for ``ros2 run star_teleop <exe>``
(installed to lib/star_teleop/ by colcon) and a ``star-`` prefixed one for a plain venv's bin/.
"""
from setuptools import find_packages, setup

PACKAGE = "star_teleop"

setup(
    name=PACKAGE,
    version="0.1.0",
    packages=find_packages(exclude=["test"]),
    data_files=[
        ("share/ament_index/resource_index/packages", [f"resource/{PACKAGE}"]),
        (f"share/{PACKAGE}", ["package.xml"]),
    ],
    install_requires=["setuptools"],
    zip_safe=True,
    maintainer="STAR robot stack team",
    maintainer_email="star@example.org",
    description="Data collection: skeleton-glove and tracker teleoperation (glove FK, orientation-aware DexPilot retargeting), the MCAP recorder and the 30 Hz dataset export. No PyTorch.",
    license="Apache-2.0",
    entry_points={
        "console_scripts": [
            "glove = star_teleop.glove_node:main",
            "star-glove = star_teleop.glove_node:main",
            "replay = star_teleop.replay_node:main",
            "star-replay = star_teleop.replay_node:main",
            "record = star_teleop.record_node:main",
            "star-record = star_teleop.record_node:main",
            "recover = star_teleop.recording.recover:main",
            "star-recover = star_teleop.recording.recover:main",
            "export = star_teleop.dataset.export:main",
            "star-export = star_teleop.dataset.export:main",
            "ops = star_teleop.ops.cli:main",
            "star-ops = star_teleop.ops.cli:main",
        ],
    },
)
