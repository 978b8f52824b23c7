"""Policy node benchmark: observation in -> command out through DDS, and the command rate, with
the ``cpu`` preset, next to the bare ``VTLAPolicy.infer`` time measured in the same run.

The policy node runs in its own process (``python -m star_policy.infer_node``, wall clock);
this process publishes every observation topic at its contract rate (three native-resolution
raw cameras, both tactile clouds, 100 Hz ``/joint_states``, both ``ee_pose``, the instruction)
and listens to ``ee_command`` (the command rate). Latency is the node's own measurement (its
stats lines, a median every 10 s): from the newest observation's header stamp (this process's
wall clock when it published it) to when the node published the first command of the chunk
computed from it. It includes the inbound DDS transport, decoding, waiting for the replan
point's newest observation, the model, and the wait for the next 30 Hz tick. Reference:
``VTLAPolicy.infer`` on the same inputs in this process (ratio = what the node adds). The
checkpoint's action statistics keep its targets within ~10 um of the published state.

Usage: ``python bench/policy_node.py [--seconds 20] [--image-scale 1.0] [--replan-steps 10]``
"""
from __future__ import annotations

import argparse
import os
import re
import subprocess
import sys
import tempfile
import threading
import time
from pathlib import Path

import numpy as np
import torch

sys.path.insert(0, str(Path(__file__).resolve().parent))
from _common import median, percentile, print_table, time_call  # noqa: E402

from star_msgs_py.runtime import claim_domain_id, force_localhost_discovery  # noqa: E402

INSTRUCTION = "pick up the can and drop it in the trash can"
POSES = {"left": [0.5, 0.3, 0.9, 0, 0, 0, 1.0], "right": [0.4, -0.3, 0.9, 0, 0, 0, 1.0]}
HAND = 0.2                                     # every published hand joint (rad)


def bench_checkpoint(directory: Path) -> Path:
    """The ``cpu`` preset (untrained, w/o VTP) with action statistics of targets within ~10 um
    of the published state."""
    from star_msgs_py.vectors import ACTIVE_DIM, EE_SLICES
    from star_policy.model.checkpoint import save_checkpoint
    from star_policy.model.config import load_config
    from star_policy.model.normalization import NormStats, VectorStats
    from star_policy.model.tokenizer import BuiltinTokenizer
    from star_policy.model.vtla import VTLAModel

    rng = np.random.default_rng(0)
    published = np.zeros(64)
    published[:ACTIVE_DIM] = HAND
    for side, ee in EE_SLICES.items():
        published[ee] = POSES[side]
    targets = np.tile(published, (1000, 1))
    targets[:, :ACTIVE_DIM] += rng.normal(0.0, 1e-5, (1000, ACTIVE_DIM))
    state = np.zeros((1000, 64))
    state[:, :ACTIVE_DIM] = rng.uniform(-1.0, 1.0, (1000, ACTIVE_DIM))
    stats = NormStats(VectorStats.from_data(state), VectorStats.from_data(targets))
    torch.manual_seed(0)
    model = VTLAModel(load_config("cpu", ablation="wo_vtp"))
    return save_checkpoint(directory, model, stats, BuiltinTokenizer())


class ObservationPublisher:
    """Every observation stream at its contract rate from a thread, stamped when published."""

    def __init__(self, node, image_scale: float):
        from star_msgs_py.contract import CAMERAS, SIDES, TOPICS, hand_joint_names, message_class
        from star_msgs_py.image_codec import encode_image
        from star_msgs_py.joint_codec import encode_joint_state
        from star_msgs_py.qos import qos_for
        from star_msgs_py.tactile_codec import encode_tactile
        from std_msgs.msg import String

        rng = np.random.default_rng(1)

        def pub(key):
            spec = TOPICS[key]
            return node.create_publisher(message_class(spec.msg_type), spec.name, qos_for(spec))
        self.images = {name: (pub(f"{name}/image"), encode_image(rng.integers(
            0, 256, (int(cam.height * image_scale), int(cam.width * image_scale), 3),
            dtype=np.uint8))) for name, cam in CAMERAS.items()}
        forces = rng.uniform(0.0, 2.0, 268).astype(np.float32)
        positions = rng.normal(0.0, 0.02, (268, 3)).astype(np.float32)
        self.tactile = {s: (pub(f"{s}_hand/tactile"), encode_tactile(forces, positions))
                        for s in SIDES}
        names = [n for s in SIDES for n in hand_joint_names(s)]
        self.joints = (pub("joint_states"), encode_joint_state(names, np.full(20, HAND),
                                                               np.zeros(20)))
        self.poses = {s: pub(f"{s}_arm/ee_pose") for s in SIDES}
        self.instruction = pub("instruction")
        self.instruction.publish(String(data=INSTRUCTION))
        self._stop = threading.Event()
        self._thread = threading.Thread(target=self._run, daemon=True)
        self.frame_bytes = sum(len(m.data) for _, m in self.images.values())

    def start(self) -> "ObservationPublisher":
        self._thread.start()
        return self

    def stop(self) -> None:
        self._stop.set()
        self._thread.join()

    def _run(self) -> None:
        from star_msgs_py.pose_codec import encode_pose
        from star_msgs_py.stamps import ns_to_stamp

        start = time.monotonic()
        tick = 0
        while not self._stop.is_set():
            now_ns = time.time_ns()
            stamp = ns_to_stamp(now_ns)
            self.joints[1].header.stamp = stamp
            self.joints[0].publish(self.joints[1])
            if tick % 10 in (0, 3, 7):                    # 30 Hz of the 100 Hz grid
                for publisher, msg in (*self.images.values(), *self.tactile.values()):
                    msg.header.stamp = stamp
                    publisher.publish(msg)
                for side, publisher in self.poses.items():
                    publisher.publish(encode_pose(np.array(POSES[side]), stamp_ns=now_ns,
                                                  frame_id="base_link"))
            tick += 1
            delay = start + tick / 100.0 - time.monotonic()
            if delay > 0:
                time.sleep(delay)


def bare_infer(checkpoint: Path, repeats: int) -> list[float]:
    from star_msgs_py.contract import CAMERAS
    from star_msgs_py.taxels import default_layout
    from star_policy.model.policy import VTLAPolicy

    rng = np.random.default_rng(2)
    policy = VTLAPolicy.from_checkpoint(checkpoint)
    images = {n: rng.integers(0, 256, (224, 224, 3), dtype=np.uint8) for n in CAMERAS}
    tactile = default_layout().tactile_image(rng.uniform(0.0, 2.0, (2, 268)).astype(np.float32))
    state = np.zeros(64, np.float32)
    state[[6, 13]] = 1.0
    return time_call(lambda: policy.infer(images, tactile, state, INSTRUCTION), repeats=repeats)


def cpu_seconds(pid: int) -> float:
    fields = Path(f"/proc/{pid}/stat").read_text().rsplit(")", 1)[1].split()
    return (int(fields[11]) + int(fields[12])) / os.sysconf("SC_CLK_TCK")


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--seconds", type=float, default=20.0, help="measured window")
    parser.add_argument("--image-scale", type=float, default=1.0, help="camera size vs native")
    parser.add_argument("--replan-steps", type=int, default=10)
    parser.add_argument("--repeats", type=int, default=20, help="bare infer calls")
    parser.add_argument("--threads", type=int, default=0,
                        help="the node's torch threads (inference.num_threads; 0: torch default)")
    args = parser.parse_args()
    force_localhost_discovery()
    claim_domain_id()
    import rclpy
    from geometry_msgs.msg import PoseStamped
    from rclpy.node import Node

    from star_msgs_py.contract import TOPICS
    from star_msgs_py.qos import subscriber_qos
    from star_msgs_py.runtime import SpinThread

    work = Path(tempfile.mkdtemp(prefix="star_bench_policy_"))
    checkpoint = bench_checkpoint(work / "ckpt")
    before = bare_infer(checkpoint, args.repeats)
    node_proc = subprocess.Popen(
        [sys.executable, "-m", "star_policy.infer_node", "--ros-args",
         "-p", f"checkpoint:={checkpoint}", "-p", f"replan_steps:={args.replan_steps}",
         "-p", "limits.max_ee_step_m:=1000.0", "-p", "limits.max_chunk_offset_m:=1000.0",
         "-p", f"inference.num_threads:={args.threads}"],
        env=os.environ.copy(), stdout=subprocess.DEVNULL, stderr=open(work / "node.log", "w"))
    context = rclpy.Context()
    rclpy.init(context=context)
    node = Node("star_bench_policy", context=context)
    received: list[float] = []                        # receive wall s of each command
    spec = TOPICS["left_arm/ee_command"]
    node.create_subscription(PoseStamped, spec.name, lambda m: received.append(time.time()),
                             subscriber_qos(spec))
    spin = SpinThread([node], context=context).start()
    publisher = ObservationPublisher(node, args.image_scale).start()
    try:
        deadline = time.monotonic() + 120.0
        while len(received) < 30:                     # model loaded, chunks flowing
            if time.monotonic() > deadline or node_proc.poll() is not None:
                raise RuntimeError(f"the policy node sent no commands; see {work / 'node.log'}")
            time.sleep(0.1)
        first, cpu0, t0 = len(received), cpu_seconds(node_proc.pid), time.monotonic()
        time.sleep(args.seconds)
        window = received[first:]
        cpu = (cpu_seconds(node_proc.pid) - cpu0) / (time.monotonic() - t0)
    finally:
        publisher.stop()
        node_proc.terminate()
        node_proc.wait(timeout=30)
        spin.stop()
        node.destroy_node()
        context.try_shutdown()
    after = bare_infer(checkpoint, args.repeats)
    rate = (len(window) - 1) / (window[-1] - window[0])
    stats = [line.split("]: ", 1)[1] for line in (work / "node.log").read_text().splitlines()
             if "]: stats: " in line]
    latencies = [float(m.group(1)) for m in (re.search(r"first command (\d+) ms", s) for s in stats)
                 if m] or [float("nan")]
    bare = before + after
    node_ms, bare_ms = median(latencies), 1e3 * median(bare)
    print(f"load average {os.getloadavg()[0]:.1f}, OMP_WAIT_POLICY={os.environ.get('OMP_WAIT_POLICY')}, "
          f"torch threads {torch.get_num_threads()}, camera payload {publisher.frame_bytes * 30 / 1e6:.0f} MB/s")
    print_table("Policy node (cpu preset) vs bare VTLAPolicy.infer", ["measurement", "median ms", "p90 ms", "n"], [
        ["bare VTLAPolicy.infer, 224x224 inputs, this process (before / after the node)",
         f"{1e3 * median(before):.1f} / {1e3 * median(after):.1f}",
         f"{1e3 * percentile(before, 90):.1f} / {1e3 * percentile(after, 90):.1f}", len(bare)],
        ["node: observation published -> first command of its chunk (node's 10 s medians)",
         node_ms, percentile(latencies, 90), len(latencies)],
        ["ratio node / bare (medians)", f"{node_ms / bare_ms:.2f}x", "", ""],
        [f"node command rate (goal 30 Hz), replan every {args.replan_steps} steps",
         f"{rate:.1f} Hz", "", len(window)],
        ["node process CPU", f"{100 * cpu:.0f} % of a core", "", ""],
    ])
    print("node's own stats lines (10 s each):\n  " + "\n  ".join(stats[-3:]))
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
