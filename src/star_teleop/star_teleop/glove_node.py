"""``ros2 run star_teleop glove`` (venv: ``star-glove``): Glove + tracker teleoperation node: retargets both hands and publishes hand joint commands and arm end-effector commands."""
from __future__ import annotations

from star_msgs_py.runtime import not_implemented_main

DESCRIPTION = "Glove + tracker teleoperation node: retargets both hands and publishes hand joint commands and arm end-effector commands."


def main(argv: list[str] | None = None) -> int:
    return not_implemented_main("star_teleop glove", DESCRIPTION, "retargeting and the glove node land with issue #4 (glove teleoperation)", argv)


if __name__ == "__main__":
    raise SystemExit(main())
