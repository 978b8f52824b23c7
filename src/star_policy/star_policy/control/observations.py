"""The newest sample of every observation stream, and complete observations made from them.

The node's subscription callbacks decode messages and :meth:`ObservationCache.put` the arrays
with their header stamps; the inference worker takes a :meth:`snapshot`: camera images
letterboxed to the model's input size the way ``star-export`` stores them, both hands' tactile
images (``star_msgs_py.taxels``), the 64-dim state (both EE poses from ``ee_pose``, hand joints
from ``/joint_states``: the export's state) and the instruction. A stream that is missing or
older than its max age makes the snapshot fail with the list of problems.
"""
from __future__ import annotations

import threading
from dataclasses import dataclass

import numpy as np

from star_msgs_py.contract import SIDES
from star_msgs_py.taxels import TaxelLayout, default_layout
from star_msgs_py.vectors import RobotVector, pack
from star_teleop.dataset.decoding import letterbox

from ..model.preprocessing import RawObservation

INSTRUCTION = "instruction"


def stream_keys(cameras: tuple[str, ...], use_tactile: bool) -> tuple[str, ...]:
    """Contract keys of the streams an observation is made of."""
    keys = [f"{c}/image" for c in cameras]
    if use_tactile:
        keys += [f"{s}_hand/tactile" for s in SIDES]
    return (*keys, "joint_states", *(f"{s}_arm/ee_pose" for s in SIDES), INSTRUCTION)


@dataclass(frozen=True)
class Snapshot:
    """One complete observation, as of ``time_ns`` (the chunk computed from it starts there)."""

    observation: RawObservation
    state: np.ndarray          # (64,) absolute, what the chunk's reach is bounded from
    time_ns: int
    generation: int            # ObservationCache.generation when taken
    stamps_ns: dict[str, int]  # header stamp of each sample used (the instruction's: receipt)

    @property
    def observed_ns(self) -> int:
        """When the scene it shows was sampled: the stamp of its newest camera image (``time_ns``
        if that is earlier, or without cameras). A chunk starts here: a demonstration's frame
        pairs an observation with the command given right after it was sampled, not with one
        given a sample period later, when a policy happened to look."""
        images = [t for k, t in self.stamps_ns.items() if k.endswith("/image")]
        return min(self.time_ns, max(images)) if images else self.time_ns


class ObservationCache:
    """Thread-safe newest samples per stream key; ``max_age_s`` per key (the instruction has none).

    Values: camera ``(H, W, 3)`` uint8 RGB, tactile forces ``(268,)``, joint_states ``{side:
    (10,)}`` hand joints, ee_pose ``(7,)``, instruction ``str``.
    """

    def __init__(self, cameras: tuple[str, ...], use_tactile: bool, image_size: int,
                 max_age_s: dict[str, float], layout: TaxelLayout | None = None):
        self.cameras, self.use_tactile, self.image_size = cameras, use_tactile, image_size
        self.keys = stream_keys(cameras, use_tactile)
        missing = [k for k in self.keys if k != INSTRUCTION and k not in max_age_s]
        if missing:
            raise ValueError(f"max_age_s lacks streams {missing}")
        self.max_age_ns = {k: float(max_age_s[k]) * 1e9 for k in self.keys if k != INSTRUCTION}
        self.layout = layout or default_layout()
        self._lock = threading.Lock()
        self._samples: dict[str, tuple[int, object]] = {}
        self._not_before = 0
        self.generation = 0

    def put(self, key: str, stamp_ns: int, value) -> None:
        if key not in self.keys:
            raise KeyError(f"not an observation stream: {key!r}")
        with self._lock:
            if key == INSTRUCTION or stamp_ns >= self._not_before:
                self._samples[key] = (int(stamp_ns), value)

    def stamps(self) -> dict[str, int]:
        """Header stamp of the newest sample held per stream."""
        with self._lock:
            return {k: t for k, (t, _) in self._samples.items()}

    def clear(self, before_ns: int) -> None:
        """Forget every sensor sample and refuse ones stamped before ``before_ns`` (a reset);
        the latched instruction stays. Snapshots taken before are now outdated (generation)."""
        with self._lock:
            self._samples = {k: v for k, v in self._samples.items() if k == INSTRUCTION}
            self._not_before = int(before_ns)
            self.generation += 1

    def problems(self, now_ns: int) -> list[str]:
        """Why no complete observation exists at ``now_ns`` (empty list: it does)."""
        with self._lock:
            samples = dict(self._samples)
        out = []
        for key in self.keys:
            if key not in samples:
                out.append(f"{key}: nothing received")
            elif key != INSTRUCTION:
                age = now_ns - samples[key][0]
                if age > self.max_age_ns[key]:
                    out.append(f"{key}: {age / 1e6:.0f} ms old (max {self.max_age_ns[key] / 1e6:.0f})")
        return out

    def snapshot(self, now_ns: int) -> Snapshot | list[str]:
        """A complete observation as of ``now_ns``, or the list of problems."""
        with self._lock:
            samples, generation = dict(self._samples), self.generation
        problems = self.problems(now_ns)
        if problems:
            return problems
        value = {k: v for k, (_, v) in samples.items()}
        size = (self.image_size, self.image_size)
        images = {c: letterbox(value[f"{c}/image"], size) for c in self.cameras}
        tactile = (np.stack([self.layout.tactile_image(value[f"{s}_hand/tactile"]) for s in SIDES])
                   if self.use_tactile else None)
        hands = value["joint_states"]
        state = pack(RobotVector(value["left_arm/ee_pose"], value["right_arm/ee_pose"],
                                 hands["left"], hands["right"]))
        return Snapshot(RawObservation(images, tactile, state, value[INSTRUCTION]), state,
                        int(now_ns), generation, {k: t for k, (t, _) in samples.items()})
