"""SIGTERM and SIGINT stop every executable, in the state it is in, with what it writes sealed:
each node script runs in its own process, busy (the sim stepping as fast as it can with a
subscriber attached, the recorder in an episode, the replay playing), and must end by itself
(status 0) after the signal. The mechanism: a callback that never returns is unwound, and a
cleanup that hangs is cut short by the deadline with one line (status 128 + the signal).

The waits are generous (they bound a hang, they do not time the stop)."""
from __future__ import annotations

import os
import signal
import subprocess
import sys
import textwrap
import time
from pathlib import Path

import pytest
from rclpy.parameter import Parameter

from policy_fixtures import tiny_checkpoint
from recorder_helpers import TrafficPublisher, call_trigger
from star_msgs_py.contract import SERVICES, TOPICS
from star_msgs_py.qos import subscriber_qos
from star_teleop.recording.recover import episode_files, is_finished

BIN = Path(sys.executable).parent
STOP_WAIT_S = 30.0          # a hang, not a slow stop, fails this
SIGNALS = [signal.SIGTERM, signal.SIGINT]


class Script:
    """A console script in its own process (stderr kept in a file)."""

    def __init__(self, tmp_path: Path, name: str, *args: str):
        self.log = tmp_path / f"{name}.log"
        self.proc = subprocess.Popen([str(BIN / name), *args], stdout=subprocess.DEVNULL,
                                     stderr=open(self.log, "w"), env=dict(os.environ))

    def stop(self, signum: int) -> int:
        assert self.proc.poll() is None, self.stderr()
        self.proc.send_signal(signum)
        try:
            return self.proc.wait(timeout=STOP_WAIT_S)
        except subprocess.TimeoutExpired:
            self.proc.kill()
            raise AssertionError(f"still running {STOP_WAIT_S} s after {signum!r}: "
                                 f"{self.stderr()}")

    def stderr(self) -> str:
        return self.log.read_text()[-3000:]

    def kill(self) -> None:
        if self.proc.poll() is None:
            self.proc.kill()
            self.proc.wait()


@pytest.fixture
def scripts(tmp_path):
    started: list[Script] = []

    def start(name: str, *args: str) -> Script:
        started.append(Script(tmp_path, name, *args))
        return started[-1]
    yield start
    for script in started:
        script.kill()


@pytest.mark.parametrize("signum", SIGNALS, ids=lambda s: s.name)
def test_the_sim_stops_while_stepping_free_with_a_subscriber(ros, scripts, signum):
    sim = scripts("star-sim", "--ros-args", "-p", "realtime:=false", "-p", "render_width:=64",
                  "-p", "render_height:=64")
    spec = TOPICS["head_camera/image"]
    frames = ros.subscribe(spec.name, spec.msg_type, subscriber_qos(spec))
    joints = ros.subscribe(TOPICS["joint_states"].name, TOPICS["joint_states"].msg_type,
                           subscriber_qos(TOPICS["joint_states"]))
    frames.wait_for(3, timeout=120.0)
    joints.wait_for(10, timeout=60.0)
    assert sim.stop(signum) == 0, sim.stderr()


@pytest.mark.parametrize("signum", SIGNALS, ids=lambda s: s.name)
def test_the_recorder_seals_its_episode(ros, scripts, tmp_path, signum):
    out = tmp_path / "episodes"
    recorder = scripts("star-record", "--ros-args", "-p", f"output_dir:={out}",
                       "-p", "min_free_space_mb:=0.0")
    traffic = TrafficPublisher(ros, ["joint_states", "left_arm/ee_pose"])
    traffic.wait_for_recorder(timeout=60.0)
    start = call_trigger(ros, "recorder/start", timeout=60.0)
    assert start.success, start.message
    traffic.publish(rounds=20)
    assert recorder.stop(signum) == 0, recorder.stderr()
    files = [f for d in out.iterdir() for f in episode_files(d)]
    assert len(files) == 1 and is_finished(files[0]), recorder.stderr()


@pytest.mark.parametrize("signum", SIGNALS, ids=lambda s: s.name)
def test_the_replay_stops_while_playing(ros, scripts, signum):
    replay = scripts("star-replay", "--ros-args", "-p", "motion:=session", "-p", "loop:=true",
                     "-p", "delay_s:=0.0", "-p", "wait_for_subscribers_s:=0.0", "-p",
                     "engage:=false")
    spec = TOPICS["glove/left"]
    ros.subscribe(spec.name, spec.msg_type, subscriber_qos(spec)).wait_for(10, timeout=60.0)
    assert replay.stop(signum) == 0, replay.stderr()


@pytest.mark.parametrize("signum", SIGNALS, ids=lambda s: s.name)
def test_the_glove_expert_and_policy_nodes_stop(ros, scripts, tmp_path, signum):
    checkpoint = tiny_checkpoint(tmp_path / "ckpt")
    nodes = [scripts("star-glove"), scripts("star-expert"),
             scripts("star-infer", "--ros-args", "-p", f"checkpoint:={checkpoint}")]
    for name in ("/star_glove_teleop", "/star_expert", "/star_policy"):
        ros.wait_until(lambda n=name: n in {f"{ns.rstrip('/')}/{nn}" for nn, ns in
                                            ros.probe.get_node_names_and_namespaces()},
                       timeout=120.0, what=f"node {name}")
    for node in nodes:
        assert node.stop(signum) == 0, node.stderr()


STUCK_NODE = """
import sys, threading, time
from rclpy.node import Node
from star_msgs_py.runtime import node_main

class Stuck(Node):
    def __init__(self):
        super().__init__("stuck_node")
        self.create_timer(0.05, self.tick)
        if SLOW_TO_BUILD:                         # a worker already runs, the node is not built
            threading.Thread(target=threading.Event().wait, daemon=True).start()
            print("building", file=sys.stderr, flush=True)
            time.sleep(1.0)

    def tick(self):
        print("in the callback", file=sys.stderr, flush=True)
        if STUCK_IN_CALLBACK:
            threading.Event().wait()              # never returns by itself

    def destroy_node(self):
        print("destroying", file=sys.stderr, flush=True)
        if STUCK_IN_CLEANUP:
            threading.Event().wait()
        super().destroy_node()
        print("destroyed", file=sys.stderr, flush=True)

raise SystemExit(node_main("stuck", "a stuck node", lambda: [Stuck()]))
"""


def _run_until_marker(tmp_path, source: str, marker: str) -> subprocess.Popen:
    log = tmp_path / "stuck.log"
    proc = subprocess.Popen([sys.executable, "-c", source], stderr=open(log, "w"),
                            stdout=subprocess.DEVNULL)
    deadline = time.monotonic() + 120.0
    while marker not in log.read_text():
        assert proc.poll() is None and time.monotonic() < deadline, log.read_text()
        time.sleep(0.05)
    return proc


def test_a_callback_that_never_returns_is_unwound_and_cleanup_runs(tmp_path):
    source = "STUCK_IN_CALLBACK, STUCK_IN_CLEANUP, SLOW_TO_BUILD = True, False, False\n" + STUCK_NODE
    proc = _run_until_marker(tmp_path, source, "in the callback")
    proc.send_signal(signal.SIGTERM)
    assert proc.wait(timeout=STOP_WAIT_S) == 0
    assert "destroyed" in (tmp_path / "stuck.log").read_text()


def test_a_signal_while_the_node_is_built_waits_for_it_and_destroys_it(tmp_path):
    """A node that started a thread in its constructor and is stopped before the constructor
    returned is still destroyed: the signal waits for the build (the sim's render thread, left
    running into interpreter exit, segfaulted star-sim)."""
    source = "STUCK_IN_CALLBACK, STUCK_IN_CLEANUP, SLOW_TO_BUILD = False, False, True\n" + STUCK_NODE
    proc = _run_until_marker(tmp_path, source, "building")
    proc.send_signal(signal.SIGTERM)
    assert proc.wait(timeout=STOP_WAIT_S) == 0
    log = (tmp_path / "stuck.log").read_text()
    assert "destroyed" in log and "in the callback" not in log, log


def test_a_cleanup_that_hangs_is_cut_short_by_the_deadline(tmp_path):
    source = "STUCK_IN_CALLBACK, STUCK_IN_CLEANUP, SLOW_TO_BUILD = False, True, False\n" + STUCK_NODE
    proc = _run_until_marker(tmp_path, source, "in the callback")
    proc.send_signal(signal.SIGTERM)
    assert proc.wait(timeout=STOP_WAIT_S) == 128 + signal.SIGTERM
    log = (tmp_path / "stuck.log").read_text()
    assert "destroying" in log and "destroyed" not in log
    assert "stuck: stopping on SIGTERM: cleanup still running" in log


def test_a_batch_command_stops_with_its_partial_output_removed(tmp_path):
    """A batch command (cli_main: star-export, star-train, ...): SIGTERM mid-work unwinds its
    cleanup (a partial file removed), one line, status 143; Python's default would have killed
    it without running the cleanup."""
    source = textwrap.dedent(f"""
        import sys, threading
        from star_msgs_py.cli import cli_main

        @cli_main("demo-batch")
        def main(argv):
            partial = open({str(tmp_path / 'out.partial')!r}, "w")
            try:
                print("working", file=sys.stderr, flush=True)
                threading.Event().wait()
            finally:
                partial.close()
                import os; os.unlink(partial.name)
        raise SystemExit(main([]))
    """)
    proc = _run_until_marker(tmp_path, source, "working")
    proc.send_signal(signal.SIGTERM)
    assert proc.wait(timeout=STOP_WAIT_S) == 128 + signal.SIGTERM
    assert "demo-batch: stopped by SIGTERM" in (tmp_path / "stuck.log").read_text()
    assert not (tmp_path / "out.partial").exists()


def test_the_handlers_before_are_restored_when_a_main_returns():
    """A CLI main run inside a test (eval, collect, train) leaves pytest's Ctrl-C as it was."""
    from star_msgs_py.stop_signals import StopSignals

    before = {sig: signal.getsignal(sig) for sig in SIGNALS}
    stop = StopSignals("demo")
    assert all(signal.getsignal(sig) == stop._handle for sig in SIGNALS)
    stop.finished()
    assert {sig: signal.getsignal(sig) for sig in SIGNALS} == before


def test_star_collect_stopped_mid_episode_seals_it(scripts, tmp_path):
    """A batch command with nodes inside (sim, expert, recorder in one process): SIGTERM while
    an episode records ends it with status 143 and the episode's MCAP sealed."""
    out = tmp_path / "collect"
    collect = scripts("star-collect", "--output", str(out), "--episodes", "2", "--task",
                      "postcard_retrieval", "--render-size", "64")
    deadline = time.monotonic() + 180.0
    while not list(out.glob("episodes/*/*.mcap")):
        assert collect.proc.poll() is None and time.monotonic() < deadline, collect.stderr()
        time.sleep(0.2)
    assert collect.stop(signal.SIGTERM) == 128 + signal.SIGTERM, collect.stderr()
    assert "star-collect: stopped by SIGTERM" in collect.stderr()
    files = list(out.glob("episodes/*/*.mcap"))
    assert files and all(is_finished(f) for f in files), collect.stderr()
