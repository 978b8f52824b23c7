"""Benchmark: hand retargeting per hand per frame, STAR's solver against dex-retargeting 0.5.0's
DexPilotOptimizer (the field's reference) on the same robot hand URDF and the same inputs, in
one process; then glove-message-in to command-out latency of the glove node through real DDS.

    source scripts/env.sh
    pip install -r requirements-bench.txt -c requirements.txt   # dex-retargeting (make bench does it)
    python bench/retarget.py [--seconds 3]

Inputs: every generated human motion (power grasp, pinch, tilted-thumb pinch, finger wiggle) at
60 Hz through the skeleton-glove FK, and a real right hand tracked by MediaPipe (the recording
in config/motions, 20.7 s at 30 Hz, its tracking jumps included; mirrored for the left hand),
both hands. Loss = DexPilot's vector loss (Huber, the
reference's weights) against the same per-frame targets for every method; position error = mean
fingertip distance robot vs glove; thumb error = rotation angle between the fingertip frames;
pinch gap = the robot's thumb-index tip distance while the glove's tips touch (< 3 mm apart);
max step = the largest change of any joint from one frame to the next.
The robustness table (right hand, per motion): the orientation's price (fingertip error over
position-only), the cold start (mean loss of the 10 frames after each reset, one every second as
at every engage, over the same frames solved warm) and glitches (one frame in eleven with a
fingertip displaced 25-85 mm: the largest deviation of any joint from the clean motion's output).
"""
from __future__ import annotations

import argparse
import dataclasses
import importlib.util
import statistics
import sys
import time
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parent))
from _common import median, percentile, print_table  # noqa: E402

from star_msgs_py.contract import SIDES, hand_frame, hand_joint_names  # noqa: E402
from star_msgs_py.paths import config_path  # noqa: E402
from star_msgs_py.rotations import matrix_angle  # noqa: E402
from star_teleop.glove.model import GloveKinematics  # noqa: E402
from star_teleop.motions import MOTIONS, HandMotionGenerator  # noqa: E402
from star_teleop.retarget.dexpilot import (AutoCloseConfig, DexPilotTargets, VectorWeights,  # noqa: E402
                                           vector_loss)
from star_teleop.retarget.hand_kinematics import FINGERS, HandKinematics, fingertip_frame  # noqa: E402
from star_teleop.retarget.keypoints import recorded_frames  # noqa: E402
from star_teleop.retarget.solver import Retargeter  # noqa: E402
from star_teleop.teleop_config import load_teleop_config  # noqa: E402

HUBER_DELTA = 0.03          # dex-retargeting DexPilotOptimizer's default
REFERENCE_WEIGHTS = VectorWeights(finger=1.0, wrist=15.0)
PINCHED = 0.003             # m: glove thumb and index tips this close count as a pinch
RECORDED_MOTION = "recorded (MediaPipe)"


def motions(side: str, glove: GloveKinematics, seconds: float):
    """(name, [(fingertip positions, rotations)]) of every generated motion, then the recording."""
    generator = HandMotionGenerator(glove, seed=1)
    for motion in MOTIONS:
        yield motion, [glove.fingertips(a) for a in generator.motion(motion, seconds, 60.0).angles]
    yield RECORDED_MOTION, recorded_frames(side)[0]


def dex_retargeter(side: str, auto_close: bool):
    """dex-retargeting's DexPilot on the hand URDF; auto-close off = project_dist 0."""
    from dex_retargeting.retargeting_config import RetargetingConfig

    config = RetargetingConfig(
        type="dexpilot", urdf_path=str(config_path("robot", f"star_hand_{side}.urdf")),
        wrist_link_name=hand_frame(side),
        finger_tip_link_names=[fingertip_frame(side, f) for f in FINGERS],
        target_joint_names=hand_joint_names(side), low_pass_alpha=-1.0,
        project_dist=0.03 if auto_close else 0.0, escape_dist=0.05)
    retargeting = config.build()
    index = [retargeting.joint_names.index(n) for n in hand_joint_names(side)]

    def solve(positions, rotations, vectors):
        return retargeting.retarget(vectors)[index].astype(np.float64)
    return solve


def star_retargeter(side: str, kin: HandKinematics, auto_close: bool, orientation: bool,
                    glitches: bool = True, gated: bool = True):
    base = load_teleop_config().retarget
    config = dataclasses.replace(
        base, huber_delta=HUBER_DELTA, vector_weights=REFERENCE_WEIGHTS,
        orientation_weights=base.orientation_weights if orientation else {},
        auto_close=AutoCloseConfig(enabled=auto_close),
        glitches=dataclasses.replace(base.glitches, enabled=glitches),
        **({} if gated else {"orientation_price": None}))
    retargeter = Retargeter(kin, config)

    def solve(positions, rotations, vectors):
        return retargeter.retarget(positions, rotations)
    return solve


def run_method(solve, frames, kin: HandKinematics, auto_close: bool) -> dict:
    judge = DexPilotTargets(REFERENCE_WEIGHTS, AutoCloseConfig(enabled=auto_close))
    times, losses, position_errors, thumb_errors, pinch_gaps, steps = [], [], [], [], [], []
    q_before = None
    for positions, rotations in frames:
        targets, weights = judge.update(positions)
        start = time.perf_counter()
        q = solve(positions, rotations, targets.copy())
        times.append(time.perf_counter() - start)
        if q_before is not None:
            steps.append(float(np.abs(q - q_before).max()))
        q_before = q
        robot_positions, robot_rotations = kin.forward(q)
        losses.append(vector_loss(robot_positions, targets, weights, HUBER_DELTA))
        position_errors.append(float(np.linalg.norm(robot_positions - positions, axis=1).mean()))
        thumb_errors.append(float(np.degrees(matrix_angle(robot_rotations[0], rotations[0]))))
        if np.linalg.norm(positions[0] - positions[1]) < PINCHED:
            pinch_gaps.append(float(np.linalg.norm(robot_positions[0] - robot_positions[1])))
    return {"times": times, "loss": losses, "pos": position_errors, "thumb": thumb_errors,
            "gap": pinch_gaps, "step": steps}


def solver_benchmark(seconds: float) -> None:
    methods = [("dex-retargeting DexPilot", "dex", False), ("STAR position only", "star", False),
               ("STAR + orientation (default)", "star", True)]
    rows, summary, speedups = [], {}, {}
    for auto_close in (False, True):
        for side in SIDES:
            kin, glove = HandKinematics(side), GloveKinematics(side)
            for motion, frames in motions(side, glove, seconds):
                for label, kind, orientation in methods:
                    solve = dex_retargeter(side, auto_close) if kind == "dex" else \
                        star_retargeter(side, kin, auto_close, orientation)
                    result = run_method(solve, frames, kin, auto_close)
                    if kind == "dex":            # the reference on these very frames
                        dex_median = median(result["times"])
                    key = (auto_close, label)
                    speedups[(auto_close, side, motion, label)] = dex_median / median(result["times"])
                    for name, values in result.items():
                        summary.setdefault(key, {}).setdefault(name, []).extend(values)
                    if side == "right":
                        rows.append([("on" if auto_close else "off"), motion, label,
                                     1e3 * median(result["times"]), 1e3 * percentile(result["times"], 99),
                                     1e3 * statistics.fmean(result["loss"]),
                                     1e3 * statistics.fmean(result["pos"]),
                                     statistics.fmean(result["thumb"]), _mean_mm(result["gap"]),
                                     max(result["step"]), dex_median / median(result["times"])])
    print_table(f"Retargeting, right hand, {seconds:g} s per generated motion at 60 Hz, the "
                "recording at 30 Hz (per frame); speed-up vs dex-retargeting on the same frames",
                ["auto-close", "motion", "method", "median ms", "p99 ms", "loss x1e3",
                 "pos err mm", "thumb err deg", "pinch gap mm", "max step rad", "speed-up"], rows)
    print_table("Speed-up vs dex-retargeting per motion and hand, auto-close off (median per frame, "
                "the same frames)",
                ["hand", "motion", *(label for label, kind, _ in methods if kind == "star")],
                [[side, motion, *(speedups[(False, side, motion, label)]
                                  for label, kind, _ in methods if kind == "star")]
                 for (auto_close, side, motion, label) in speedups
                 if not auto_close and label == methods[0][0]])
    totals = []
    for auto_close in (False, True):
        dex = summary[(auto_close, methods[0][0])]
        for label, _, _ in methods:
            s = summary[(auto_close, label)]
            totals.append([("on" if auto_close else "off"), label, 1e3 * median(s["times"]),
                           1e3 * percentile(s["times"], 99),
                           median(dex["times"]) / median(s["times"]),
                           1e3 * statistics.fmean(s["loss"]),
                           statistics.fmean(s["loss"]) / statistics.fmean(dex["loss"]),
                           1e3 * statistics.fmean(s["pos"]), statistics.fmean(s["thumb"]),
                           _mean_mm(s["gap"])])
    print_table("All motions, both hands (per hand per frame); speed-up and loss ratio vs "
                "dex-retargeting in the same run",
                ["auto-close", "method", "median ms", "p99 ms", "speed-up", "loss x1e3",
                 "loss / dex", "pos err mm", "thumb err deg", "pinch gap mm"], totals)


def with_glitches(frames, seed: int = 0):
    """One frame in eleven with one fingertip displaced 25-85 mm in a random direction."""
    rng = np.random.default_rng(seed)
    out = []
    for k, (positions, rotations) in enumerate(frames):
        positions = positions.copy()
        if k % 11 == 5:
            direction = rng.normal(size=3)
            positions[rng.integers(5)] += rng.uniform(0.025, 0.085) * direction / np.linalg.norm(direction)
        out.append((positions, rotations))
    return out


def robustness_benchmark(seconds: float) -> None:
    side, segment = "right", 60
    kin, glove = HandKinematics(side), GloveKinematics(side)
    makers = [("dex-retargeting DexPilot", lambda: dex_retargeter(side, False)),
              ("STAR position only", lambda: star_retargeter(side, kin, False, False)),
              ("STAR + orientation (default)", lambda: star_retargeter(side, kin, False, True)),
              ("STAR + orientation ungated",
               lambda: star_retargeter(side, kin, False, True, gated=False)),
              ("STAR default, no glitch filter",
               lambda: star_retargeter(side, kin, False, True, glitches=False))]
    judge = DexPilotTargets(REFERENCE_WEIGHTS, AutoCloseConfig(enabled=False))
    rows = []
    for motion, frames in motions(side, glove, seconds):
        glitched = with_glitches(frames)
        errors = {}
        for label, make in makers:
            warm = run_method(make(), frames, kin, False)
            errors[label] = statistics.fmean(warm["pos"])
            resets = []                       # a fresh solver every second, as at every engage
            for start in range(0, len(frames), segment):
                resets += run_method(make(), frames[start:start + segment], kin, False)["loss"]
            after = [k for k in range(segment, len(frames)) if k % segment < 10]
            cold = (statistics.fmean(resets[k] for k in after)
                    / statistics.fmean(warm["loss"][k] for k in after)) if after else float("nan")
            clean_solve, glitch_solve = make(), make()
            deviation = 0.0
            for (p, r), (gp, gr) in zip(frames, glitched):
                q_clean = clean_solve(p, r, judge.update(p)[0].copy())
                q_glitch = glitch_solve(gp, gr, judge.update(gp)[0].copy())
                deviation = max(deviation, float(np.abs(q_glitch - q_clean).max()))
            rows.append([motion, label, 1e3 * errors[label],
                         errors[label] / errors["STAR position only"]
                         if "STAR position only" in errors else "-",
                         statistics.fmean(warm["thumb"]), cold, max(warm["step"]), deviation])
    print_table(f"Robustness, right hand, {seconds:g} s per generated motion at 60 Hz and the "
                "recording at 30 Hz: the orientation's price, cold starts (a reset every "
                f"{segment} frames), the largest joint step, and added glitches (1 frame in 11, "
                "25-85 mm)",
                ["motion", "method", "pos err mm", "pos err / position-only", "thumb err deg",
                 "loss after reset / warm", "max step rad", "added glitch: max joint deviation rad"],
                rows)


def _mean_mm(values: list[float]) -> object:
    return 1e3 * statistics.fmean(values) if values else "-"


RELAY_NODE = """
import sys
from rclpy.node import Node
from sensor_msgs.msg import JointState
from star_msgs_py.qos import qos_for, subscriber_qos
from star_msgs_py.runtime import node_main

def make():
    node = Node("bench_relay")
    out = node.create_publisher(JointState, "/bench/relay_out", qos_for("command"))
    node.create_subscription(JointState, "/bench/relay_in", out.publish, subscriber_qos("sensor"))
    return [node]

sys.exit(node_main("bench-relay", "JointState relay", make))
"""


def latency_benchmark(seconds: float) -> None:
    """Glove JointState in -> joint_command out through Fast DDS, the glove node in its own
    process (as deployed), against a plain JointState relay process on the same path."""
    import os
    import subprocess

    import rclpy
    from rclpy.node import Node
    from sensor_msgs.msg import JointState, Joy

    from star_msgs_py.contract import topic
    from star_msgs_py.joint_codec import encode_joint_state
    from star_msgs_py.qos import qos_for, subscriber_qos
    from star_msgs_py.runtime import SpinThread, claim_domain_id, force_localhost_discovery
    from star_msgs_py.stamps import stamp_to_ns

    force_localhost_discovery()
    claim_domain_id()
    processes = [subprocess.Popen([sys.executable, "-m", "star_teleop.glove_node"], env=os.environ.copy(),
                                  stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL),
                 subprocess.Popen([sys.executable, "-c", RELAY_NODE], env=os.environ.copy())]
    context = rclpy.Context()
    rclpy.init(context=context)
    probe = Node("bench_probe", context=context)
    latencies: dict[str, list[float]] = {side: [] for side in SIDES} | {"relay": []}
    sent_stamps: set[int] = set()

    def receiver(key):
        def on_message(msg):
            stamp = stamp_to_ns(msg.header.stamp)
            if stamp in sent_stamps:          # not a command republished while holding
                latencies[key].append((probe.get_clock().now().nanoseconds - stamp) * 1e-9)
        return on_message
    for side in SIDES:
        probe.create_subscription(JointState, topic(f"{side}_hand/joint_command").name, receiver(side),
                                  subscriber_qos(topic(f"{side}_hand/joint_command")))
    probe.create_subscription(JointState, "/bench/relay_out", receiver("relay"), qos_for("command"))
    gloves = {side: GloveKinematics(side) for side in SIDES}
    motions = {side: HandMotionGenerator(gloves[side]).motion("finger_wiggle", seconds, 60.0).angles
               for side in SIDES}
    glove_pubs = {side: probe.create_publisher(JointState, topic(f"glove/{side}").name,
                                               qos_for(topic(f"glove/{side}"))) for side in SIDES}
    relay_in = probe.create_publisher(JointState, "/bench/relay_in", qos_for("sensor"))
    paddle = probe.create_publisher(Joy, topic("paddle").name, qos_for(topic("paddle")))
    spin = SpinThread([probe], context=context).start()
    try:
        deadline = time.monotonic() + 30
        while (paddle.get_subscription_count() < 1 or relay_in.get_subscription_count() < 1
               or any(p.get_subscription_count() < 1 for p in glove_pubs.values())):
            if time.monotonic() > deadline:
                raise RuntimeError("the glove node or the relay did not come up within 30 s")
            time.sleep(0.1)
        time.sleep(1.0)
        for buttons in ([0] * 5, [1, 0, 0, 0, 0], [0] * 5):
            paddle.publish(Joy(buttons=buttons))
            time.sleep(0.2)
        names = {side: gloves[side].joint_names for side in SIDES}
        for k in range(len(motions["left"])):
            start = time.perf_counter()
            now = probe.get_clock().now().nanoseconds
            sent_stamps.add(now)
            for side in SIDES:
                glove_pubs[side].publish(encode_joint_state(names[side], motions[side][k], stamp_ns=now))
            relay_in.publish(encode_joint_state(names["left"], motions["left"][k], stamp_ns=now))
            time.sleep(max(0.0, 1 / 60 - (time.perf_counter() - start)))
        time.sleep(0.5)
    finally:
        spin.stop()
        probe.destroy_node()
        context.try_shutdown()
        for process in processes:
            process.terminate()
            process.wait(timeout=10)
    sent = len(motions["left"])
    relay_median = median(latencies["relay"])
    rows = []
    for key in (*SIDES, "relay"):
        values = latencies[key]
        label = f"glove node, {key} hand" if key in SIDES else "plain relay node (reference)"
        rows.append([label, f"{len(values)}/{sent}", 1e3 * median(values), 1e3 * percentile(values, 99),
                     median(values) / relay_median])
    print_table(f"Glove message in -> joint_command out through Fast DDS, 60 Hz, both hands, "
                f"{seconds:g} s; glove node and relay each in their own process",
                ["path", "delivered", "median ms", "p99 ms", "x relay"], rows)


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__,
                                     formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--seconds", type=float, default=3.0, help="seconds of each motion")
    parser.add_argument("--latency-seconds", type=float, default=10.0,
                        help="seconds of the glove node latency run (0: skip it)")
    args = parser.parse_args()
    if importlib.util.find_spec("dex_retargeting") is None:
        sys.exit("dex-retargeting is missing: pip install -r requirements-bench.txt -c requirements.txt")
    solver_benchmark(args.seconds)
    robustness_benchmark(args.seconds)
    if args.latency_seconds > 0:
        latency_benchmark(args.latency_seconds)


if __name__ == "__main__":
    main()
