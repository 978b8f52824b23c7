"""Taxel layout (config/taxels.yaml) -> tactile image and contact-gate mask (docs/contract.md).

Pure numpy: every mapping is a precomputed index array, so an image or a gate is one scatter,
batched over any leading dimensions.
"""
from __future__ import annotations

from dataclasses import dataclass
from functools import lru_cache
from pathlib import Path

import numpy as np
import yaml

from .contract import TAXELS_PER_HAND
from .errors import NonFiniteError, ShapeError
from .paths import config_path


@dataclass(frozen=True)
class Region:
    """A rectangular taxel pad: ``rows x cols`` taxels on ``link`` at grid cell ``cell``."""

    name: str
    link: str
    rows: int
    cols: int
    pitch_m: tuple[float, float]
    cell: tuple[int, int]

    @property
    def count(self) -> int:
        return self.rows * self.cols


@dataclass(frozen=True)
class SensorModel:
    """Piezoresistive sensor parameters (newtons)."""

    contact_threshold_n: float
    dead_zone_n: float
    saturation_n: float
    noise_std_n: float


class TaxelLayout:
    """The canonical taxel order and its tactile-image placement for one hand."""

    def __init__(self, regions: list[Region], sensor: SensorModel, *, image_size: int = 224,
                 patch_size: int = 16, cell_px: int = 8):
        self.regions = list(regions)
        self.sensor = sensor
        self.image_size = image_size
        self.patch_size = patch_size
        self.cell_px = cell_px
        if image_size % patch_size or patch_size % cell_px:
            raise ShapeError(f"need image_size % patch_size == 0 and patch_size % cell_px == 0, "
                             f"got {image_size}, {patch_size}, {cell_px}")
        self.patches_per_side = image_size // patch_size
        self.num_patches = self.patches_per_side ** 2

        cells, region_index, names = [], [], []
        for k, region in enumerate(self.regions):
            rr, cc = np.meshgrid(np.arange(region.rows), np.arange(region.cols), indexing="ij")
            cells.append(np.stack([rr.ravel() + region.cell[0], cc.ravel() + region.cell[1]], -1))
            region_index += [k] * region.count
            names += [f"{region.name}_r{r}c{c}" for r, c in zip(rr.ravel(), cc.ravel())]
        self.taxel_cell = np.concatenate(cells).astype(np.int64)          # (N, 2) grid cell
        self.taxel_region = np.asarray(region_index, dtype=np.int64)       # (N,) region index
        self.taxel_names: list[str] = names
        self.num_taxels = len(self.taxel_cell)
        if self.num_taxels != TAXELS_PER_HAND:
            raise ShapeError(f"taxel layout has {self.num_taxels} taxels, contract says "
                             f"{TAXELS_PER_HAND}")
        grid = image_size // cell_px
        if self.taxel_cell.min() < 0 or self.taxel_cell.max() >= grid:
            raise ShapeError(f"a taxel cell lies outside the {grid}x{grid} grid")
        flat_cells = self.taxel_cell[:, 0] * grid + self.taxel_cell[:, 1]
        if len(np.unique(flat_cells)) != self.num_taxels:
            raise ShapeError("two taxels share a grid cell; regions overlap")

        top_left = self.taxel_cell * cell_px                               # (N, 2) pixel
        dy, dx = np.meshgrid(np.arange(cell_px), np.arange(cell_px), indexing="ij")
        rows = top_left[:, 0:1] + dy.ravel()[None]
        cols = top_left[:, 1:2] + dx.ravel()[None]
        self.taxel_pixels = (rows * image_size + cols).astype(np.int64)    # (N, cell_px**2) flat
        self.taxel_pixel = top_left                                        # (N, 2) top-left px
        patch_rc = top_left // patch_size
        self.taxel_patch = (patch_rc[:, 0] * self.patches_per_side + patch_rc[:, 1]).astype(np.int64)
        presence = np.zeros(image_size * image_size, dtype=np.float32)
        presence[self.taxel_pixels.ravel()] = 1.0
        self.presence = presence.reshape(image_size, image_size)
        self.patches_with_taxels = np.unique(self.taxel_patch)

    # -- construction -------------------------------------------------------------------------
    @classmethod
    def from_yaml(cls, path: str | Path | None = None) -> "TaxelLayout":
        """Load a layout file (default: config/taxels.yaml)."""
        path = Path(path) if path is not None else config_path("taxels.yaml")
        with open(path, encoding="utf-8") as handle:
            doc = yaml.safe_load(handle)
        try:
            regions = [Region(name=str(r["name"]), link=str(r["link"]), rows=int(r["rows"]),
                              cols=int(r["cols"]), pitch_m=tuple(float(p) for p in r["pitch_m"]),
                              cell=tuple(int(c) for c in r["cell"])) for r in doc["regions"]]
            sensor = SensorModel(**{k: float(v) for k, v in doc["sensor"].items()})
        except (KeyError, TypeError) as exc:
            raise ShapeError(f"{path}: malformed taxel layout ({exc})") from exc
        return cls(regions, sensor, image_size=int(doc.get("image_size", 224)),
                   patch_size=int(doc.get("patch_size", 16)), cell_px=int(doc.get("cell_px", 8)))

    # -- queries ------------------------------------------------------------------------------
    def region_slice(self, name: str) -> slice:
        """Taxel index range of a region in canonical order."""
        start = 0
        for region in self.regions:
            if region.name == name:
                return slice(start, start + region.count)
            start += region.count
        raise KeyError(f"no taxel region {name!r}; known: {[r.name for r in self.regions]}")

    def _forces(self, forces: np.ndarray) -> np.ndarray:
        f = np.asarray(forces, dtype=np.float32)
        if f.shape[-1:] != (self.num_taxels,):
            raise ShapeError(f"forces must end in dimension {self.num_taxels}, got shape {f.shape}")
        if not np.all(np.isfinite(f)):
            raise NonFiniteError("tactile forces hold NaN or inf")
        return f

    def contact(self, forces: np.ndarray, threshold: float | None = None) -> np.ndarray:
        """Per-taxel contact flags (..., N): force above the sensor's contact threshold."""
        thr = self.sensor.contact_threshold_n if threshold is None else threshold
        return self._forces(forces) > thr

    def tactile_image(self, forces: np.ndarray, threshold: float | None = None) -> np.ndarray:
        """Tactile image(s) (..., 224, 224, 3) float32 from forces (..., N) in newtons."""
        f = self._forces(forces)
        lead = f.shape[:-1]
        flat = f.reshape(-1, self.num_taxels)
        contact = self.contact(flat, threshold).astype(np.float32)
        px = self.image_size * self.image_size
        image = np.zeros((flat.shape[0], px, 3), dtype=np.float32)
        image[:, :, 0] = self.presence.reshape(-1)
        idx = self.taxel_pixels.ravel()
        per_px = self.taxel_pixels.shape[1]
        image[:, idx, 1] = np.repeat(contact, per_px, axis=1)
        image[:, idx, 2] = np.repeat(flat, per_px, axis=1)
        return image.reshape(*lead, self.image_size, self.image_size, 3)

    def forces_from_image(self, image: np.ndarray) -> np.ndarray:
        """Read the (..., N) forces back from channel 2 of tactile image(s)."""
        img = np.asarray(image)
        if img.shape[-3:] != (self.image_size, self.image_size, 3):
            raise ShapeError(f"tactile image must end in ({self.image_size}, {self.image_size}, 3), "
                             f"got {img.shape}")
        flat = img.reshape(*img.shape[:-3], -1, 3)[..., 2]
        return flat[..., self.taxel_pixels[:, 0]].astype(np.float32)

    def contact_gate(self, forces: np.ndarray, threshold: float | None = None) -> np.ndarray:
        """Patch contact gate (..., 196) bool: a patch is active when any taxel in it is in contact."""
        contact = self.contact(forces, threshold)
        lead = contact.shape[:-1]
        flat = contact.reshape(-1, self.num_taxels)
        counts = np.zeros((flat.shape[0], self.num_patches), dtype=np.int32)
        rows, taxels = np.nonzero(flat)
        np.add.at(counts, (rows, self.taxel_patch[taxels]), 1)
        return (counts > 0).reshape(*lead, self.num_patches)

    def gate_from_image(self, image: np.ndarray) -> np.ndarray:
        """Patch contact gate (..., 196) from tactile image(s), read off their contact channel 1."""
        img = np.asarray(image)
        if img.shape[-3:] != (self.image_size, self.image_size, 3):
            raise ShapeError(f"tactile image must end in ({self.image_size}, {self.image_size}, 3), "
                             f"got {img.shape}")
        g, p = self.patches_per_side, self.patch_size
        contact = img[..., 1].reshape(*img.shape[:-3], g, p, g, p)
        return (contact.max(axis=(-3, -1)) > 0.5).reshape(*img.shape[:-3], g * g)


@lru_cache(maxsize=4)
def default_layout() -> TaxelLayout:
    """The project's taxel layout (config/taxels.yaml), loaded once."""
    return TaxelLayout.from_yaml()
