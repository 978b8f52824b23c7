"""Image <-> ndarray codec: exact round trips, step padding, and a clear error for bad input."""
import numpy as np
import pytest
from sensor_msgs.msg import Image

from star_msgs_py.errors import ContractError, EncodingError, ShapeError
from star_msgs_py.image_codec import camera_info, decode_image, encode_image, intrinsics

RNG = np.random.default_rng(0)


@pytest.mark.parametrize("encoding,shape", [("rgb8", (528, 640, 3)), ("bgr8", (800, 1280, 3)),
                                            ("mono8", (31, 17))])
def test_round_trip_is_exact(encoding, shape):
    pixels = RNG.integers(0, 256, shape, dtype=np.uint8)
    msg = encode_image(pixels, encoding, stamp_ns=1_500_000_123, frame_id="cam")
    assert (msg.height, msg.width, msg.encoding) == (shape[0], shape[1], encoding)
    assert msg.step == shape[1] * (1 if encoding == "mono8" else 3)
    assert msg.header.stamp.sec == 1 and msg.header.stamp.nanosec == 500_000_123
    np.testing.assert_array_equal(decode_image(msg), pixels)


def test_step_padding_is_skipped():
    pixels = RNG.integers(0, 256, (5, 7, 3), dtype=np.uint8)
    padded = np.zeros((5, 7 * 3 + 11), dtype=np.uint8)
    padded[:, :21] = pixels.reshape(5, 21)
    padded[:, 21:] = 99  # garbage in the padding must not leak into the pixels
    msg = Image(height=5, width=7, encoding="rgb8", step=32, data=padded.tobytes())
    np.testing.assert_array_equal(decode_image(msg), pixels)
    copy = decode_image(msg, copy=True)
    assert copy.flags["C_CONTIGUOUS"]
    np.testing.assert_array_equal(copy, pixels)


def test_bgr_and_mono_convert_to_rgb():
    rgb = RNG.integers(0, 256, (4, 6, 3), dtype=np.uint8)
    bgr_msg = encode_image(np.ascontiguousarray(rgb[:, :, ::-1]), "bgr8")
    np.testing.assert_array_equal(decode_image(bgr_msg, as_rgb=True), rgb)
    mono = RNG.integers(0, 256, (4, 6), dtype=np.uint8)
    out = decode_image(encode_image(mono, "mono8"), as_rgb=True)
    assert out.shape == (4, 6, 3)
    np.testing.assert_array_equal(out[:, :, 1], mono)


@pytest.mark.parametrize("encoding", ["rgba8", "16UC1", "yuv422", "", "RGB8"])
def test_unsupported_encodings_raise(encoding):
    msg = Image(height=2, width=2, encoding=encoding, step=8, data=bytes(16))
    with pytest.raises(EncodingError, match="unsupported image encoding"):
        decode_image(msg)
    with pytest.raises(EncodingError, match="unsupported image encoding"):
        encode_image(np.zeros((2, 2, 3), np.uint8), encoding)


@pytest.mark.parametrize("height,width,step,nbytes,match", [
    (2, 2, 6, 11, "expected step\\*height"),      # data too short
    (2, 2, 6, 13, "expected step\\*height"),      # data too long
    (2, 2, 5, 10, "smaller than width\\*channels"),  # step too small
    (0, 2, 6, 0, "no pixels"),
])
def test_size_mismatches_raise(height, width, step, nbytes, match):
    msg = Image(height=height, width=width, encoding="rgb8", step=step, data=bytes(nbytes))
    with pytest.raises(ShapeError, match=match):
        decode_image(msg)


def test_encode_rejects_wrong_dtype_and_shape():
    with pytest.raises(EncodingError, match="uint8"):
        encode_image(np.zeros((2, 2, 3), np.float32), "rgb8")
    with pytest.raises(ShapeError, match=r"\(H, W, 3\)"):
        encode_image(np.zeros((2, 2, 4), np.uint8), "rgb8")
    with pytest.raises(ShapeError, match=r"\(H, W\)"):
        encode_image(np.zeros((2, 2, 3), np.uint8), "mono8")
    with pytest.raises(ShapeError, match="empty"):
        encode_image(np.zeros((0, 2, 3), np.uint8), "rgb8")


def test_camera_info_round_trip_and_bad_intrinsics():
    msg = camera_info(640, 528, 400.0, 401.0, 320.0, 264.0, frame_id="wrist")
    k = intrinsics(msg)
    assert k[0, 0] == 400.0 and k[1, 1] == 401.0 and k[0, 2] == 320.0 and k[1, 2] == 264.0
    with pytest.raises(ContractError, match="NaN"):
        camera_info(640, 528, float("nan"), 1.0, 1.0, 1.0)
    msg.k[0] = float("inf")
    with pytest.raises(ContractError, match="NaN or inf"):
        intrinsics(msg)
