"""ament_python package star_policy (also pip-installable into a plain virtual environment).

Each executable has two console-script names: the short one for ``ros2 run star_policy <exe>``
(installed to lib/star_policy/ by colcon) and a ``star-`` prefixed one for a plain venv's bin/.
"""
from setuptools import find_packages, setup

PACKAGE = "star_policy"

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
    description="Learning and acting: the VTLA model (cached-prefix 10-step Euler flow inference), training, evaluation and the policy node.",
    license="Apache-2.0",
    entry_points={
        "console_scripts": [
            "infer = star_policy.infer_node:main",
            "star-infer = star_policy.infer_node:main",
            "train = star_policy.training.cli:main",
            "star-train = star_policy.training.cli:main",
            "collect = star_policy.collect:main",
            "star-collect = star_policy.collect:main",
            "eval = star_policy.evaluation.cli:main",
            "star-eval = star_policy.evaluation.cli:main",
            "convert_pi05 = star_policy.convert_pi05:main",
            "star-convert-pi05 = star_policy.convert_pi05:main",
            "serve = star_policy.serve:main",
            "star-serve = star_policy.serve:main",
        ],
    },
)
