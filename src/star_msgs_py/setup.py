"""ament_python package star_msgs_py (also pip-installable into a plain virtual environment)."""
import os
from pathlib import Path

from setuptools import find_packages, setup

PACKAGE = "star_msgs_py"
HERE = Path(__file__).resolve().parent
CONFIG = HERE.parent.parent / "config"


def config_data_files() -> list[tuple[str, list[str]]]:
    """Install the repository's config/ tree under share/star_msgs_py/config (colcon installs)."""
    entries: dict[str, list[str]] = {}
    for path in sorted(CONFIG.rglob("*")):
        if path.is_file():
            target = Path("share", PACKAGE, "config", path.parent.relative_to(CONFIG))
            entries.setdefault(str(target), []).append(os.path.relpath(path, HERE))
    return sorted(entries.items())


setup(
    name=PACKAGE,
    version="0.1.0",
    packages=find_packages(exclude=["test"]),
    data_files=[
        ("share/ament_index/resource_index/packages", [f"resource/{PACKAGE}"]),
        (f"share/{PACKAGE}", ["package.xml"]),
        *config_data_files(),
    ],
    install_requires=["setuptools"],
    zip_safe=True,
    maintainer="STAR robot stack team",
    maintainer_email="star@example.org",
    description="The STAR interface contract in code.",
    license="Apache-2.0",
    entry_points={
        "console_scripts": [
            "draw_taxel_layout = star_msgs_py.draw_layout:main",
            "star-draw-taxel-layout = star_msgs_py.draw_layout:main",
        ],
    },
)
