"""Benchmark: star_msgs_py codecs, encode+decode throughput, against a plain memory copy and
rclpy's own CDR serialization of the same message, measured in the same run.

    source scripts/env.sh && python bench/codecs.py
"""
from __future__ import annotations

import sys
from pathlib import Path

import numpy as np
from rclpy.serialization import deserialize_message, serialize_message
from sensor_msgs.msg import Image, PointCloud2

sys.path.insert(0, str(Path(__file__).resolve().parent))
from _common import median, print_table, time_call  # noqa: E402

from star_msgs_py.image_codec import decode_image, encode_image  # noqa: E402
from star_msgs_py.tactile_codec import decode_tactile, encode_tactile  # noqa: E402


def bench_case(name: str, payload: np.ndarray, round_trip, msg_type) -> list:
    nbytes = payload.nbytes
    codec = median(time_call(round_trip, repeats=40))
    copy = median(time_call(lambda: bytes(payload), repeats=40))
    msg = round_trip()
    cdr = median(time_call(lambda: deserialize_message(serialize_message(msg), msg_type), repeats=40))
    mb = nbytes / 1e6
    return [name, f"{mb:.3f}", codec * 1e3, 1.0 / codec, mb / codec, mb / copy, copy / codec,
            mb / cdr]


def main() -> None:
    rng = np.random.default_rng(0)
    rows = []
    for name, (w, h) in {"image 1280x800 rgb8": (1280, 800), "image 640x528 rgb8": (640, 528)}.items():
        pixels = rng.integers(0, 256, (h, w, 3), dtype=np.uint8)

        def image_round_trip(pixels=pixels):
            msg = encode_image(pixels)
            decode_image(msg)
            return msg
        rows.append(bench_case(name, pixels, image_round_trip, Image))
    forces = rng.uniform(0, 10, 268).astype(np.float32)
    positions = rng.normal(size=(268, 3)).astype(np.float32)
    payload = np.concatenate([positions, forces[:, None]], axis=1)

    def tactile_round_trip():
        msg = encode_tactile(forces, positions)
        decode_tactile(msg)
        return msg
    rows.append(bench_case("tactile 268 taxels", payload, tactile_round_trip, PointCloud2))
    print_table("star_msgs_py codecs: encode + decode (median of 40)",
                ["payload", "MB", "ms", "msgs/s", "codec MB/s", "memcpy MB/s", "codec/memcpy",
                 "rclpy CDR ser+deser MB/s"], rows)


if __name__ == "__main__":
    main()
