"""``ros2 run star_sim_bridge sim`` (venv: ``star-sim``): MuJoCo simulation of the STAR robot publishing every contract topic."""
from __future__ import annotations

from star_msgs_py.runtime import not_implemented_main

DESCRIPTION = "MuJoCo simulation of the STAR robot publishing every contract topic."


def main(argv: list[str] | None = None) -> int:
    return not_implemented_main("star_sim_bridge sim", DESCRIPTION, "the MuJoCo robot and sim bridge land with issue #3 (sim bridge)", argv)


if __name__ == "__main__":
    raise SystemExit(main())
