"""Helpers for recorder tests: a recorder node in the test's harness, Trigger calls, and a
paced publisher of synthetic contract traffic that remembers exactly what it sent."""
from __future__ import annotations

import time
from pathlib import Path

from rclpy.parameter import Parameter
from std_srvs.srv import Trigger

from star_msgs_py.contract import SERVICES, TOPICS
from star_msgs_py.qos import qos_for
from star_msgs_py.runtime import call_service
from star_teleop.recording.synthetic_traffic import SyntheticRobot


def recorder_parameters(output_dir: Path, **extra) -> list[Parameter]:
    values = {"output_dir": str(output_dir), "min_free_space_mb": 0.0, "task": "flip",
              "operator": "tester", **extra}
    return [Parameter(name, value=value) for name, value in values.items()]


def call_trigger(ros, key: str, timeout: float = 30.0) -> Trigger.Response:
    """Call one of the contract's recorder services and wait for the answer."""
    return call_service(ros.probe, Trigger, SERVICES[key].name, timeout_s=timeout)


class TrafficPublisher:
    """Publishes ``robot``'s message of each key, stamped now, and keeps what it published."""

    def __init__(self, ros, keys, robot: SyntheticRobot | None = None) -> None:
        self.robot = robot or SyntheticRobot(seed=1, image_scale=0.1)
        self.publishers = {key: ros.publisher(TOPICS[key].name, TOPICS[key].msg_type,
                                              qos_for(TOPICS[key])) for key in keys}
        self.sent: dict[str, list] = {key: [] for key in keys}
        self.ros = ros

    def wait_for_recorder(self, timeout: float = 20.0) -> None:
        for pub in self.publishers.values():
            self.ros.wait_for_subscribers(pub, 1, timeout)

    def publish_round(self) -> None:
        for key, pub in self.publishers.items():
            msg = self.robot.message(key, time.time_ns())
            pub.publish(msg)
            self.sent[key].append(msg)

    def publish(self, rounds: int, period_s: float = 0.02) -> None:
        for _ in range(rounds):
            self.publish_round()
            time.sleep(period_s)
