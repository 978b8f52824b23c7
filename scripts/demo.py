"""``make demo``: run the main job of the STAR stack with whatever has landed.

The end state is the simulated robot acting under the trained VTLA policy. Each stage below
runs for real when its part exists, and otherwise says plainly what is missing.
"""
from __future__ import annotations

import json
import sys
import time
from collections.abc import Callable
from pathlib import Path

from star_msgs_py.runtime import claim_domain_id, force_localhost_discovery

ROOT = Path(__file__).resolve().parent.parent
OUT = ROOT / "out"


class Missing(Exception):
    """A stage whose part of the stack has not landed yet."""


def stage_taxel_layout() -> str:
    from star_msgs_py import draw_layout

    draw_layout.main(["--output", str(OUT / "taxel_layout.png")])
    return f"taxel layout of both hands drawn to {OUT / 'taxel_layout.png'}"


def stage_contract_over_dds() -> str:
    """Publish one message of every contract topic through real DDS and decode it."""
    import rclpy
    from rclpy.node import Node

    from star_msgs_py.contract import TOPICS, message_class
    from star_msgs_py.qos import qos_for, subscriber_qos
    from star_msgs_py.runtime import SpinThread

    context = rclpy.Context()
    rclpy.init(context=context)
    node = Node("star_demo_contract", context=context)
    received: dict[str, int] = {key: 0 for key in TOPICS}
    pubs = {}
    for key, spec in TOPICS.items():
        cls = message_class(spec.msg_type)
        node.create_subscription(cls, spec.name, lambda _m, k=key: received.__setitem__(k, 1),
                                 subscriber_qos(spec))
        pubs[key] = (node.create_publisher(cls, spec.name, qos_for(spec)), cls())
    spin = SpinThread([node], context=context).start()
    try:
        deadline = time.monotonic() + 10.0
        while not all(received.values()) and time.monotonic() < deadline:
            for key, (pub, msg) in pubs.items():
                if not received[key]:
                    pub.publish(msg)
            time.sleep(0.05)
    finally:
        spin.stop()
        node.destroy_node()
        context.try_shutdown()
    lost = [TOPICS[k].name for k, v in received.items() if not v]
    if lost:
        raise RuntimeError(f"no message came back on {lost}")
    return f"all {len(TOPICS)} contract topics round-tripped through Fast DDS (localhost only)"


def stage_sim(sim_seconds: float = 3.0) -> str:
    """Run the sim node (stacked-book task, as fast as the CPU allows) for a few simulated
    seconds while the right hand reaches toward the books; report rates, save camera frames."""
    import cv2
    import numpy as np
    import rclpy
    from rclpy.node import Node
    from rclpy.parameter import Parameter

    from star_msgs_py.contract import BASE_FRAME, CAMERAS, TOPICS, message_class
    from star_msgs_py.image_codec import decode_image
    from star_msgs_py.pose_codec import decode_pose, encode_pose
    from star_msgs_py.qos import qos_for, subscriber_qos
    from star_msgs_py.runtime import SpinThread
    from star_sim_bridge.sim_node import SimNode

    context = rclpy.Context()
    rclpy.init(context=context)
    sim = SimNode(context=context, parameter_overrides=[
        Parameter("task", value="stacked_book_retrieval"), Parameter("realtime", value=False)])
    probe = Node("star_demo_sim", context=context)
    frames, poses = {}, []
    for name in CAMERAS:
        spec = TOPICS[f"{name}/image"]
        probe.create_subscription(message_class(spec.msg_type), spec.name,
                                  lambda m, n=name: frames.__setitem__(n, m), subscriber_qos(spec))
    pose_spec = TOPICS["right_arm/ee_pose"]
    probe.create_subscription(message_class(pose_spec.msg_type), pose_spec.name, poses.append,
                              subscriber_qos(pose_spec))
    command = probe.create_publisher(message_class(TOPICS["right_arm/ee_command"].msg_type),
                                     TOPICS["right_arm/ee_command"].name,
                                     qos_for(TOPICS["right_arm/ee_command"]))
    spin = SpinThread([sim, probe], context=context).start()
    try:
        start_ns = sim.runner.sim.time_ns
        deadline = time.monotonic() + 60.0
        while not poses:
            if time.monotonic() > deadline:
                raise RuntimeError(f"no {pose_spec.name} from the sim within 60 s "
                                   f"(sim error: {sim.runner.error!r})")
            time.sleep(0.01)
        target = decode_pose(poses[-1])
        target[:3] += [-0.03, 0.12, 0.02]        # toward the book row, short of it
        command.publish(encode_pose(target, frame_id=BASE_FRAME))
        wall = time.monotonic()
        while sim.runner.sim.time_ns - start_ns < sim_seconds * 1e9:
            if time.monotonic() - wall > 600.0:
                raise RuntimeError(f"the sim did not advance {sim_seconds} s within 10 min "
                                   f"(sim error: {sim.runner.error!r})")
            time.sleep(0.05)
        wall = time.monotonic() - wall
        seconds = (sim.runner.sim.time_ns - start_ns) / 1e9
        rates = {k: n / seconds for k, n in sim.published.items() if TOPICS[k].rate_hz}
        reached = np.linalg.norm(decode_pose(poses[-1])[:3] - target[:3])
    finally:
        sim.runner.stop()
        time.sleep(0.3)           # let queued callbacks finish before the nodes go
        spin.stop()
        sim.destroy_node()
        probe.destroy_node()
        context.try_shutdown()
    saved = []
    for name, msg in frames.items():
        path = OUT / f"sim_{name}.png"
        cv2.imwrite(str(path), cv2.cvtColor(decode_image(msg), cv2.COLOR_RGB2BGR))
        saved.append(path.name)
    slowest = min(rates, key=lambda k: rates[k] / TOPICS[k].rate_hz)
    return (f"{seconds:.1f} sim s in {wall:.1f} wall s (RTF {seconds / wall:.2f}), "
            f"{len(rates)} rated topics, slowest {slowest} at {rates[slowest]:.1f} Hz "
            f"(contract {TOPICS[slowest].rate_hz:.0f}); right hand {reached * 1000:.1f} mm from "
            f"its ee_command target; frames in {OUT}: {', '.join(sorted(saved))}")


def stage_teleop() -> str:
    """Generated human motions -> replay node -> glove node -> hand and arm commands (real DDS)."""
    import numpy as np
    import rclpy
    from geometry_msgs.msg import PoseStamped
    from rclpy.node import Node
    from rclpy.parameter import Parameter
    from sensor_msgs.msg import JointState

    from star_msgs_py.contract import BASE_FRAME, SIDES, hand_joint_names, topic
    from star_msgs_py.joint_codec import decode_joint_state
    from star_msgs_py.pose_codec import encode_pose
    from star_msgs_py.qos import qos_for, subscriber_qos
    from star_msgs_py.rotations import matrix_angle
    from star_msgs_py.runtime import SpinThread
    from star_msgs_py.stamps import stamp_to_ns
    from star_teleop.glove.model import GloveKinematics
    from star_teleop.glove_node import GloveTeleopNode
    from star_teleop.replay_node import ReplayNode
    from star_teleop.retarget.hand_kinematics import HandKinematics

    seconds = 6.0
    context = rclpy.Context()
    rclpy.init(context=context)
    probe = Node("star_demo_teleop", context=context)
    gloves = {s: GloveKinematics(s) for s in SIDES}
    glove_in = {s: {} for s in SIDES}           # glove stamp -> encoder angles
    commands = {s: [] for s in SIDES}
    arm_commands = {s: 0 for s in SIDES}
    for s in SIDES:
        probe.create_subscription(JointState, topic(f"glove/{s}").name, lambda m, s=s: glove_in[s].__setitem__(
            stamp_to_ns(m.header.stamp), decode_joint_state(m, gloves[s].joint_names)), subscriber_qos("sensor"))
        probe.create_subscription(JointState, topic(f"{s}_hand/joint_command").name,
                                  lambda m, s=s: commands[s].append(m), subscriber_qos("command"))
        probe.create_subscription(PoseStamped, topic(f"{s}_arm/ee_command").name,
                                  lambda m, s=s: arm_commands.__setitem__(s, arm_commands[s] + 1),
                                  subscriber_qos("command"))
    ee_pubs = {s: probe.create_publisher(PoseStamped, topic(f"{s}_arm/ee_pose").name, qos_for("state"))
               for s in SIDES}
    probe.create_timer(1 / 30, lambda: [p.publish(encode_pose(np.array([0.4, 0.25 if s == "left" else -0.25,
                                                                         0.9, 0, 0, 0, 1.0]), frame_id=BASE_FRAME))
                                        for s, p in ee_pubs.items()])
    teleop = GloveTeleopNode(context=context)
    replay = ReplayNode(context=context, parameter_overrides=[
        Parameter("motion", value="session"), Parameter("duration_s", value=seconds)])
    spin = SpinThread([probe, teleop, replay], context=context).start()
    try:
        replay.finished.wait(seconds + 30)
        time.sleep(0.3)
    finally:
        spin.stop()
        stats = {s: teleop.stats(s) for s in SIDES}
        for node in (replay, teleop, probe):
            node.destroy_node()
        context.try_shutdown()
    parts = []
    for s in SIDES:
        kin, live = HandKinematics(s), [m for m in commands[s] if stamp_to_ns(m.header.stamp) in glove_in[s]]
        if not live:
            raise RuntimeError(f"no {s} hand command came back for a glove frame")
        errors, thumb = [], []
        for m in live:
            human_p, human_r = gloves[s].fingertips(glove_in[s][stamp_to_ns(m.header.stamp)])
            robot_p, robot_r = kin.forward(decode_joint_state(m, hand_joint_names(s)))
            errors.append(1e3 * np.linalg.norm(robot_p - human_p, axis=1).mean())
            thumb.append(np.degrees(matrix_angle(robot_r[0], human_r[0])))
        parts.append(f"{s}: {len(live) / seconds:.0f} Hz hand, {arm_commands[s] / seconds:.0f} Hz arm commands, "
                     f"fingertip error {np.mean(errors):.1f} mm, thumb {np.mean(thumb):.1f} deg, "
                     f"solve median {1e3 * np.median(stats[s].solve_times_s):.2f} ms")
    return f"{seconds:g} s of generated motions at 60 Hz; " + "; ".join(parts)


def stage_record() -> str:
    """Record 2 s of synthetic contract traffic through DDS with the real recorder node, export
    it to the 30 Hz HDF5 dataset, and say what the dataset holds."""
    import shutil

    import h5py
    import rclpy
    from rclpy.node import Node
    from std_srvs.srv import Trigger

    from star_msgs_py.contract import SERVICES
    from star_msgs_py.runtime import SpinThread, call_service
    from star_teleop.dataset.export import export_episode, write_dataset_index
    from star_teleop.dataset.settings import ExportSettings
    from star_teleop.record_node import RecorderNode
    from star_teleop.recording.synthetic_traffic import ContractTrafficPublisher, SyntheticRobot

    root = OUT / "recording"
    shutil.rmtree(root, ignore_errors=True)
    context = rclpy.Context()
    rclpy.init(context=context)
    recorder = RecorderNode(context=context, parameter_overrides=[
        rclpy.parameter.Parameter("output_dir", value=str(root / "episodes")),
        rclpy.parameter.Parameter("task", value="demo"),
        rclpy.parameter.Parameter("min_free_space_mb", value=0.0)])
    node = Node("star_demo_traffic", context=context)
    traffic = ContractTrafficPublisher(node, recorder.settings.topics,
                                       SyntheticRobot(image_scale=0.5))
    spin = SpinThread([recorder, node], context=context).start()

    def call(key: str):
        return call_service(node, Trigger, SERVICES[key].name, timeout_s=30.0)
    try:
        traffic.wait_for_subscribers(20.0)
        traffic.run(0.2)  # the latched instruction (and some traffic) before the episode
        started = call("recorder/start")
        if not started.success:
            raise RuntimeError(started.message)
        traffic.run(2.0)  # every stream at its contract rate
        stopped = call("recorder/stop")
        if not stopped.success:
            raise RuntimeError(stopped.message)
    finally:
        spin.stop()
        recorder.destroy_node()
        node.destroy_node()
        context.try_shutdown()
    settings = ExportSettings.from_file()
    exported = export_episode(started.message, root / "dataset", settings, progress=False)
    write_dataset_index(root / "dataset", settings)
    with h5py.File(exported.path) as h5:
        shapes = []
        h5.visititems(lambda name, obj: shapes.append(f"{name} {obj.shape}")
                      if isinstance(obj, h5py.Dataset) and not name.startswith("source") else None)
        instruction = h5["instruction"].asstr()[0]
    return (f"{stopped.message.split(' -> ')[0]}; exported {exported.frames} frames at 30 Hz to "
            f"{exported.path} ({'; '.join(shapes)}; instruction {instruction!r})")


def stage_policy(trials: int = 3) -> str:
    """The shipped policy (``config/policies/default``, made by ``bench/learn.py --ship``) driving
    the simulated robot through the policy node on scene seeds it was not trained on, in lockstep
    (the outcome does not depend on this CPU), with an MP4 of every trial. ``--retrain``, or no
    shipped policy, trains one here instead (minutes: it learns little)."""
    from star_policy.evaluation.cli import evaluate
    from star_policy.model.checkpoint import default_checkpoint

    if "--retrain" in sys.argv:
        return stage_policy_retrained()
    try:
        checkpoint = default_checkpoint()
    except FileNotFoundError:
        return ("no shipped policy yet (none trained here succeeds on held-out seeds: "
                "docs/results.md), so one is trained here: " + stage_policy_retrained())
    made = json.loads((checkpoint / "learn.json").read_text(encoding="utf-8"))
    task, first = made["tasks"][0], made["eval_seeds"][0]
    root = OUT / "policy"
    root.mkdir(parents=True, exist_ok=True)
    report = evaluate(str(checkpoint), task=task, seeds=list(range(first, first + trials)),
                      seconds=made["trial_s"][task], render_size=made["render_size"], lockstep=True,
                      video_dir=root / "videos", log=lambda _line: None)
    (root / "eval.json").write_text(json.dumps(report, indent=1) + "\n", encoding="utf-8")
    shipped = made["per_task"][task]
    sequences = " ".join(t["sequence"] for t in report["trials"])
    return (f"shipped policy ({made['recipe']}, {made['train_steps']} steps on scene seeds "
            f"{made['train_seeds'][0]}-{made['train_seeds'][1]}) on {task}, held-out seeds "
            f"{first}-{first + trials - 1}: subtasks {sequences}, SR {report['success_rate']:.2f}, "
            f"TCR {report['task_completion_rate']:.2f} (its 20-trial evaluation on seeds "
            f"{made['eval_seeds'][0]}-{made['eval_seeds'][1]}: SR {shipped['success_rate']:.2f}, "
            f"TCR {shipped['task_completion_rate']:.2f}); videos in {root / 'videos'}")


def stage_policy_retrained(episodes: int = 6, train_seconds: float = 120.0, trials: int = 2,
                           trial_seconds: float = 10.0) -> str:
    """Scripted demonstrations in the sim (sim -> expert -> recorder -> export), a short
    training run of the `tiny` model on them, then the policy node driving the sim in closed
    loop (real DDS, sim time, as fast as the CPU allows): SR and TCR as the paper defines them."""
    import shutil

    from star_policy.collect import collect
    from star_policy.evaluation.cli import evaluate
    from star_policy.training.config import load_train_config
    from star_policy.training.trainer import Trainer

    root = OUT / "policy"
    shutil.rmtree(root, ignore_errors=True)
    quiet = lambda _line: None  # noqa: E731
    demos = collect(root / "demos", task="multi_object_grasping", episodes=episodes, log=quiet,
                    overwrite=True)
    kept = [e for e in demos["episodes"] if e["kept"]]
    result = Trainer(load_train_config("tiny"), root / "demos" / "dataset", root / "run",
                     log=quiet).run(time_budget_s=train_seconds)
    report = evaluate(result.checkpoint, task="multi_object_grasping",
                      seeds=list(range(1000, 1000 + trials)), seconds=trial_seconds, log=quiet)
    (root / "eval.json").write_text(json.dumps(report, indent=1) + "\n", encoding="utf-8")
    expert_tcr = sum(e["task_completion_rate"] for e in kept) / len(kept)
    loss = result.history[-1]["loss"] if result.history else float("nan")
    policy = {k: float("nan") if v is None else v for k, v in report["policy"].items()}
    return (f"expert: {len(kept)} of {episodes} demonstrations kept ({demos['frames']} frames, "
            f"expert TCR {expert_tcr:.2f} on them: it scripts the left hand's can only); tiny "
            f"trained {result.steps} steps in {train_seconds:g} s (loss {loss:.3f}); policy node in "
            f"the loop for {trials} x {trial_seconds:g} sim s: SR {report['success_rate']:.2f}, "
            f"TCR {report['task_completion_rate']:.3f}, {report['command_rate_hz']:.1f} commands/s "
            f"(sim time), chunk inference {policy['inference_ms_median']:.0f} ms median (wall; "
            f"observation -> command {policy['observation_to_command_sim_ms_median']:.0f} ms of "
            f"sim time; sim, renderer and policy share the 2 cores), "
            f"{policy['counts'].get('refused_chunks', 0)} chunks refused by the safety checks. "
            f"Plainly: minutes of CPU training from scratch learn only a rough average motion, "
            f"not the grasp; the pipeline is what this shows. Report in {root / 'eval.json'}")


STAGES: list[tuple[str, Callable[[], str]]] = [
    ("taxel layout", stage_taxel_layout),
    ("contract over DDS", stage_contract_over_dds),
    ("simulated robot", stage_sim),
    ("teleoperation", stage_teleop),
    ("recording", stage_record),
    ("policy in the loop", stage_policy),
]


def main() -> int:
    force_localhost_discovery()
    claim_domain_id()
    OUT.mkdir(exist_ok=True)
    failed = missing = 0
    for name, stage in STAGES:
        try:
            print(f"[demo] {name}: OK - {stage()}")
        except Missing as why:
            missing += 1
            print(f"[demo] {name}: MISSING - {why}")
        except Exception as exc:  # a stage that exists but fails is a real failure
            failed += 1
            print(f"[demo] {name}: FAILED - {type(exc).__name__}: {exc}")
    print(f"[demo] {len(STAGES) - failed - missing} stages ran, {missing} not built yet, "
          f"{failed} failed")
    return 1 if failed else 0


if __name__ == "__main__":
    sys.exit(main())
