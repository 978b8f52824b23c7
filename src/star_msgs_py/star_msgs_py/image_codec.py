"""sensor_msgs/Image <-> numpy (rgb8, bgr8, mono8), and CameraInfo from pinhole intrinsics.

Decoding is one ``np.frombuffer`` view plus a slice that drops ``step`` padding: no per-pixel
Python, no copy unless asked.
"""
from __future__ import annotations

import numpy as np
from sensor_msgs.msg import CameraInfo, Image

from .errors import EncodingError, ShapeError, require_finite
from .stamps import ns_to_stamp

CHANNELS: dict[str, int] = {"rgb8": 3, "bgr8": 3, "mono8": 1}


def encode_image(array: np.ndarray, encoding: str = "rgb8", *, stamp_ns: int = 0,
                 frame_id: str = "") -> Image:
    """An Image message from a uint8 array (H, W, 3) for rgb8/bgr8 or (H, W) for mono8."""
    channels = _channels(encoding)
    image = np.asarray(array)
    if image.dtype != np.uint8:
        raise EncodingError(f"{encoding} needs a uint8 array, got {image.dtype}")
    if channels == 1 and image.ndim == 3 and image.shape[2] == 1:
        image = image[:, :, 0]
    expected_ndim = 2 if channels == 1 else 3
    if image.ndim != expected_ndim or (channels == 3 and image.shape[2] != 3):
        raise ShapeError(f"{encoding} needs shape {'(H, W)' if channels == 1 else '(H, W, 3)'}, "
                         f"got {image.shape}")
    height, width = image.shape[:2]
    if height == 0 or width == 0:
        raise ShapeError(f"image must not be empty, got {height}x{width}")
    msg = Image(height=height, width=width, encoding=encoding, is_bigendian=0,
                step=width * channels)
    msg.header.stamp = ns_to_stamp(stamp_ns)
    msg.header.frame_id = frame_id
    msg.data = np.ascontiguousarray(image).tobytes()
    return msg


def decode_image(msg: Image, *, as_rgb: bool = False, copy: bool = False) -> np.ndarray:
    """The pixels of an Image message: (H, W, 3) or (H, W) for mono8, uint8.

    ``as_rgb`` converts bgr8 to rgb8 order and replicates mono8 to three channels.
    Without ``copy`` the result is a view on the message buffer (no copy, padding skipped).
    """
    channels = _channels(msg.encoding)
    height, width, step = int(msg.height), int(msg.width), int(msg.step)
    if height <= 0 or width <= 0:
        raise ShapeError(f"image has no pixels: {width}x{height}")
    row_bytes = width * channels
    if step < row_bytes:
        raise ShapeError(f"{msg.encoding} image step {step} is smaller than width*channels "
                         f"= {row_bytes}")
    buffer = np.frombuffer(msg.data, dtype=np.uint8)
    if buffer.size != step * height:
        raise ShapeError(f"image data has {buffer.size} bytes, expected step*height = "
                         f"{step}*{height} = {step * height}")
    pixels = buffer.reshape(height, step)[:, :row_bytes]
    pixels = pixels.reshape(height, width) if channels == 1 else pixels.reshape(height, width, 3)
    if as_rgb:
        if msg.encoding == "bgr8":
            pixels = pixels[:, :, ::-1]
        elif msg.encoding == "mono8":
            pixels = np.repeat(pixels[:, :, None], 3, axis=2)
    return np.array(pixels) if copy else pixels


def _channels(encoding: str) -> int:
    try:
        return CHANNELS[encoding]
    except KeyError:
        raise EncodingError(f"unsupported image encoding {encoding!r}; supported: "
                            f"{sorted(CHANNELS)}") from None


def camera_info(width: int, height: int, fx: float, fy: float, cx: float, cy: float, *,
                stamp_ns: int = 0, frame_id: str = "") -> CameraInfo:
    """CameraInfo for an undistorted pinhole camera (plumb_bob with zero distortion)."""
    require_finite([fx, fy, cx, cy], "camera intrinsics")
    if width <= 0 or height <= 0 or fx <= 0 or fy <= 0:
        raise ShapeError(f"camera needs positive size and focal lengths, got {width}x{height} "
                         f"fx={fx} fy={fy}")
    msg = CameraInfo(width=int(width), height=int(height), distortion_model="plumb_bob")
    msg.header.stamp = ns_to_stamp(stamp_ns)
    msg.header.frame_id = frame_id
    msg.d = [0.0] * 5
    msg.k = [float(fx), 0.0, float(cx), 0.0, float(fy), float(cy), 0.0, 0.0, 1.0]
    msg.r = [1.0, 0.0, 0.0, 0.0, 1.0, 0.0, 0.0, 0.0, 1.0]
    msg.p = [float(fx), 0.0, float(cx), 0.0, 0.0, float(fy), float(cy), 0.0, 0.0, 0.0, 1.0, 0.0]
    return msg


def intrinsics(msg: CameraInfo) -> np.ndarray:
    """The 3x3 camera matrix K of a CameraInfo; NaN or a zero focal length raises."""
    k = np.asarray(msg.k, dtype=np.float64).reshape(3, 3)
    require_finite(k, "CameraInfo.k")
    if k[0, 0] <= 0 or k[1, 1] <= 0:
        raise ShapeError(f"CameraInfo has non-positive focal lengths: fx={k[0, 0]}, fy={k[1, 1]}")
    return k
