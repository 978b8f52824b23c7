"""Benchmark: the MuJoCo sim of the STAR robot on this machine.

1. Physics steps/s of each task scene with all 536 touch sensors computed every step, against
   the same model's bare mj_step with sensors off (the reference), and the sim's own step
   (sensors only on tactile samples), idle and with a hand pinching an object.
2. Milliseconds per rendered frame (render + read back) of each camera at native resolution
   and at 224x224, against an empty scene (floor only) at the same size.
3. Real-time factor of the whole node with every topic published at its contract rate and a
   subscriber in another process counting what arrives, at 224x224 and at native resolution:
   as fast as possible (capacity) and paced (realtime: true), against the physics-only rate.

    source scripts/env.sh && python bench/sim.py [--seconds 10]
"""
from __future__ import annotations

import argparse
import json
import os
import subprocess
import sys
import time
from pathlib import Path

import mujoco
import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parent))
sys.path.insert(0, str(Path(__file__).resolve().parent.parent / "tests"))
from _common import median, print_table, time_call  # noqa: E402

from star_msgs_py.contract import CAMERAS, TOPICS  # noqa: E402
from star_msgs_py.runtime import claim_domain_id, force_localhost_discovery  # noqa: E402
from star_sim_bridge.config import RenderSettings, SimConfig  # noqa: E402
from star_sim_bridge.rendering import CameraRig  # noqa: E402
from star_sim_bridge.simulator import Simulation  # noqa: E402
from star_sim_bridge.tasks.spec import available_tasks  # noqa: E402

SENSOR_OFF = int(mujoco.mjtDisableBit.mjDSBL_SENSOR)
PUBLISHED = [k for k, s in TOPICS.items() if not k.startswith(("glove/", "tracker/"))
             and s.qos != "command"]


def steps_per_second(step, n: int) -> float:
    step()
    start = time.perf_counter()
    for _ in range(n):
        step()
    return n / (time.perf_counter() - start)


def pinch_object(sim: Simulation) -> None:
    """The right hand pinching the task's first object in the air (contacts on the fingers)."""
    from sim_scripts import pinch_at
    point = pinch_at(sim, "right", np.array([0.45, -0.25, 0.98]))
    sim.teleport(objects={sim.task.objects[0]["name"]: (point, (1.0, 0.0, 0.0, 0.0))})


def bench_physics(n: int) -> None:
    rows = []
    for task in available_tasks():
        for scenario in ("idle", "pinch"):
            sim = Simulation(SimConfig.load(task=task, realtime=False))
            if scenario == "pinch":
                pinch_object(sim)
                for _ in range(50):
                    sim.step()
            model, data = sim.model, sim.data
            snapshot = mujoco.MjData(model)
            mujoco.mj_copyData(snapshot, model, data)

            def bare(flag: int):
                mujoco.mj_copyData(data, model, snapshot)
                model.opt.disableflags = (model.opt.disableflags & ~SENSOR_OFF) | flag
                return steps_per_second(lambda: mujoco.mj_step(model, data), n)
            reference = bare(SENSOR_OFF)
            all_sensors = bare(0)
            mujoco.mj_copyData(data, model, snapshot)
            every = max(1, round(SimConfig.load().rates["tactile"] ** -1 / sim.config.timestep))
            counter = iter(range(10 ** 9))
            ours = steps_per_second(lambda: sim.step(sense=next(counter) % every == 0), n)
            ncon = data.ncon
            rows.append([task, scenario, ncon, reference, all_sensors, all_sensors / reference,
                         ours, ours / reference, ours * sim.config.timestep])
    print_table(f"Physics, steps/s (timestep {SimConfig.load().timestep * 1e3:.0f} ms, {n} steps; "
                "reference: bare mj_step, sensors off)",
                ["task", "hands", "contacts", "reference", "536 touch every step", "ratio",
                 "sim step (touch at 30 Hz)", "ratio", "physics-only RTF"], rows)


def bench_render(repeats: int) -> None:
    sim = Simulation(SimConfig.load(task="stacked_book_retrieval", realtime=False))
    cameras = "".join(f'<camera name="{c}" pos="0 0 1"/>' for c in CAMERAS)
    empty = mujoco.MjModel.from_xml_string(
        '<mujoco><visual><global offwidth="1280" offheight="800"/></visual><worldbody>'
        f'<geom type="plane" size="5 5 0.1"/>{cameras}</worldbody></mujoco>')
    empty_data = mujoco.MjData(empty)
    mujoco.mj_forward(empty, empty_data)
    rows = []
    for label, settings in (("native", RenderSettings()), ("224x224", RenderSettings(224, 224))):
        times = {}
        for key, model, data in (("scene", sim.model, sim.data), ("empty", empty, empty_data)):
            rig = CameraRig(model, settings)
            rig.capture(data, 0)
            times[key] = {c: median(time_call(lambda c=c: rig.render(0, c), repeats=repeats))
                          for c in CAMERAS}
            rig.close()
        for camera in CAMERAS:
            w, h = settings.size(CAMERAS[camera])
            ms, ref = times["scene"][camera] * 1e3, times["empty"][camera] * 1e3
            rows.append([camera, f"{w}x{h}", ms, ref, ms / ref])
        total = sum(times["scene"].values()) * 1e3
        rows.append([f"all 3 ({label})", "", total, sum(times["empty"].values()) * 1e3,
                     f"{1000 / total:.0f} frame sets/s"])
    print_table(f"Rendering, ms per frame (render + read back, median of {repeats}; software GL, "
                "shadows/MSAA/reflections off; reference: empty scene)",
                ["camera", "size", "scene ms", "empty ms", "ratio"], rows)


COUNTER = r"""
import json, sys, rclpy
from rclpy.qos import QoSProfile, ReliabilityPolicy
from star_msgs_py.contract import TOPICS, message_class
from star_msgs_py.qos import subscriber_qos
from star_msgs_py.runtime import force_localhost_discovery, SpinThread
force_localhost_discovery()
rclpy.init()
node = rclpy.create_node("bench_counter")
counts = {k: 0 for k in json.loads(sys.argv[1])}
for k in counts:
    spec = TOPICS[k]
    qos = (QoSProfile(depth=200, reliability=ReliabilityPolicy.BEST_EFFORT)
           if spec.qos in ("sensor", "state") else subscriber_qos(spec))
    node.create_subscription(message_class(spec.msg_type), spec.name,
                             lambda _m, k=k: counts.__setitem__(k, counts[k] + 1), qos, raw=True)
spin = SpinThread([node]).start()
print("ready", flush=True)
sys.stdin.readline()
counts.update({k: 0 for k in counts})
print("counting", flush=True)
sys.stdin.readline()
print(json.dumps(counts), flush=True)
spin.stop(); node.destroy_node(); rclpy.shutdown()
"""


class TopicCounter:
    """A subscriber process counting (raw, undecoded) messages on every published topic."""

    def __init__(self):
        self.proc = subprocess.Popen([sys.executable, "-c", COUNTER, json.dumps(PUBLISHED)],
                                     stdin=subprocess.PIPE, stdout=subprocess.PIPE, text=True)
        self._expect("ready")

    def _expect(self, word: str) -> None:
        line = self.proc.stdout.readline().strip()
        if line != word:
            raise RuntimeError(f"topic counter said {line!r}, expected {word!r}")

    def start(self) -> None:
        self.proc.stdin.write("go\n")
        self.proc.stdin.flush()
        self._expect("counting")

    def stop(self) -> dict[str, int]:
        self.proc.stdin.write("stop\n")
        self.proc.stdin.flush()
        counts = json.loads(self.proc.stdout.readline())
        self.proc.wait(timeout=30)
        return counts


def bench_node(seconds: float) -> None:
    import rclpy
    from rclpy.parameter import Parameter

    from star_msgs_py.runtime import SpinThread
    from star_sim_bridge.sim_node import SimNode

    physics = Simulation(SimConfig.load(task="earbud_flipping", realtime=False))
    reference = steps_per_second(physics.step, 2000) * physics.config.timestep
    rows = []
    rclpy.init()
    try:
        for label, width, height in (("224x224", 224, 224), ("native", 0, 0)):
            for realtime in (False, True):
                counter = TopicCounter()
                node = SimNode(parameter_overrides=[
                    Parameter("realtime", value=realtime), Parameter("render_width", value=width),
                    Parameter("render_height", value=height)])
                spin = SpinThread([node]).start()
                time.sleep(2.0)                                   # discovery, warm-up
                counter.start()
                sent0 = dict(node.published)
                sim0, wall0 = node.runner.sim.time_ns, time.monotonic()
                time.sleep(seconds)
                sim1, wall1 = node.runner.sim.time_ns, time.monotonic()
                sent = {k: node.published[k] - sent0.get(k, 0) for k in PUBLISHED}
                counts = counter.stop()
                node.runner.stop()
                time.sleep(0.3)   # queued callbacks finish before the node goes
                spin.stop()
                node.destroy_node()
                sim_s = (sim1 - sim0) / 1e9
                rtf = sim_s / (wall1 - wall0)
                rated = [k for k in PUBLISHED if TOPICS[k].rate_hz]
                sent_ratio = {k: sent[k] / sim_s / TOPICS[k].rate_hz for k in rated}
                got_ratio = {k: counts[k] / sim_s / TOPICS[k].rate_hz for k in rated}
                low_sent = min(sent_ratio, key=sent_ratio.get)
                low_got = min(got_ratio, key=got_ratio.get)
                rows.append([label, "true" if realtime else "false (max)", rtf, rtf / reference,
                             f"{low_sent} {sent_ratio[low_sent]:.2f}x",
                             f"{low_got} {got_ratio[low_got]:.2f}x"])
    finally:
        rclpy.shutdown()
    print_table(f"Sim node, every contract topic published, a subscriber in another process "
                f"({seconds:.0f} s wall per row; rates per sim second over the contract rate; "
                f"reference: physics-only RTF {reference:.1f})",
                ["cameras", "realtime", "RTF", "RTF / physics-only", "lowest topic sent",
                 "lowest topic received"], rows)


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    parser.add_argument("--seconds", type=float, default=10.0, help="wall seconds per node run")
    parser.add_argument("--steps", type=int, default=2000, help="physics steps per measurement")
    args = parser.parse_args()
    force_localhost_discovery()
    claim_domain_id()
    os.environ.setdefault("MUJOCO_GL", "egl")
    bench_physics(args.steps)
    bench_render(repeats=20)
    bench_node(args.seconds)


if __name__ == "__main__":
    main()
