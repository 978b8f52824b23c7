"""Serialized contract messages -> the arrays of a training frame, via star_msgs_py's codecs.

Images are letterboxed (aspect kept, zero padding, cv2 INTER_AREA) to the stored size, the
way openpi's ``resize_with_pad`` prepares SigLIP inputs; the MCAP keeps the native frames.
"""
from __future__ import annotations

import cv2
import numpy as np
from rclpy.serialization import deserialize_message

from star_msgs_py.contract import SIDES, hand_joint_names, message_class, topic
from star_msgs_py.image_codec import decode_image
from star_msgs_py.joint_codec import decode_joint_state
from star_msgs_py.pose_codec import decode_pose
from star_msgs_py.tactile_codec import decode_tactile

from . import streams as st


def letterbox(image: np.ndarray, size: tuple[int, int] | None) -> np.ndarray:
    """Resize an (H, W, 3) uint8 image into ``size = (width, height)`` keeping its aspect ratio,
    centred with zero padding; ``None`` returns it unchanged."""
    if size is None:
        return np.ascontiguousarray(image)
    width, height = size
    h, w = image.shape[:2]
    scale = min(width / w, height / h)
    new_w, new_h = max(1, round(w * scale)), max(1, round(h * scale))
    resized = cv2.resize(image, (new_w, new_h), interpolation=cv2.INTER_AREA)
    out = np.zeros((height, width, 3), dtype=np.uint8)
    top, left = (height - new_h) // 2, (width - new_w) // 2
    out[top:top + new_h, left:left + new_w] = resized
    return out


class FrameDecoder:
    """Decodes one stream's serialized message into the value its frames store."""

    def __init__(self, image_size: tuple[int, int] | None) -> None:
        self.image_size = image_size
        self._classes = {key: message_class(topic(key).msg_type) for key in st.STREAMS}
        self._hand_names = {side: hand_joint_names(side) for side in SIDES}

    def decode(self, key: str, data: bytes):
        """The stream's value: image (H, W, 3) uint8, forces (268,), pose (7,), joints (10,) or
        ``{side: (10,)}`` for /joint_states, or the instruction text. Bad data raises ValueError."""
        try:
            msg = deserialize_message(data, self._classes[key])
        except Exception as exc:
            raise ValueError(f"{key}: cannot deserialize message ({exc})") from exc
        if key in st.CAMERA_STREAMS:
            return letterbox(decode_image(msg, as_rgb=True), self.image_size)
        if key in st.TACTILE_STREAMS:
            return decode_tactile(msg)[0]
        if key == st.JOINT_STATE_STREAM:
            return {side: decode_joint_state(msg, names) for side, names in self._hand_names.items()}
        if key in st.STATE_POSE_STREAMS or key in st.ACTION_POSE_STREAMS:
            return decode_pose(msg)
        if key in st.ACTION_HAND_STREAMS:
            return decode_joint_state(msg, self._hand_names[st.ACTION_HAND_STREAMS[key]])
        if key == st.INSTRUCTION_STREAM:
            return str(msg.data)
        raise KeyError(f"no decoder for stream {key!r}")
