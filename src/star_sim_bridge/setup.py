"""ament_python package star_sim_bridge (also pip-installable into a plain virtual environment).

Each executable has two console-script names: the short one for ``ros2 run star_sim_bridge <exe>``
(installed to lib/star_sim_bridge/ by colcon) and a ``star-`` prefixed one for a plain venv's bin/.
"""
from setuptools import find_packages, setup

PACKAGE = "star_sim_bridge"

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
    description="MuJoCo model of the STAR robot and its tasks, and a node that publishes the real robot's topics and obeys its commands.",
    license="Apache-2.0",
    entry_points={
        "console_scripts": [
            "sim = star_sim_bridge.sim_node:main",
            "star-sim = star_sim_bridge.sim_node:main",
            "generate_description = star_sim_bridge.description.generate:main",
            "star-generate-description = star_sim_bridge.description.generate:main",
            "expert = star_sim_bridge.expert_node:main",
            "star-expert = star_sim_bridge.expert_node:main",
        ],
    },
)
