"""Exactness of the data path, closed loop: a demonstration recorded in the sim (commands from a
node, as star-collect records the expert), exported, replayed through the policy node
(normalization, to_absolute, chunk execution with latency skipping, safety) in the lockstep
sim and recorded again commands, frame for frame, what was recorded.

The demonstration is a fixed open-loop reach and finger close, not a task expert: what is tested
is the path from recording to command, which must not depend on how an expert reacts."""
import numpy as np
from rclpy.node import Node
from rclpy.parameter import Parameter

from star_msgs_py import contract
from star_msgs_py.contract import BASE_FRAME, SERVICES, SIDES, hand_joint_names
from star_msgs_py.joint_codec import encode_joint_state
from star_msgs_py.pose_codec import encode_pose
from star_msgs_py.runtime import contract_publisher
from star_msgs_py.vectors import EE_SLICES, HAND_SLICES, RobotVector, pack
from star_policy.evaluation.replay import evaluate_replay, replay_trials
from star_policy.simulation import SIM_TIME, SimSession, call
from star_teleop.dataset import layout
from star_teleop.dataset.export import export_episode, write_dataset_index
from star_teleop.dataset.reader import episode_paths, open_episode
from star_teleop.dataset.settings import ExportSettings
from star_teleop.record_node import RecorderNode

TASK, SEED, SECONDS = "multi_object_grasping", 4, 2.5


def measured_state(sim) -> np.ndarray:
    """The robot's state vector in the sim right now (privileged, between physics steps)."""
    q, _ = sim.joint_state()
    index = {n: i for i, n in enumerate(sim.joint_names)}
    return pack(RobotVector(sim.ee_pose("left"), sim.ee_pose("right"),
                            *(q[[index[n] for n in hand_joint_names(s)]] for s in SIDES)))


class Demonstrator(Node):
    """30 Hz commands (sim time): from ``start`` (64,), the left EE 8 cm forward and 5 cm up and
    its fingers closing to 0.8 rad over 2 s (minimum jerk), from the episode start on."""

    def __init__(self, context):
        super().__init__("demonstrator", context=context, parameter_overrides=[SIM_TIME])
        self.start, self.episode_ns = None, None
        self._pub = {key: contract_publisher(self, key) for side in SIDES
                     for key in (f"{side}_arm/ee_command", f"{side}_hand/joint_command")}
        self.create_timer(1 / 30, self._tick)

    def _tick(self):
        if self.start is None:
            return
        now = self.get_clock().now().nanoseconds
        s = min(max((now - self.episode_ns) / 2e9, 0.0), 1.0)
        s = s ** 3 * (10 - 15 * s + 6 * s * s)
        target = self.start.copy()
        target[0] += 0.08 * s
        target[2] += 0.05 * s
        target[HAND_SLICES["left"].start + 6:HAND_SLICES["left"].stop] = 0.8 * s
        for side in SIDES:
            self._pub[f"{side}_arm/ee_command"].publish(
                encode_pose(target[EE_SLICES[side]], stamp_ns=now, frame_id=BASE_FRAME))
            self._pub[f"{side}_hand/joint_command"].publish(
                encode_joint_state(hand_joint_names(side), target[HAND_SLICES[side]], stamp_ns=now))


def record_demonstration(root):
    """One recorded and exported episode of the demonstrator (free-running sim, as collected)."""
    with SimSession(task=TASK, seed=SEED, render_size=64) as session:
        demo = session.add(Demonstrator(session.context))
        session.add(RecorderNode(context=session.context, parameter_overrides=[
            SIM_TIME, Parameter("output_dir", value=str(root / "episodes")),
            Parameter("task", value=TASK), Parameter("min_free_space_mb", value=100.0)]))
        trigger = contract.service_class(SERVICES["recorder/start"].srv_type)
        clients = {k: session.probe.create_client(trigger, SERVICES[k].name)
                   for k in ("recorder/start", "recorder/stop")}
        status = session.reset(TASK, SEED, 60.0)
        demo.episode_ns = status.episode_start_ns
        demo.start = session.sim.runner.command(measured_state)
        started = call(clients["recorder/start"].call_async(trigger.Request()), 60.0, "start")
        session.wait_sim_time(status.episode_start_ns + int(SECONDS * 1e9), 120.0)
        call(clients["recorder/stop"].call_async(trigger.Request()), 60.0, "stop")
    settings = ExportSettings.from_file()
    export_episode(started.message, root / "dataset", settings, progress=False)
    write_dataset_index(root / "dataset", settings)
    return root / "dataset"


def frames(dataset):
    """(tick ns since episode start, action) of a dataset's only episode."""
    [path] = episode_paths(dataset)
    with open_episode(path) as h5:
        return (h5[layout.TIMESTAMPS][:] - int(h5.attrs["episode_start_ns"]),
                h5[layout.ACTION][:].astype(np.float64))


def test_the_replayed_demonstration_commands_what_was_recorded(tmp_path):
    dataset = record_demonstration(tmp_path / "demo")
    [trial] = replay_trials(dataset)
    report = evaluate_replay(dataset, [trial], render_size=64, mcap_dir=tmp_path / "replayed",
                             policy_parameters={"replan_steps": 10},   # many chunk boundaries
                             log=lambda _: None)
    counts = report["policy"]["counts"]
    assert counts["chunks"] >= 7 and counts.get("refused_chunks", 0) == 0
    mcap = report["trials"][0]["mcap"]
    settings = ExportSettings.from_file()
    export_episode(mcap, tmp_path / "replayed_dataset", settings, progress=False)
    recorded_t, recorded = frames(dataset)
    replayed_t, replayed = frames(tmp_path / "replayed_dataset")
    # Each replayed frame against the recorded frame nearest in time since episode start (the
    # free-running recording's 30 Hz grid has its own phase), from the first chunk's use on
    # (lockstep latency 0.1 s: nothing is commanded before) to the recording's last frame (the
    # replay's recorder also keeps what the sim sent after the trial's end, until its stop).
    i = np.flatnonzero((replayed_t >= 0.15e9) & (replayed_t <= recorded_t[-1] + 1e9 / 60))
    j = np.abs(recorded_t[None, :] - replayed_t[i, None]).argmin(axis=1)
    assert len(i) > 0.8 * (trial.seconds - 0.15) * 30
    assert np.all(np.abs(recorded_t[j] - replayed_t[i]) <= 1e9 / 60)
    for ee in EE_SLICES.values():
        position = np.linalg.norm(replayed[i, ee.start:ee.start + 3] - recorded[j, ee.start:ee.start + 3],
                                  axis=1)
        assert np.mean(position < 1e-5) > 0.9, np.sort(position)[-10:]
    for hand in HAND_SLICES.values():
        joints = np.abs(replayed[i, hand] - recorded[j, hand]).max(axis=1)
        assert np.mean(joints < 1e-5) > 0.9, np.sort(joints)[-10:]
    assert np.ptp(recorded[j, 0]) > 0.05 and np.ptp(recorded[j, 20]) > 0.5   # it did move
