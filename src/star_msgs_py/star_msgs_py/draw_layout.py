"""Command ``star-draw-taxel-layout``: draw both hands' taxel layout (tactile-image placement,
regions, ViT patch grid, canonical index of each region's first taxel) to a PNG."""
from __future__ import annotations

import argparse
import colorsys
from pathlib import Path

import cv2
import numpy as np

from .cli import cli_main
from .contract import SIDES
from .taxels import TaxelLayout


def render_layout(layout: TaxelLayout, side: str, scale: int = 3) -> np.ndarray:
    """A BGR picture of one hand's tactile image layout, ``scale`` screen pixels per image pixel;
    each region is labelled with the canonical index of its first taxel and listed in a legend."""
    size = layout.image_size * scale
    legend_rows = (len(layout.regions) + 2) // 3
    canvas = np.full((size + 40 + 18 * legend_rows + 8, size, 3), 255, dtype=np.uint8)
    panel = canvas[40:40 + size]
    colors = [tuple(int(255 * c) for c in colorsys.hsv_to_rgb(k / len(layout.regions), 0.55, 0.95))[::-1]
              for k in range(len(layout.regions))]
    cell = layout.cell_px * scale
    for taxel, (row, col) in enumerate(layout.taxel_cell):
        y, x = row * cell, col * cell
        cv2.rectangle(panel, (x + 1, y + 1), (x + cell - 2, y + cell - 2),
                      colors[layout.taxel_region[taxel]], -1)
    patch = layout.patch_size * scale
    for k in range(layout.patches_per_side + 1):
        cv2.line(panel, (k * patch, 0), (k * patch, size), (200, 200, 200), 1)
        cv2.line(panel, (0, k * patch), (size, k * patch), (200, 200, 200), 1)
    start = 0
    font = cv2.FONT_HERSHEY_PLAIN
    for k, region in enumerate(layout.regions):
        y, x = region.cell[0] * cell, region.cell[1] * cell
        cv2.rectangle(panel, (x, y), (x + region.cols * cell, y + region.rows * cell), (60, 60, 60), 1)
        cv2.putText(panel, str(start), (x + 3, y + 14), font, 0.9, (0, 0, 0), 1, cv2.LINE_AA)
        lx, ly = 8 + (k % 3) * (size // 3), 40 + size + 16 + 18 * (k // 3)
        cv2.rectangle(canvas, (lx, ly - 10), (lx + 10, ly), colors[k], -1)
        cv2.putText(canvas, f"{region.name} {start}-{start + region.count - 1}", (lx + 14, ly),
                    font, 0.9, (0, 0, 0), 1, cv2.LINE_AA)
        start += region.count
    title = (f"{side} hand: {layout.num_taxels} taxels, {len(layout.patches_with_taxels)}/"
             f"{layout.num_patches} patches hold taxels")
    cv2.putText(canvas, title, (8, 26), cv2.FONT_HERSHEY_SIMPLEX, 0.6, (0, 0, 0), 1, cv2.LINE_AA)
    return canvas


@cli_main("star-draw-taxel-layout")
def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(prog="star-draw-taxel-layout", description=__doc__)
    parser.add_argument("--layout", type=Path, default=None,
                        help="taxel layout YAML (default: config/taxels.yaml)")
    parser.add_argument("--output", type=Path, default=Path("taxel_layout.png"))
    parser.add_argument("--scale", type=int, default=3, help="screen pixels per image pixel")
    args = parser.parse_args(argv)
    layout = TaxelLayout.from_yaml(args.layout)
    panels = [render_layout(layout, side, args.scale) for side in SIDES]
    gap = np.full((panels[0].shape[0], 20, 3), 255, dtype=np.uint8)
    picture = np.concatenate([panels[0], gap, panels[1]], axis=1)
    args.output.parent.mkdir(parents=True, exist_ok=True)
    if not cv2.imwrite(str(args.output), picture):
        raise SystemExit(f"could not write {args.output}")
    print(f"wrote {args.output} ({picture.shape[1]}x{picture.shape[0]})")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
