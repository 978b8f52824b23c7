"""Offscreen rendering of the robot's cameras, pipelined with the physics.

The physics thread only snapshots the scene (``mjv_updateScene``, cheap) into one of two
buffers; a render thread owning the GL context rasterizes the other and hands the frames on.
MuJoCo releases the GIL while it renders, so on two cores physics and rendering overlap. When
both buffers are busy the physics thread waits: frames are never dropped, so camera rates
hold exactly in sim time and only the real-time factor pays for slow rendering.
"""
from __future__ import annotations

import queue
import threading
from collections.abc import Callable
from dataclasses import dataclass

import mujoco
import numpy as np

from star_msgs_py.contract import CAMERAS

from .config import RenderSettings
from .description.robot import load_robot_spec

_FRAME_SLOTS = 2


@dataclass(frozen=True)
class Intrinsics:
    """Pinhole intrinsics of a rendered image (pixel centres at integer coordinates)."""

    width: int
    height: int
    fx: float
    fy: float
    cx: float
    cy: float


def camera_intrinsics(settings: RenderSettings) -> dict[str, Intrinsics]:
    """Intrinsics of every camera at the size it renders: the native focal length scaled per
    axis (a 1280x800 view rendered at 224x224 keeps its full field of view)."""
    cameras = load_robot_spec()["cameras"]
    result = {}
    for name, cam in CAMERAS.items():
        focal = float(cameras["head_camera" if name == "head_camera" else "wrist_camera"]["focal_px"])
        width, height = settings.size(cam)
        result[name] = Intrinsics(width, height, focal * width / cam.width,
                                  focal * height / cam.height, width / 2 - 0.5, height / 2 - 0.5)
    return result


class CameraRig:
    """GL context, scenes and buffers for the robot's cameras; use from one thread only,
    except :meth:`capture`, which only reads MuJoCo data (call it where the physics runs)."""

    def __init__(self, model: mujoco.MjModel, settings: RenderSettings):
        self.model = model
        self.settings = settings
        self.intrinsics = camera_intrinsics(settings)
        width = max(i.width for i in self.intrinsics.values())
        height = max(i.height for i in self.intrinsics.values())
        if width > model.vis.global_.offwidth or height > model.vis.global_.offheight:
            raise ValueError(f"render size {width}x{height} exceeds the model's offscreen buffer "
                             f"{model.vis.global_.offwidth}x{model.vis.global_.offheight}")
        model.vis.quality.offsamples = settings.msaa_samples
        self.gl = mujoco.GLContext(width, height)
        self.gl.make_current()
        self.context = mujoco.MjrContext(model, mujoco.mjtFontScale.mjFONTSCALE_100)
        mujoco.mjr_setBuffer(mujoco.mjtFramebuffer.mjFB_OFFSCREEN, self.context)
        self.option = mujoco.MjvOption()
        self.option.sitegroup[:] = 0          # sites (taxels, fingertips, frames) stay invisible
        self.perturb = mujoco.MjvPerturb()
        self.cameras = {}
        for name in CAMERAS:
            cam = mujoco.MjvCamera()
            cam.type = mujoco.mjtCamera.mjCAMERA_FIXED
            cam.fixedcamid = mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_CAMERA, name)
            self.cameras[name] = cam
        self.scenes = [{name: self._scene() for name in CAMERAS} for _ in range(_FRAME_SLOTS)]
        self.pixels = {name: np.empty((i.height, i.width, 3), dtype=np.uint8)
                       for name, i in self.intrinsics.items()}

    def _scene(self) -> mujoco.MjvScene:
        scene = mujoco.MjvScene(self.model, maxgeom=2000)
        scene.flags[mujoco.mjtRndFlag.mjRND_SHADOW] = self.settings.shadows
        scene.flags[mujoco.mjtRndFlag.mjRND_REFLECTION] = self.settings.reflections
        scene.flags[mujoco.mjtRndFlag.mjRND_SKYBOX] = self.settings.skybox
        return scene

    def capture(self, data: mujoco.MjData, slot: int) -> None:
        """Snapshot what every camera sees now into buffer ``slot``."""
        for name, scene in self.scenes[slot].items():
            mujoco.mjv_updateScene(self.model, data, self.option, self.perturb,
                                   self.cameras[name], mujoco.mjtCatBit.mjCAT_ALL, scene)

    def render(self, slot: int, name: str) -> np.ndarray:
        """Rasterize one camera of buffer ``slot``: a top-down (H, W, 3) uint8 view (no copy of
        the rig's bottom-up buffer is kept; the view is valid until the next render)."""
        i = self.intrinsics[name]
        viewport = mujoco.MjrRect(0, 0, i.width, i.height)
        mujoco.mjr_render(viewport, self.scenes[slot][name], self.context)
        mujoco.mjr_readPixels(self.pixels[name], None, viewport, self.context)
        return self.pixels[name][::-1]

    def close(self) -> None:
        self.context.free()
        self.gl.free()


FrameSink = Callable[[int, dict[str, np.ndarray]], None]
"""Called in the render thread with (stamp_ns, camera name -> top-down rgb view)."""


class RenderWorker:
    """A render thread with a :class:`CameraRig`; frames go to ``sink`` in submission order.
    A frame that fails (to render or in ``sink``) is reported to ``on_error`` and skipped."""

    def __init__(self, model: mujoco.MjModel, settings: RenderSettings, sink: FrameSink,
                 on_error: Callable[[str], None]):
        self.sink = sink
        self.on_error = on_error
        self._free: queue.Queue[int] = queue.Queue()
        self._jobs: queue.Queue[tuple[int, int] | None] = queue.Queue()
        self._ready = threading.Event()
        self._done = threading.Condition()
        self._submitted = self._finished = 0      # frames queued / handed to the sink (or failed)
        self._error: BaseException | None = None
        self.rig: CameraRig | None = None
        self._thread = threading.Thread(target=self._run, args=(model, settings),
                                        name="star-render", daemon=True)
        self._thread.start()
        self._ready.wait()
        if self._error is not None:
            raise RuntimeError(f"offscreen rendering failed to start: {self._error}") from self._error
        for slot in range(_FRAME_SLOTS):
            self._free.put(slot)

    def _run(self, model, settings) -> None:
        try:
            self.rig = CameraRig(model, settings)
        except BaseException as exc:   # reported to the constructor's caller
            self._error = exc
            self._ready.set()
            return
        self._ready.set()
        try:
            while (job := self._jobs.get()) is not None:
                slot, stamp_ns = job
                freed = False
                try:
                    frames = {name: self.rig.render(slot, name) for name in CAMERAS}
                    self._free.put(slot)
                    freed = True
                    self.sink(stamp_ns, frames)
                except Exception as exc:   # keep rendering; the physics waits on free slots
                    if not freed:
                        self._free.put(slot)
                    self.on_error(f"camera frame at {stamp_ns} ns dropped: "
                                  f"{type(exc).__name__}: {exc}")
                with self._done:
                    self._finished += 1
                    self._done.notify_all()
        finally:
            self.rig.close()

    def wait_for_slot(self, stop: threading.Event | None = None) -> int | None:
        """Block until a buffer is free (the render thread is at most one frame behind); None
        once ``stop`` is set (a render thread that fell behind never holds a stop up)."""
        while True:
            try:
                return self._free.get(timeout=0.05)
            except queue.Empty:
                if stop is not None and stop.is_set():
                    return None

    def submit(self, slot: int, data: mujoco.MjData, stamp_ns: int) -> None:
        """Snapshot ``data`` into ``slot`` (from :meth:`wait_for_slot`) and queue its render."""
        self.rig.capture(data, slot)
        with self._done:
            self._submitted += 1
        self._jobs.put((slot, stamp_ns))

    def wait_idle(self, timeout: float = 10.0) -> bool:
        """Block until every submitted frame has been handed to the sink (lockstep: what the
        sim announces as published must be); False if that took longer than ``timeout``."""
        with self._done:
            return self._done.wait_for(lambda: self._finished >= self._submitted, timeout)

    def close(self) -> None:
        """Render what was submitted, then stop the thread and free the GL context."""
        self._jobs.put(None)
        self._thread.join(timeout=10.0)
