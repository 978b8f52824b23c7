"""The simulation loop: physics steps, sim-time decimation of every output stream, real-time
pacing, the render pipeline and episode resets, in one thread. No ROS: outputs go to an
:class:`Outputs` object (the node publishes them; benchmarks and tests may count them).

Each stream fires on the first step at or after its next due time (multiples of its period
in integer nanoseconds), so its average rate is exact in sim time and a stamp is never off by
more than one physics step.

Lockstep (``config.lockstep``, :mod:`.lockstep`): the loop takes a step only when the policy's
newest permit allows it. Where it must stand still it first lets the render thread publish
every submitted frame, then announces the hold (sim time and the stamp of the newest sample of
every stream). A reset then starts every stream's schedule afresh at the episode start, so an
episode's samples fall on the same steps whatever the sim time at which it began.
"""
from __future__ import annotations

import threading
import time
from collections import deque
from collections.abc import Callable
from typing import Protocol, TypeVar

import mujoco
import numpy as np

from star_msgs_py.contract import SIDES
from star_msgs_py.episode_codec import EpisodeStatus

from .config import STREAMS, SimConfig
from .lockstep import LockstepGate
from .rendering import Intrinsics, RenderWorker, camera_intrinsics
from .simulator import Simulation

_BEHIND_RESYNC_S = 0.25   # real-time mode: further behind than this, stop trying to catch up
_MAX_FAILED_STEPS = 100   # consecutive failing steps before the loop gives up
T = TypeVar("T")


class Outputs(Protocol):
    """Where the loop's readings go. Called from the loop thread, camera frames from the
    render thread; arrays are the callee's to keep."""

    def clock(self, stamp_ns: int) -> None: ...
    def joint_states(self, stamp_ns: int, names: list[str], positions: np.ndarray,
                     velocities: np.ndarray) -> None: ...
    def ee_poses(self, stamp_ns: int, poses: dict[str, np.ndarray]) -> None: ...
    def object_poses(self, stamp_ns: int, poses: np.ndarray) -> None: ...
    def tactile(self, stamp_ns: int, readings: dict[str, tuple[np.ndarray, np.ndarray]]) -> None: ...
    def camera_frames(self, stamp_ns: int, frames: dict[str, np.ndarray],
                      intrinsics: dict[str, Intrinsics]) -> None: ...
    def episode_status(self, status: EpisodeStatus) -> None: ...
    def instruction(self, text: str) -> None: ...
    def warning(self, text: str) -> None: ...
    def lockstep_hold(self, session: int, epoch_ns: int, time_ns: int,
                      stamps: dict[str, int]) -> None: ...


class SimRunner:
    """Runs a :class:`Simulation` in a background thread and feeds an :class:`Outputs`."""

    def __init__(self, config: SimConfig, outputs: Outputs):
        self.config = config
        self.outputs = outputs
        self.realtime = config.realtime
        self.sim = Simulation(config)
        self.lock = threading.Lock()          # guards self.sim against command callbacks
        self.periods = {s: int(round(1e9 / config.rates[s])) for s in STREAMS}
        self.next_due = {s: 0 for s in STREAMS}
        self.intrinsics = camera_intrinsics(config.render)
        self.renderer: RenderWorker | None = None
        self._requests: deque[tuple[Callable[[], object], threading.Event, list]] = deque()
        self._stop = threading.Event()
        self._thread: threading.Thread | None = None
        self._bad_qacc = 0
        self.error: BaseException | None = None
        self.lockstep = (LockstepGate(config.lockstep_timeout_s, outputs.warning)
                         if config.lockstep else None)
        self.published: dict[str, int] = {}   # stream -> stamp of its newest sample this episode
        self._held: tuple[int, int] | None = None
        if self.lockstep is not None:
            self.lockstep.start_epoch(self.sim.time_ns)

    # -- lifecycle -----------------------------------------------------------------------------
    def start(self) -> "SimRunner":
        self._start_renderer()
        self.outputs.instruction(self.sim.task.instruction)
        self.outputs.episode_status(self.sim.episode_status())
        self._thread = threading.Thread(target=self._run, name="star-sim", daemon=True)
        self._thread.start()
        return self

    def stop(self) -> None:
        self._stop.set()
        if self.lockstep is not None:
            self.lockstep.wake()
        if self._thread is not None:
            self._thread.join(timeout=10.0)
        if self.renderer is not None:
            self.renderer.close()
            self.renderer = None

    def _start_renderer(self) -> None:
        def sink(stamp_ns: int, frames: dict[str, np.ndarray]) -> None:
            self.outputs.camera_frames(stamp_ns, frames, self.intrinsics)
            self.published["cameras"] = stamp_ns
        self.renderer = RenderWorker(self.sim.model, self.config.render, sink,
                                     self.outputs.warning)

    # -- requests from other threads -------------------------------------------------------------
    def command(self, fn: Callable[[Simulation], T]) -> T:
        """Run ``fn(sim)`` between two physics steps (from any thread) and return its result."""
        with self.lock:
            return fn(self.sim)

    def reset(self, task: str, seed: int, timeout: float = 60.0) -> None:
        """Load ``task`` (recompiling only if it changed) and reset it to ``seed``, in the loop
        thread; raises what the reset raised (e.g. an unknown task: the old one stays)."""
        def do_reset() -> None:
            if self.lockstep is not None and self.renderer is not None:
                self.renderer.wait_idle()      # the old episode's frames go out first
            if task != self.sim.task.name:
                self.sim.load(task)
                if self.renderer is not None:
                    self.renderer.close()
                    self._start_renderer()
            self.sim.reset(seed)
            if self.lockstep is not None:
                self.next_due = dict.fromkeys(STREAMS, self.sim.time_ns)
                self.published.clear()
                self.lockstep.start_epoch(self.sim.time_ns)
            self.outputs.instruction(self.sim.task.instruction)
            self.outputs.episode_status(self.sim.episode_status())
        self._call_in_loop(do_reset, timeout)

    def _call_in_loop(self, fn: Callable[[], object], timeout: float):
        done, box = threading.Event(), []
        if self._thread is None or not self._thread.is_alive():
            with self.lock:
                return fn()
        self._requests.append((fn, done, box))
        if self.lockstep is not None:
            self.lockstep.wake()
        if not done.wait(timeout):
            raise TimeoutError(f"the sim loop did not run the request within {timeout} s")
        if box and isinstance(box[0], BaseException):
            raise box[0]
        return box[0] if box else None

    # -- the loop ------------------------------------------------------------------------------
    def _run(self) -> None:
        self._anchor()
        failed = 0
        while not self._stop.is_set():
            while self._requests:
                fn, done, box = self._requests.popleft()
                try:
                    with self.lock:
                        box.append(fn())
                except Exception as exc:   # handed to the requesting thread
                    box.append(exc)
                done.set()
                self._anchor()
            if self.lockstep is not None and not self.lockstep.may_step(self.sim.time_ns):
                self._hold()
                self.lockstep.wait(self.sim.time_ns)
                continue
            try:
                self.step_once()
                failed = 0
            except Exception as exc:       # keep serving; give up only if it never recovers
                failed += 1
                self.error = exc
                self.outputs.warning(f"sim step failed ({failed} in a row): "
                                     f"{type(exc).__name__}: {exc}")
                if failed >= _MAX_FAILED_STEPS:
                    self.outputs.warning("sim loop stopped after repeated failures")
                    return
            if self.realtime:
                self._pace()

    def step_once(self) -> None:
        """One physics step and every stream that falls due with it."""
        sim = self.sim
        step_end = sim.time_ns + sim.dt_ns
        due = [s for s in STREAMS if step_end >= self.next_due[s]]
        slot = None
        if "cameras" in due and self.renderer is not None:
            slot = self.renderer.wait_for_slot(self._stop)
        with self.lock:
            sim.step(sense="tactile" in due)
            now = sim.time_ns
            for stream in due:
                while self.next_due[stream] <= now:
                    self.next_due[stream] += self.periods[stream]
            changed = "task_detection" in due and sim.detect()
            out = {}
            if "joint_states" in due:
                out["joint_states"] = sim.joint_state()
            if "ee_pose" in due:
                out["ee_pose"] = {side: sim.ee_pose(side) for side in SIDES}
                out["objects"] = sim.object_poses()
            if "tactile" in due:
                out["tactile"] = {side: sim.tactile(side) for side in SIDES}
            if "episode_status" in due or changed:
                out["episode_status"] = sim.episode_status()
            if slot is not None:
                self.renderer.submit(slot, sim.data, now)
            bad = sim.data.warning[mujoco.mjtWarning.mjWARN_BADQACC].number
        if bad > self._bad_qacc:
            self._bad_qacc = bad
            self.outputs.warning("physics became unstable and MuJoCo reset the state "
                                 f"(bad acceleration, {bad} time(s) so far)")
        for stream in due:
            if stream != "cameras":            # frames count once the render thread sent them
                self.published[stream] = now
        if "clock" in due:
            self.outputs.clock(now)
        if "joint_states" in out:
            self.outputs.joint_states(now, sim.joint_names, *out["joint_states"])
        if "ee_pose" in out:
            self.outputs.ee_poses(now, out["ee_pose"])
            self.outputs.object_poses(now, out["objects"])
        if "tactile" in out:
            self.outputs.tactile(now, out["tactile"])
        if "episode_status" in out:
            self.outputs.episode_status(out["episode_status"])

    def _hold(self) -> None:
        """Lockstep: standing still at this step; announce it once (after the render thread
        published every submitted frame, and with /clock at this very time)."""
        now, epoch = self.sim.time_ns, self.lockstep.epoch_ns
        if self._held == (epoch, now):
            return
        if self.renderer is not None and not self.renderer.wait_idle():
            self.outputs.warning("lockstep: the render thread did not finish within 10 s")
        if self.published.get("clock") != now:
            self.outputs.clock(now)
            self.published["clock"] = now
        self._held = (epoch, now)
        stamps = {s: t for s, t in self.published.items()
                  if s in ("joint_states", "ee_pose", "tactile", "cameras")}
        self.outputs.lockstep_hold(self.lockstep.session, epoch, now, stamps)

    def _anchor(self) -> None:
        self._wall0, self._sim0 = time.monotonic(), self.sim.time_ns

    def _pace(self) -> None:
        """Sleep while sim time is ahead of wall time; never sprint to catch up a backlog."""
        delay = self._wall0 + (self.sim.time_ns - self._sim0) / 1e9 - time.monotonic()
        if delay > 0.001:
            time.sleep(delay)
        elif delay < -_BEHIND_RESYNC_S:
            self._anchor()
