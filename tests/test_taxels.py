"""Taxel layout -> tactile image and contact gate; the layout drawing command."""
import numpy as np
import pytest

from star_msgs_py import draw_layout
from star_msgs_py.errors import NonFiniteError, ShapeError
from star_msgs_py.taxels import Region, TaxelLayout, default_layout


@pytest.fixture(scope="module")
def layout():
    return default_layout()


def test_layout_is_268_taxels_each_in_one_patch(layout):
    assert layout.num_taxels == 268 and layout.num_patches == 196
    assert sum(r.count for r in layout.regions) == 268
    # Every taxel's pixel block lies inside its own patch.
    rows, cols = np.divmod(layout.taxel_pixels, 224)
    patch = (rows // 16) * 14 + cols // 16
    assert (patch == layout.taxel_patch[:, None]).all()
    assert layout.presence.sum() == 268 * 64
    assert layout.region_slice("palm") == slice(0, 112)


def test_tactile_image_channels(layout):
    forces = np.zeros(268, dtype=np.float32)
    tip = layout.region_slice("index_distal")
    forces[tip.start] = 3.5      # in contact
    forces[tip.start + 1] = 0.05  # below the contact threshold
    image = layout.tactile_image(forces)
    assert image.shape == (224, 224, 3) and image.dtype == np.float32
    r, c = layout.taxel_pixel[tip.start]
    assert (image[r:r + 8, c:c + 8, 2] == 3.5).all()
    assert (image[r:r + 8, c:c + 8, 1] == 1.0).all()
    r1, c1 = layout.taxel_pixel[tip.start + 1]
    assert (image[r1:r1 + 8, c1:c1 + 8, 1] == 0.0).all()
    np.testing.assert_array_equal(image[..., 0], layout.presence)
    assert image[..., 2].sum() == pytest.approx((3.5 + 0.05) * 64)
    assert (image[layout.presence == 0] == 0).all()  # non-taxel pixels are zero


def test_image_round_trip_batched(layout):
    forces = np.random.default_rng(3).uniform(0, 10, (2, 5, 268)).astype(np.float32)
    images = layout.tactile_image(forces)
    assert images.shape == (2, 5, 224, 224, 3)
    np.testing.assert_array_equal(layout.forces_from_image(images), forces)


def test_contact_gate_marks_exactly_the_touched_patches(layout):
    forces = np.zeros((3, 268), dtype=np.float32)
    forces[1, 0] = 1.0
    forces[2, layout.region_slice("thumb_distal")] = 2.0
    gate = layout.contact_gate(forces)
    assert gate.shape == (3, 196)
    assert not gate[0].any()
    assert np.flatnonzero(gate[1]).tolist() == [layout.taxel_patch[0]]
    expected = np.unique(layout.taxel_patch[layout.region_slice("thumb_distal")])
    assert np.flatnonzero(gate[2]).tolist() == expected.tolist()
    np.testing.assert_array_equal(layout.gate_from_image(layout.tactile_image(forces)), gate)


def test_threshold_is_configurable(layout):
    forces = np.full(268, 0.5, dtype=np.float32)
    assert layout.contact_gate(forces).sum() == len(layout.patches_with_taxels)
    assert layout.contact_gate(forces, threshold=1.0).sum() == 0


def test_bad_forces_raise(layout):
    with pytest.raises(ShapeError, match="268"):
        layout.tactile_image(np.zeros(267))
    bad = np.zeros(268)
    bad[3] = np.nan
    with pytest.raises(NonFiniteError):
        layout.contact_gate(bad)


def test_overlapping_or_wrong_count_layouts_are_rejected(layout):
    regions = list(layout.regions)
    moved = Region(regions[1].name, regions[1].link, regions[1].rows, regions[1].cols,
                   regions[1].pitch_m, regions[0].cell)
    with pytest.raises(ShapeError, match="overlap"):
        TaxelLayout([regions[0], moved, *regions[2:]], layout.sensor)
    with pytest.raises(ShapeError, match="contract says 268"):
        TaxelLayout(regions[:-1], layout.sensor)


def test_draw_command_writes_a_png(tmp_path):
    out = tmp_path / "layout.png"
    assert draw_layout.main(["--output", str(out)]) == 0
    import cv2
    picture = cv2.imread(str(out))
    assert picture is not None and picture.shape[1] > 2 * 224
