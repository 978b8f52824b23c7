"""One MP4 per evaluation trial: what the robot saw and felt, and how far the task got.

:class:`TrialVideo` is a node of the evaluation session: it subscribes to the three cameras,
both tactile clouds and the episode status like any other node, and between
:meth:`~TrialVideo.begin` and :meth:`~TrialVideo.end` of a trial writes one frame per camera
frame set (all three cameras of one stamp): the cameras and both hands' tactile images
(``star_msgs_py.taxels``, force coloured) side by side, under a band with the task, seed,
episode time and one box per subtask (green once completed, as of that frame). Frames are
composed and encoded (H.264 through PyAV, FFmpeg's library, rather than by hand) in a thread of
their own, so the executor never waits for the encoder.
"""
from __future__ import annotations

import queue
import threading
from pathlib import Path

import cv2
import numpy as np
from rclpy.node import Node

from star_msgs_py import contract
from star_msgs_py.contract import CAMERAS, SIDES
from star_msgs_py.episode_codec import EpisodeStatus, decode_episode_status
from star_msgs_py.errors import ContractError
from star_msgs_py.image_codec import decode_image
from star_msgs_py.qos import subscriber_qos
from star_msgs_py.stamps import stamp_to_ns
from star_msgs_py.tactile_codec import decode_tactile
from star_msgs_py.taxels import TaxelLayout, default_layout

PANEL = 224            # every panel is shown at 224 x 224 (the tactile image's size)
BAND = 44              # text band on top
RATE_HZ = 30.0
MAX_FORCE_N = 3.0      # tactile colour scale


def tactile_panel(layout: TaxelLayout, forces: np.ndarray | None) -> np.ndarray:
    """A hand's tactile image as RGB: taxels grey, force coloured (inferno, 0..3 N)."""
    out = np.zeros((PANEL, PANEL, 3), np.uint8)
    if forces is None:
        return out
    image = layout.tactile_image(forces)
    present, force = image[..., 0] > 0, np.clip(image[..., 2] / MAX_FORCE_N, 0, 1)
    colour = cv2.applyColorMap((force * 255).astype(np.uint8), cv2.COLORMAP_INFERNO)[..., ::-1]
    out[present] = 60
    touched = present & (force > 0)
    out[touched] = colour[touched]
    return cv2.resize(out, (PANEL, PANEL), interpolation=cv2.INTER_NEAREST)


def compose(cameras: dict[str, np.ndarray], tactile: dict[str, np.ndarray | None],
            status: EpisodeStatus | None, title: str, t_s: float,
            layout: TaxelLayout) -> np.ndarray:
    """One video frame (BAND + PANEL, 5 * PANEL, 3) uint8 RGB."""
    panels = [cv2.resize(cameras[c], (PANEL, PANEL), interpolation=cv2.INTER_AREA)
              for c in CAMERAS] + [tactile_panel(layout, tactile.get(s)) for s in SIDES]
    labels = [c.replace("_camera", "") for c in CAMERAS] + [f"{s} touch" for s in SIDES]
    body = np.concatenate(panels, axis=1)
    for k, label in enumerate(labels):
        cv2.putText(body, label, (k * PANEL + 4, 14), cv2.FONT_HERSHEY_SIMPLEX, 0.4,
                    (255, 255, 0), 1, cv2.LINE_AA)
    band = np.full((BAND, body.shape[1], 3), 24, np.uint8)
    cv2.putText(band, f"{title}   t = {t_s:6.2f} s", (6, 16), cv2.FONT_HERSHEY_SIMPLEX, 0.45,
                (255, 255, 255), 1, cv2.LINE_AA)
    if status is not None:
        x = 6
        for name, done in zip(status.subtasks, status.completed):
            width = 8 + 7 * len(name)
            cv2.rectangle(band, (x, 23), (x + width, 40), (40, 170, 60) if done else (90, 90, 90), -1)
            cv2.putText(band, name, (x + 4, 36), cv2.FONT_HERSHEY_SIMPLEX, 0.38, (255, 255, 255),
                        1, cv2.LINE_AA)
            x += width + 6
    return np.concatenate([band, body], axis=0)


class _Mp4:
    """An H.264 MP4 at 30 fps written with PyAV; ``pts`` in frames."""

    def __init__(self, path: Path, width: int, height: int):
        import av

        self.container = av.open(str(path), mode="w")
        self.stream = self.container.add_stream("libx264", rate=int(RATE_HZ))
        self.stream.width, self.stream.height, self.stream.pix_fmt = width, height, "yuv420p"
        self.stream.options = {"preset": "ultrafast", "crf": "26"}
        self.frames, self._pts = 0, -1

    def write(self, rgb: np.ndarray, pts: int) -> None:
        import av

        frame = av.VideoFrame.from_ndarray(np.ascontiguousarray(rgb), format="rgb24")
        frame.pts = self._pts = max(pts, self._pts + 1)
        for packet in self.stream.encode(frame):
            self.container.mux(packet)
        self.frames += 1

    def close(self) -> None:
        for packet in self.stream.encode():
            self.container.mux(packet)
        self.container.close()


class TrialVideo(Node):
    """Records one MP4 per trial into ``directory`` (a TrialRunner observer)."""

    def __init__(self, directory: str | Path, **node_kwargs):
        super().__init__("star_eval_video", **node_kwargs)
        self.directory = Path(directory)
        self.directory.mkdir(parents=True, exist_ok=True)
        self.layout = default_layout()
        self.dropped = 0
        self._lock = threading.Lock()
        self._trial: dict | None = None
        self._pending: dict[int, dict[str, np.ndarray]] = {}
        self._tactile: dict[str, np.ndarray] = {}
        self._status: EpisodeStatus | None = None
        self._jobs: queue.Queue = queue.Queue(maxsize=256)
        self._thread: threading.Thread | None = None
        for camera in CAMERAS:
            self._subscribe(f"{camera}/image", lambda m, c=camera: self._on_image(c, m))
        for side in SIDES:
            self._subscribe(f"{side}_hand/tactile", lambda m, s=side: self._on_tactile(s, m))
        self._subscribe("episode/status", self._on_status)

    def _subscribe(self, key: str, callback) -> None:
        spec = contract.topic(key)
        self.create_subscription(contract.message_class(spec.msg_type), spec.name, callback,
                                 subscriber_qos(spec))

    # -- subscriptions ----------------------------------------------------------------------------
    def _on_status(self, msg) -> None:
        try:
            self._status = decode_episode_status(msg)
        except ContractError:
            pass

    def _on_tactile(self, side: str, msg) -> None:
        try:
            forces = decode_tactile(msg)[0]
        except ContractError:
            return
        with self._lock:
            self._tactile[side] = forces

    def _on_image(self, camera: str, msg) -> None:
        stamp = stamp_to_ns(msg.header.stamp)
        with self._lock:
            trial = self._trial
            if trial is None or stamp < trial["start_ns"]:
                return
            try:
                pixels = np.array(decode_image(msg, as_rgb=True))
            except ContractError:
                return
            frames = self._pending.setdefault(stamp, {})
            frames[camera] = pixels
            if len(frames) < len(CAMERAS):
                return
            for old in [t for t in self._pending if t <= stamp]:
                del self._pending[old]
            job = (stamp, frames, dict(self._tactile), self._status)
        try:
            self._jobs.put_nowait(job)
        except queue.Full:
            self.dropped += 1

    # -- trials -----------------------------------------------------------------------------------
    def begin(self, task: str, seed: int, episode_start_ns: int) -> None:
        path = self.directory / f"{task}_seed{seed}.mp4"
        k = 1
        while path.exists():
            k += 1
            path = self.directory / f"{task}_seed{seed}_{k}.mp4"
        trial = {"path": path, "start_ns": episode_start_ns, "title": f"{task}  seed {seed}"}
        self._jobs = queue.Queue(maxsize=256)
        self._thread = threading.Thread(target=self._write, args=(trial, self._jobs),
                                        name="star-eval-video", daemon=True)
        self._thread.start()
        with self._lock:
            self._pending.clear()
            self._trial = trial

    def end(self, result) -> dict:
        """Stop taking frames, finish the file; the trial report's entries."""
        with self._lock:
            trial, self._trial = self._trial, None
        self._jobs.put(None)
        self._thread.join(timeout=120.0)
        return {"video": str(trial["path"]), "video_frames": trial.get("frames", 0)}

    def _write(self, trial: dict, jobs: queue.Queue) -> None:
        mp4 = None
        period = 1e9 / RATE_HZ
        while (job := jobs.get()) is not None:
            stamp, cameras, tactile, status = job
            if status is not None and status.episode_start_ns == trial["start_ns"]:
                status = status.as_of(stamp)
            else:
                status = None
            frame = compose(cameras, tactile, status, trial["title"],
                            (stamp - trial["start_ns"]) / 1e9, self.layout)
            if mp4 is None:
                mp4 = _Mp4(trial["path"], frame.shape[1], frame.shape[0])
            mp4.write(frame, int(round((stamp - trial["start_ns"]) / period)))
        if mp4 is not None:
            mp4.close()
            trial["frames"] = mp4.frames
