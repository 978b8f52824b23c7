"""The policy node as a star-serve client on real rclpy + Fast DDS and real websockets on
loopback: commands from a server in the same test run, and a server killed mid-run (SIGKILL of a
real star-serve process): the node holds the last command, says so, reconnects with back-off
to the restarted server and commands again."""
import signal
import subprocess
import sys
import threading

import numpy as np
import pytest
from rcl_interfaces.msg import Log

from policy_fixtures import tiny_checkpoint
from star_msgs_py.pose_codec import decode_pose
from star_policy.model.policy import VTLAPolicy
from star_policy.serving.served import ServedPolicy
from star_policy.serving.server import PolicyServer
from test_policy_node import Traffic, inbox, start_policy, warnings_about

HOST = "127.0.0.1"


@pytest.fixture(scope="module")
def checkpoint(tmp_path_factory):
    return tiny_checkpoint(tmp_path_factory.mktemp("remote") / "ckpt")


@pytest.fixture
def traffic(ros):
    streams = Traffic(ros)
    yield streams
    streams.stop()


def logged(log, level, text):
    return [m.msg for m in log.messages if m.level == level and text in m.msg]


class ServeProcess:
    """``star-serve`` as its own process on loopback; ``port`` once it listens."""

    def __init__(self, checkpoint, port=0):
        self.proc = subprocess.Popen(
            [sys.executable, "-m", "star_policy.serve", "--checkpoint", str(checkpoint),
             "--host", HOST, "--port", str(port), "--num-threads", "1"],
            stdout=subprocess.PIPE, stderr=subprocess.STDOUT, text=True)
        self.lines, self.port = [], None
        self._listening = threading.Event()
        threading.Thread(target=self._read, daemon=True).start()

    def _read(self):
        for line in self.proc.stdout:
            self.lines.append(line)
            if " serving on ws://" in line:
                self.port = int(line.split(" serving on ws://")[1].split(" ")[0].rsplit(":", 1)[1])
                self._listening.set()

    def wait_listening(self, timeout=120.0):
        assert self._listening.wait(timeout), "".join(self.lines)
        return self

    def kill(self):
        self.proc.send_signal(signal.SIGKILL)
        self.proc.wait(timeout=30)


def test_node_commands_from_a_loopback_server(ros, checkpoint, traffic):
    server = PolicyServer(ServedPolicy(VTLAPolicy.from_checkpoint(checkpoint)), HOST, 0).start()
    try:
        ee = inbox(ros, "left_arm/ee_command")
        policy = start_policy(ros, "", server=server.url, **{"inference.seed": 3})
        assert policy.policy is None and policy.remote.metadata["action_horizon"] == 50
        traffic.start()
        ee.wait_for(30, timeout=120.0)
        ros.wait_until(lambda: policy.controller.counts["chunks"] >= 2, timeout=60.0,
                       what="two chunks from the server")
    finally:
        traffic.stop()
        server.stop()
    assert server.served.answered >= 2 and server.errors == 0
    assert all(np.isfinite(decode_pose(m)).all() for m in ee.messages)
    assert policy.remote.last_timing["server_infer_ms"] > 0


def test_killed_server_holds_the_robot_and_the_node_reconnects(ros, checkpoint, traffic):
    log = ros.subscribe("/rosout", Log, 500)
    serve = ServeProcess(checkpoint).wait_listening()
    restarted = None
    try:
        ee = inbox(ros, "left_arm/ee_command")
        policy = start_policy(ros, "", server=f"ws://{HOST}:{serve.port}",
                              **{"remote.reconnect_min_s": 0.2, "remote.reconnect_max_s": 1.0})
        traffic.start()
        ee.wait_for(20, timeout=120.0)
        serve.kill()
        ros.wait_until(lambda: logged(log, Log.WARN, "policy server connection lost"),
                       timeout=60.0, what="the node to notice the lost server")
        held = policy.controller.counts["held_ticks"]
        ros.wait_until(lambda: policy.controller.counts["held_ticks"] >= held + 10, timeout=30.0,
                       what="ticks held while the server is away")
        assert warnings_about(log, "holding the last command: policy server unreachable")
        during = [decode_pose(m) for m in ee.messages[-8:]]
        assert all(np.array_equal(p, during[0]) for p in during)   # the last command, repeated
        chunks = policy.controller.counts["chunks"]
        restarted = ServeProcess(checkpoint, port=serve.port).wait_listening()
        ros.wait_until(lambda: logged(log, Log.INFO, "reconnected to"), timeout=60.0,
                       what="the node to reconnect")
        ros.wait_until(lambda: policy.controller.counts["chunks"] >= chunks + 2, timeout=60.0,
                       what="chunks from the restarted server")
        count = len(ee)
        ee.wait_for(count + 10, timeout=30.0)                       # commanding again
    finally:
        traffic.stop()
        for proc in (serve, restarted):
            if proc is not None and proc.proc.poll() is None:
                proc.kill()
    assert policy.remote.reconnects == 1
