"""``ros2 run star_teleop record`` (venv: ``star-record``): Episode recorder: writes contract topics to rosbag2-compatible MCAP files, one per episode."""
from __future__ import annotations

from star_msgs_py.runtime import not_implemented_main

DESCRIPTION = "Episode recorder: writes contract topics to rosbag2-compatible MCAP files, one per episode."


def main(argv: list[str] | None = None) -> int:
    return not_implemented_main("star_teleop record", DESCRIPTION, "the recorder lands with issue #5 (MCAP recorder)", argv)


if __name__ == "__main__":
    raise SystemExit(main())
