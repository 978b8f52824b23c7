"""Command ``star-generate-description``: write the generated MJCF files into config/robot/.

``--check`` exits non-zero when a committed file differs from what the generator makes now.
"""
from __future__ import annotations

import argparse
import sys
from collections.abc import Callable
from pathlib import Path

from star_msgs_py.cli import cli_main
from star_msgs_py.contract import SIDES
from star_msgs_py.paths import config_dir

from .hand import hand_mjcf
from .hand_urdf import hand_urdf
from .robot import robot_mjcf


def generated_files() -> dict[str, Callable[[], str]]:
    """File name (in config/robot/) -> function returning its MJCF or URDF text."""
    files: dict[str, Callable[[], str]] = {
        f"star_hand_{side}.xml": (lambda side=side: hand_mjcf(side)) for side in SIDES}
    files |= {f"star_hand_{side}.urdf": (lambda side=side: hand_urdf(side)) for side in SIDES}
    files["star_robot.xml"] = robot_mjcf
    return files


@cli_main("star-generate-description")
def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(prog="star-generate-description", description=__doc__)
    parser.add_argument("--output-dir", type=Path, default=None,
                        help="where to write (default: the config/robot/ directory)")
    parser.add_argument("--check", action="store_true", help="only compare, write nothing")
    args = parser.parse_args(argv)
    out = args.output_dir or config_dir() / "robot"
    stale = []
    for name, make in generated_files().items():
        text, path = make(), out / name
        if args.check:
            if not path.is_file() or path.read_text() != text:
                stale.append(name)
        else:
            path.parent.mkdir(parents=True, exist_ok=True)
            path.write_text(text)
            print(f"wrote {path}")
    if stale:
        print(f"stale generated description files (run star-generate-description): {stale}",
              file=sys.stderr)
        return 1
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
