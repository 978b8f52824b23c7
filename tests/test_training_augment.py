"""openpi-style camera augmentation: seeded, geometric only on non-wrist views, range kept."""
import torch

from star_policy.training.augment import ImageAugmenter
from star_policy.training.trainer import step_generator

CAMERAS = ("head_camera", "left_wrist_camera", "right_wrist_camera")


def _images(seed: int = 0) -> torch.Tensor:
    """(2, 3, 3, 64, 64) images in [-1, 1] with structure (a gradient plus noise)."""
    g = torch.Generator().manual_seed(seed)
    ramp = torch.linspace(-0.8, 0.8, 64)
    return (ramp[None, None, None, :, None] * ramp[None, None, None, None, :]
            + 0.1 * torch.randn(2, 3, 3, 64, 64, generator=g)).clamp(-1, 1)


def test_augmentation_is_seeded_by_step():
    aug, images = ImageAugmenter(CAMERAS), _images()
    a = aug(images, step_generator(0, 5, 1))
    assert a.shape == images.shape and a.min() >= -1.0 and a.max() <= 1.0
    assert torch.equal(a, aug(images, step_generator(0, 5, 1)))
    assert not torch.allclose(a, aug(images, step_generator(0, 6, 1)))
    assert not torch.allclose(a, images)


def test_only_non_wrist_views_are_cropped_and_rotated():
    still = ImageAugmenter(CAMERAS, brightness=0.0, contrast=0.0, saturation=0.0)
    images = _images()
    out = still(images, step_generator(0, 1, 1))
    torch.testing.assert_close(out[:, 1:], images[:, 1:], atol=1e-5, rtol=0)   # wrist views
    assert (out[:, 0] - images[:, 0]).abs().mean() > 0.01                  # head view moved
    none = ImageAugmenter(CAMERAS, crop=1.0, rotate_deg=0.0, brightness=0.0, contrast=0.0,
                          saturation=0.0)
    torch.testing.assert_close(none(images, step_generator(0, 1, 1)), images, atol=1e-5, rtol=0)


def test_colour_jitter_changes_every_view_within_range():
    colour = ImageAugmenter(CAMERAS, crop=1.0, rotate_deg=0.0)
    images = _images()
    out = colour(images, step_generator(3, 0, 1))
    change = (out - images).abs().flatten(2).mean(-1)                      # (B, V)
    assert bool((change > 1e-3).all()), change
