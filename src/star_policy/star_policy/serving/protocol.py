"""openpi's wire format, and STAR's observation and answer dicts in it.

openpi's websocket policy protocol: every binary message is msgpack; a numpy array travels as a
map ``{b"__ndarray__": True, b"data": raw bytes, b"dtype": dtype.str, b"shape": shape}`` and a
numpy scalar as ``{b"__npgeneric__": True, b"data": item, b"dtype": dtype.str}`` (openpi_client's
msgpack_numpy, which never falls back to pickle). The server sends its metadata first; then each
observation dict a client sends is answered by one dict holding ``"actions"`` plus
``"policy_timing"`` / ``"server_timing"`` (milliseconds), or by a text message: the error.

STAR's observation dict (ALOHA-style keys, as openpi's nested examples): ``images`` camera name
-> uint8 (H, W, 3) RGB, ``tactile_images`` float32 (2, S, S, 3) when the model takes touch,
``state`` float32 (64,), ``prompt`` the instruction; optional ``seed`` (int, the chunk's noise),
``num_steps`` (int, Euler steps) and ``rtc`` (real-time chunking: ``{"previous": float32 (H, 64),
"frozen_steps": int, "overlap_steps": int, "max_guidance": float}``, model.policy.ChunkGuide). :func:`observation_from_wire` checks all of it and raises
:class:`MalformedObservation` with one line naming what is wrong.
"""
from __future__ import annotations

from collections.abc import Mapping

import msgpack
import numpy as np

from star_msgs_py.contract import STATE_DIM

from ..model.policy import ChunkGuide
from ..model.preprocessing import RawObservation

PROTOCOL = "openpi-websocket/msgpack-numpy"
_OPTIONAL_INTS = ("seed", "num_steps")


class MalformedObservation(ValueError):
    """An observation message the server cannot use; the text is sent back to the client."""


def _pack_default(obj):
    if isinstance(obj, (np.ndarray, np.generic)) and obj.dtype.kind in "VOc":
        raise TypeError(f"cannot send numpy dtype {obj.dtype}")
    if isinstance(obj, np.ndarray):
        return {b"__ndarray__": True, b"data": np.ascontiguousarray(obj).tobytes(),
                b"dtype": obj.dtype.str, b"shape": obj.shape}
    if isinstance(obj, np.generic):
        return {b"__npgeneric__": True, b"data": obj.item(), b"dtype": obj.dtype.str}
    raise TypeError(f"cannot send {type(obj).__name__}")


def _unpack_hook(obj: dict):
    if b"__ndarray__" in obj:
        return np.ndarray(buffer=obj[b"data"], dtype=np.dtype(obj[b"dtype"]),
                          shape=tuple(obj[b"shape"]))
    if b"__npgeneric__" in obj:
        return np.dtype(obj[b"dtype"]).type(obj[b"data"])
    return obj


def packb(value) -> bytes:
    """Encode a message (dicts, lists, numbers, strings, numpy arrays and scalars)."""
    return msgpack.packb(value, default=_pack_default)


def unpackb(data: bytes):
    """Decode a message; arrays come back read-only views of ``data``."""
    return msgpack.unpackb(data, object_hook=_unpack_hook)


def decode_request(data: bytes | str) -> dict:
    """A client's message -> its observation dict; :class:`MalformedObservation` if it is none."""
    if isinstance(data, str):
        raise MalformedObservation("expected a binary msgpack message, got a text message")
    try:
        obs = unpackb(data)
    except Exception as exc:        # msgpack raises several types; a bad dtype/shape too
        raise MalformedObservation(f"not a msgpack-numpy message: {type(exc).__name__}: {exc}") from exc
    if not isinstance(obs, dict):
        raise MalformedObservation(f"expected a dict observation, got {type(obs).__name__}")
    return obs


def observation_to_wire(obs: RawObservation, *, seed: int | None = None,
                        num_steps: int | None = None, rtc: ChunkGuide | None = None) -> dict:
    """The dict a client sends for one observation."""
    out: dict = {"images": {k: np.ascontiguousarray(v) for k, v in obs.images.items()},
                 "state": np.asarray(obs.state, dtype=np.float32), "prompt": obs.instruction}
    if obs.tactile_images is not None:
        out["tactile_images"] = np.asarray(obs.tactile_images, dtype=np.float32)
    if seed is not None:
        out["seed"] = int(seed)
    if num_steps is not None:
        out["num_steps"] = int(num_steps)
    if rtc is not None:
        out["rtc"] = {"previous": np.asarray(rtc.previous, dtype=np.float32),
                      "frozen_steps": int(rtc.frozen_steps),
                      "overlap_steps": int(rtc.overlap_steps),
                      "max_guidance": float(rtc.max_guidance)}
    return out


def _array(obs: Mapping, key: str, kind: str, shape: tuple | None = None) -> np.ndarray:
    value = obs[key]
    if not isinstance(value, np.ndarray):
        raise MalformedObservation(f"{key!r} must be a numpy array, got {type(value).__name__}")
    if value.dtype.kind != kind[0] or value.dtype.itemsize != int(kind[1:]):
        raise MalformedObservation(f"{key!r} must be {_KINDS[kind]}, got {value.dtype}")
    if shape is not None and value.shape != shape:
        raise MalformedObservation(f"{key!r} must have shape {shape}, got {value.shape}")
    return np.array(value)          # writable (received arrays are views of the message)


_KINDS = {"u1": "uint8", "f4": "float32"}


def _guide(rtc, horizon: int) -> ChunkGuide:
    if not isinstance(rtc, dict) or "previous" not in rtc:
        raise MalformedObservation("'rtc' must be a dict with 'previous', 'frozen_steps', "
                                   "'overlap_steps'")
    previous = _array(rtc, "previous", "f4", (horizon, STATE_DIM))
    if not np.isfinite(previous).all():
        raise MalformedObservation("'rtc' 'previous' holds NaN or inf")
    try:
        frozen, overlap = int(rtc["frozen_steps"]), int(rtc["overlap_steps"])
        beta = float(rtc.get("max_guidance", 5.0))
    except (KeyError, TypeError, ValueError) as exc:
        raise MalformedObservation(f"'rtc' steps: {type(exc).__name__}: {exc}") from exc
    if not 0 <= frozen <= overlap <= horizon or not beta >= 0:
        raise MalformedObservation(f"'rtc' needs 0 <= frozen_steps <= overlap_steps <= {horizon} "
                                   f"and max_guidance >= 0, got {frozen}, {overlap}, {beta}")
    return ChunkGuide(previous, frozen, overlap, beta)


def observation_from_wire(obs: Mapping, cameras: tuple[str, ...], tactile_size: int | None,
                          horizon: int = 50) -> tuple[RawObservation, dict]:
    """Check a received observation dict against the model's inputs -> (raw observation,
    ``{"seed": ..., "num_steps": ..., "rtc": ChunkGuide}`` as given or None)."""
    need = ["images", "state", "prompt"] + (["tactile_images"] if tactile_size else [])
    missing = [k for k in need if k not in obs]
    if missing:
        raise MalformedObservation(f"missing keys {missing}; an observation has {need}")
    images = obs["images"]
    if not isinstance(images, dict):
        raise MalformedObservation(f"'images' must map camera names to arrays, got {type(images).__name__}")
    absent = [c for c in cameras if c not in images]
    if absent:
        raise MalformedObservation(f"'images' lacks cameras {absent}; the model takes {list(cameras)}")
    checked = {}
    for camera in cameras:
        image = _array(images, camera, "u1")
        if image.ndim != 3 or image.shape[2] != 3:
            raise MalformedObservation(f"'images'[{camera!r}] must be (H, W, 3), got {image.shape}")
        checked[camera] = image
    state = _array(obs, "state", "f4", (STATE_DIM,))
    if not np.isfinite(state).all():
        raise MalformedObservation("'state' holds NaN or inf")
    tactile = None
    if tactile_size:
        tactile = _array(obs, "tactile_images", "f4", (2, tactile_size, tactile_size, 3))
    if not isinstance(obs["prompt"], str):
        raise MalformedObservation(f"'prompt' must be a string, got {type(obs['prompt']).__name__}")
    options = {}
    for key in _OPTIONAL_INTS:
        value = obs.get(key)
        if value is not None and (isinstance(value, bool) or not isinstance(value, (int, np.integer))):
            raise MalformedObservation(f"{key!r} must be an integer, got {type(value).__name__}")
        options[key] = None if value is None else int(value)
    if options["num_steps"] is not None and not 1 <= options["num_steps"] <= 100:
        raise MalformedObservation(f"'num_steps' must be in 1..100, got {options['num_steps']}")
    options["rtc"] = None if obs.get("rtc") is None else _guide(obs["rtc"], horizon)
    return RawObservation(checked, tactile, state, obs["prompt"]), options
