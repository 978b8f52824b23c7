"""Generated human hand motions as skeleton-glove encoder streams, plus wrist tracker paths.

The motions tests and the demo use when no glove is at hand: ``power_grasp``, ``pinch``,
``tilted_thumb_pinch`` (the same pinch with the thumb supinated ~30 degrees, pad rolled back
from the index: position-only retargeting keeps the robot thumb opposed) and ``finger_wiggle``.
Each goes from a relaxed hand to its key pose along a minimum-jerk profile, holds, and returns,
with a seeded physiological tremor (8-12 Hz, ~0.3 degrees) on every joint. Pinch poses are
solved on the glove model so that the thumb and index fingertips really meet (within ``gap``).

The thumb moves as a human thumb does (glove.yaml: at rest it lies pronated, pad toward the
index): relaxed it is slightly abducted out of the palm and pronated, in a power grasp it wraps
the object opposite the fingers, in the pinch it is opposed (palmar abduction ~65 deg, pronation
~50 deg, MCP ~35 deg, IP slightly flexed) and meets an index flexed at the PIP with a straight
DIP (touching, the pads are ~80 deg apart, as the robot's are; opened around an object they turn
toward each other: ~50 deg at 20 mm). Within human ranges the thumb angles were chosen to fit
the STAR hand's thumb (bench/retarget.py), as its thumb was fitted to these motions before.
"""
from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from star_msgs_py import rotations

from .glove.model import GloveKinematics

MOTIONS: tuple[str, ...] = ("power_grasp", "pinch", "tilted_thumb_pinch", "finger_wiggle")

_FINGERS4 = ("index", "middle", "ring", "little")
_RELAXED = {
    **{f"{f}_{j}": a for f in _FINGERS4 for j, a in (("mcp", 0.15), ("pip", 0.25), ("dip", 0.12))},
    "index_abduction": 0.05, "middle_abduction": 0.0, "ring_abduction": 0.04, "little_abduction": 0.10,
    "thumb_cmc_abduction": 0.40, "thumb_cmc_flexion": 0.05, "thumb_cmc_rotation": 0.45,
    "thumb_mcp": 0.10, "thumb_ip": 0.30,
}
_POWER = {
    **{f"{f}_{j}": a for f in _FINGERS4 for j, a in (("mcp", 1.25), ("pip", 1.45), ("dip", 0.85))},
    "index_abduction": 0.0, "middle_abduction": 0.0, "ring_abduction": 0.0, "little_abduction": 0.05,
    "thumb_cmc_abduction": 0.95, "thumb_cmc_flexion": 0.20, "thumb_cmc_rotation": 0.65,
    "thumb_mcp": 0.80, "thumb_ip": 0.45,
}
_PINCH_FINGERS = {                 # index flexed at the PIP, the others loosely flexed
    "index_mcp": 0.60, "index_pip": 0.95, "index_dip": 0.05, "index_abduction": 0.0,
    **{f"{f}_{j}": a for f in ("middle", "ring", "little") for j, a in (("mcp", 0.45), ("pip", 0.6), ("dip", 0.3))},
}
_PINCH_THUMB = {"thumb_cmc_abduction": 1.1, "thumb_cmc_flexion": 0.4, "thumb_cmc_rotation": 0.9,
                "thumb_mcp": 0.6, "thumb_ip": 0.2}      # opposed; the solve starts here
# The joints that reach the index (the IP keeps its slight flexion: solving it too would
# hyperextend it to its limit, a stretched rather than a pinching thumb).
_THUMB_REACH = ("thumb_cmc_abduction", "thumb_cmc_flexion", "thumb_mcp")
TILT_RAD = 0.55                    # thumb roll of the tilted pinch against the pinch (~31 degrees)
_OPPOSITION = 0.004                # soft weight (m) turning the pinching pads toward each other


@dataclass(frozen=True)
class GloveMotion:
    """A sampled glove stream: ``angles[k]`` (ordered as ``joint_names``) at ``times[k]`` seconds."""

    name: str
    times: np.ndarray
    angles: np.ndarray
    joint_names: list[str]


class HandMotionGenerator:
    """Key poses and motions of one glove; deterministic for a given seed."""

    def __init__(self, glove: GloveKinematics, seed: int = 0):
        self.glove = glove
        self.seed = seed
        self._index = {self._short(n): i for i, n in enumerate(glove.joint_names)}
        missing = sorted(set(_RELAXED) - set(self._index))
        if missing:
            raise ValueError(f"glove {glove.urdf_path} lacks joints {missing} the motions drive")

    def _short(self, joint: str) -> str:
        prefix = f"{self.glove.side}_glove_"
        return joint[len(prefix):] if joint.startswith(prefix) else joint

    def pose(self, named: dict[str, float], base: np.ndarray | None = None) -> np.ndarray:
        """Glove angles from ``{short joint name: angle}`` over ``base`` (default: relaxed)."""
        q = np.zeros(self.glove.num_joints) if base is None else base.copy()
        for name, angle in named.items():
            q[self._index[name]] = angle
        return np.clip(q, self.glove.lower, self.glove.upper)

    def keypose(self, motion: str, gap: float = 0.0) -> np.ndarray:
        """The key pose of a motion; for pinches ``gap`` is the thumb-index fingertip distance."""
        relaxed = self.pose(_RELAXED)
        if motion == "power_grasp":
            return self.pose(_POWER)
        if motion in ("pinch", "tilted_thumb_pinch"):
            start = self.pose({**_PINCH_FINGERS, **_PINCH_THUMB}, relaxed)
            pinch = self._solve_pinch(start, gap, _THUMB_REACH + ("thumb_cmc_rotation",), _OPPOSITION)
            if motion == "tilted_thumb_pinch":
                pinch[self._index["thumb_cmc_rotation"]] -= TILT_RAD   # pad rolled back, supinated
            return self._solve_pinch(self.pose({}, pinch), gap, _THUMB_REACH, 0.0)
        if motion == "finger_wiggle":
            return relaxed
        raise ValueError(f"unknown motion {motion!r}; known: {MOTIONS}")

    def motion(self, motion: str, duration_s: float = 3.0, rate_hz: float = 60.0) -> GloveMotion:
        """Relaxed -> key pose (min-jerk, 35 %) -> hold (30 %) -> relaxed (35 %), with tremor;
        ``finger_wiggle`` instead waves each finger at its own phase."""
        times = np.arange(int(round(duration_s * rate_hz))) / rate_hz
        relaxed = self.pose(_RELAXED)
        if motion == "finger_wiggle":
            angles = np.repeat(relaxed[None], times.size, axis=0)
            for k, finger in enumerate(_FINGERS4):
                wave = 0.5 * (1 - np.cos(2 * np.pi * 1.1 * times - k * np.pi / 3))
                for joint, amplitude in (("mcp", 0.9), ("pip", 0.8), ("dip", 0.5)):
                    angles[:, self._index[f"{finger}_{joint}"]] += amplitude * wave
                angles[:, self._index[f"{finger}_abduction"]] += 0.12 * np.sin(2 * np.pi * 0.7 * times + k)
            angles[:, self._index["thumb_cmc_abduction"]] += 0.3 * (1 - np.cos(2 * np.pi * 0.8 * times))
            angles[:, self._index["thumb_mcp"]] += 0.25 * (1 - np.cos(2 * np.pi * 0.8 * times))
        else:
            key = self.keypose(motion)
            blend = _approach_hold_return(times / max(duration_s, 1e-9))
            angles = relaxed[None] + blend[:, None] * (key - relaxed)[None]
        angles += self._tremor(times)
        return GloveMotion(motion, times, np.clip(angles, self.glove.lower, self.glove.upper),
                           list(self.glove.joint_names))

    def _tremor(self, times: np.ndarray) -> np.ndarray:
        rng = np.random.default_rng([self.seed, len(self.glove.side)])
        n = self.glove.num_joints
        freq = rng.uniform(8.0, 12.0, (3, n))
        phase = rng.uniform(0, 2 * np.pi, (3, n))
        amp = rng.uniform(0.001, 0.003, (3, n))
        return np.sum(amp[:, None] * np.sin(2 * np.pi * freq[:, None] * times[None, :, None]
                                             + phase[:, None]), axis=0)

    def _solve_pinch(self, q: np.ndarray, gap: float, joints: tuple[str, ...],
                     opposition: float, iterations: int = 80) -> np.ndarray:
        """Move the thumb ``joints`` until the thumb fingertip is ``gap`` from the index one,
        with the pads turned toward each other by a soft ``opposition`` weight (damped least
        squares on a finite-difference Jacobian)."""
        cols = [self._index[n] for n in joints]

        def error(q):
            p, r = self.glove.fingertips(q)
            d = p[0] - p[1]
            reach = d - gap * d / max(np.linalg.norm(d), 1e-9)
            return np.concatenate([reach, opposition * (r[0][:, 0] + r[1][:, 0])])
        for _ in range(iterations):
            e = error(q)
            jac = np.zeros((e.size, len(cols)))
            for k, c in enumerate(cols):
                dq = q.copy()
                dq[c] += 1e-6
                jac[:, k] = (error(dq) - e) / 1e-6
            step = np.linalg.solve(jac.T @ jac + 1e-4 * np.eye(len(cols)), -jac.T @ e)
            step *= min(1.0, 0.2 / max(np.abs(step).max(), 1e-12))
            q = q.copy()
            q[cols] = np.clip(q[cols] + step, self.glove.lower[cols], self.glove.upper[cols])
            if np.abs(step).max() < 1e-7:
                break
        return q


def _min_jerk(s: np.ndarray) -> np.ndarray:
    s = np.clip(s, 0.0, 1.0)
    return s ** 3 * (10 - 15 * s + 6 * s * s)


def _approach_hold_return(phase: np.ndarray) -> np.ndarray:
    return np.where(phase < 0.35, _min_jerk(phase / 0.35),
                    np.where(phase < 0.65, 1.0, _min_jerk((1.0 - phase) / 0.35)))


def tracker_path(side: str, times: np.ndarray) -> np.ndarray:
    """Wrist tracker poses (N, 7) in the tracker world: a slow 10 cm loop with a gentle wrist turn."""
    sign = 1.0 if side == "left" else -1.0
    centre = np.array([0.45, 0.25 * sign, 1.05])
    w = 2 * np.pi * 0.2
    position = centre + 0.10 * np.stack([np.sin(w * times), 0.5 * np.sin(2 * w * times),
                                         0.3 * (1 - np.cos(w * times))], axis=1)
    angle = 0.25 * np.sin(w * times)
    axis = np.array([0.0, 0.0, 1.0])
    quat = np.concatenate([np.sin(angle / 2)[:, None] * axis, np.cos(angle / 2)[:, None]], axis=1)
    return np.concatenate([position, rotations.normalize(quat)], axis=1)


@dataclass(frozen=True)
class SessionSample:
    """One input sample of a generated teleoperation session.

    ``stream`` is a contract topic key (``glove/<side>``, ``tracker/<side>``, ``paddle``);
    ``values`` holds glove angles (ordered as ``names``), a tracker pose (7,) in the tracker
    world, or the paddle's Joy buttons.
    """

    time_s: float
    stream: str
    values: np.ndarray
    names: tuple[str, ...] = ()


PADDLE_BUTTONS = 5


def teleop_session(gloves: dict[str, GloveKinematics], duration_s: float = 12.0,
                   rate_hz: float = 60.0, paddle_rate_hz: float = 10.0, engage_button: int = 0,
                   seed: int = 0) -> list[SessionSample]:
    """Both hands cycling through every motion (3 s each), wrist trackers moving, and the
    paddle pressing ``engage`` once after 0.3 s; samples sorted by time."""
    samples: list[SessionSample] = []
    count = int(round(duration_s * rate_hz))
    times = np.arange(count) / rate_hz
    for k, (side, glove) in enumerate(sorted(gloves.items())):
        generator = HandMotionGenerator(glove, seed=seed + k)
        segments = [generator.motion(MOTIONS[i % len(MOTIONS)], 3.0, rate_hz).angles
                    for i in range(int(np.ceil(duration_s / 3.0)))]
        angles = np.concatenate(segments)[:count]
        names = tuple(glove.joint_names)
        poses = tracker_path(side, times)
        for t, a, p in zip(times, angles, poses):
            samples.append(SessionSample(float(t), f"glove/{side}", a, names))
            samples.append(SessionSample(float(t), f"tracker/{side}", p))
    for t in np.arange(int(duration_s * paddle_rate_hz)) / paddle_rate_hz:
        buttons = np.zeros(max(PADDLE_BUTTONS, engage_button + 1), dtype=np.int32)
        buttons[engage_button] = 1 if 0.3 <= t < 0.5 else 0
        samples.append(SessionSample(float(t), "paddle", buttons))
    samples.sort(key=lambda s: s.time_s)
    return samples
