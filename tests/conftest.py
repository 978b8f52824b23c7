"""Test-run isolation: localhost-only DDS and a private ROS_DOMAIN_ID, claimed before any
rclpy context exists; fixtures give each test a real-DDS harness."""
from __future__ import annotations

import os

import pytest

from star_msgs_py.runtime import claim_domain_id, force_localhost_discovery, short_gil_switch_interval

force_localhost_discovery()
# Every node of a test shares this interpreter (in production each has its own process): the
# sim thread, which releases the GIL in every mj_step, would otherwise wait up to 5 ms to get
# it back from busy executor threads and fall to a fraction of real time.
short_gil_switch_interval()
# OpenMP threads that spin-wait make torch 10-20x slower when the cores are shared (measured on
# this 2-core machine under load); passive waiting must be set before torch is imported.
os.environ.setdefault("OMP_WAIT_POLICY", "PASSIVE")
os.environ.setdefault("MUJOCO_GL", "egl")
DOMAIN_ID = claim_domain_id()


def pytest_report_header(config) -> str:
    return (f"ROS_DOMAIN_ID={DOMAIN_ID} ROS_AUTOMATIC_DISCOVERY_RANGE="
            f"{os.environ['ROS_AUTOMATIC_DISCOVERY_RANGE']}")


@pytest.fixture(scope="session")
def rclpy_context():
    """One initialised rclpy context for the session; shut down after every harness stopped."""
    from ros_harness import init_context

    context = init_context()
    yield context
    context.try_shutdown()


@pytest.fixture
def ros(rclpy_context):
    """A :class:`ros_harness.RosHarness` spinning in the background for one test."""
    from ros_harness import RosHarness

    harness = RosHarness(rclpy_context)
    yield harness
    harness.close()
