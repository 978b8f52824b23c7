"""``ros2 run star_policy infer`` (venv: ``star-infer``): VTLA policy node: turns observations into 50-step action chunks and publishes commands."""
from __future__ import annotations

from star_msgs_py.runtime import not_implemented_main

DESCRIPTION = "VTLA policy node: turns observations into 50-step action chunks and publishes commands."


def main(argv: list[str] | None = None) -> int:
    return not_implemented_main("star_policy infer", DESCRIPTION, "the model lands with issue #6; the policy node itself has no issue yet", argv)


if __name__ == "__main__":
    raise SystemExit(main())
