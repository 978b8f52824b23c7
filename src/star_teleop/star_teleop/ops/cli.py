"""``star-ops`` (``ros2 run star_teleop ops``): the stack's own operations without ros2cli.

::

    star-ops episode start|stop|discard          # the recorder's services
    star-ops policy enable|disable               # the policy node's 'enabled' parameter
    star-ops teleop engage|disengage             # the glove node's 'engaged' parameter
    star-ops sim reset [--task T] [--seed S]     # the sim's task/seed parameters, then /sim/reset
    star-ops health [--seconds 3]                # every contract topic: present, rate, age, clock;
                                                 # /dev/shm and dead processes' Fast DDS segments
    star-ops bag EPISODE_DIR_OR_MCAP...          # like `ros2 bag info`, plus the episode record

Each call is a short-lived rclpy node (``star_ops``) on this machine's DDS domain (the
environment's ``ROS_DOMAIN_ID``); ``bag`` needs no ROS at all. Exit status 0 when the
operation succeeded (``health``: every topic ok), 1 when it was refused or failed, 2 for a
usage error. Topic and service names are the contract's defaults.
"""
from __future__ import annotations

import argparse
import sys
import time
from collections.abc import Sequence

from star_msgs_py.cli import cli_main

DESCRIPTION = __doc__.split("\n\n")[0]
EPISODE_SERVICES = {"start": "recorder/start", "stop": "recorder/stop",
                    "discard": "recorder/discard"}


def build_parser() -> argparse.ArgumentParser:
    parser = argparse.ArgumentParser(prog="star-ops", description=__doc__,
                                     formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--timeout", type=float, default=10.0,
                        help="seconds to wait for a service or node, or (health) for discovery (10)")
    sub = parser.add_subparsers(dest="command", required=True)
    episode = sub.add_parser("episode", help="start, stop or discard a recorder episode")
    episode.add_argument("action", choices=list(EPISODE_SERVICES))
    policy = sub.add_parser("policy", help="enable or disable the policy node's commands")
    policy.add_argument("action", choices=["enable", "disable"])
    policy.add_argument("--node", default="star_policy", help="policy node name (star_policy)")
    teleop = sub.add_parser("teleop", help="engage or disengage glove teleoperation")
    teleop.add_argument("action", choices=["engage", "disengage"])
    teleop.add_argument("--node", default="star_glove_teleop",
                        help="glove node name (star_glove_teleop)")
    sim = sub.add_parser("sim", help="reset the sim, optionally to another task or seed")
    sim.add_argument("action", choices=["reset"])
    sim.add_argument("--task", help="task to load (default: the sim's current 'task')")
    sim.add_argument("--seed", type=int, help="seed (default: the sim's current 'seed')")
    health = sub.add_parser("health", help="listen to every contract topic and report")
    health.add_argument("--seconds", type=float, default=3.0, help="listening window (3)")
    health.add_argument("--max-age-s", type=float, default=1.0,
                        help="newest stamp older than this: stale (1)")
    bag = sub.add_parser("bag", help="summary of recorded episodes (no ROS needed)")
    bag.add_argument("paths", nargs="+", help="episode directories or .mcap files")
    return parser


@cli_main("star-ops")
def main(argv: Sequence[str] | None = None) -> int:
    args = build_parser().parse_args(list(sys.argv[1:] if argv is None else argv))
    if args.command == "bag":
        from .bag_info import bag_summary

        print("\n\n".join(bag_summary(path) for path in args.paths))
        return 0
    try:
        return _run(args)
    except TimeoutError as exc:          # the node or service is not there (or did not answer)
        print(f"star-ops: {exc}", file=sys.stderr)
        return 1


def _run(args: argparse.Namespace) -> int:
    with OpsNode() as ops:
        if args.command == "episode":
            return ops.trigger(EPISODE_SERVICES[args.action], args.timeout)
        if args.command == "policy":
            return ops.set_bool(args.node, "enabled", args.action == "enable", args.timeout)
        if args.command == "teleop":
            return ops.set_bool(args.node, "engaged", args.action == "engage", args.timeout)
        if args.command == "sim":
            return ops.sim_reset(args.task, args.seed, args.timeout)
        return ops.health(args.seconds, args.max_age_s, args.timeout)


class OpsNode:
    """A short-lived rclpy node spun in the background, with the calls star-ops makes."""

    def __enter__(self) -> "OpsNode":
        import rclpy
        from rclpy.node import Node
        from rclpy.signals import SignalHandlerOptions

        from star_msgs_py.runtime import SpinThread, force_localhost_discovery

        force_localhost_discovery()
        self.context = rclpy.Context()
        rclpy.init(context=self.context, signal_handler_options=SignalHandlerOptions.NO)
        self.node = Node("star_ops", context=self.context)
        self._spin = SpinThread([self.node], context=self.context).start()
        return self

    def __exit__(self, *exc) -> None:
        self._spin.stop()
        self.node.destroy_node()
        self.context.try_shutdown()

    def trigger(self, key: str, timeout: float) -> int:
        """Call a contract Trigger service; print its answer."""
        from std_srvs.srv import Trigger

        from star_msgs_py.contract import SERVICES
        from star_msgs_py.runtime import call_service

        name = SERVICES[key].name
        response = call_service(self.node, Trigger, name, timeout_s=timeout)
        print(f"{name}: {'ok' if response.success else 'refused'}: {response.message}")
        return 0 if response.success else 1

    def set_parameters(self, node: str, values: dict[str, object], timeout: float) -> int:
        """Set parameters of node ``node``; print each result."""
        from rcl_interfaces.srv import SetParameters
        from rclpy.parameter import Parameter

        from star_msgs_py.runtime import call_service

        name = node if node.startswith("/") else f"/{node}"
        request = SetParameters.Request(parameters=[Parameter(k, value=v).to_parameter_msg()
                                                    for k, v in values.items()])
        response = call_service(self.node, SetParameters, f"{name}/set_parameters", request,
                                timeout_s=timeout)
        failed = 0
        for (key, value), result in zip(values.items(), response.results):
            print(f"{name} {key}:={value}: "
                  f"{'ok' if result.successful else 'refused: ' + result.reason}")
            failed += not result.successful
        return 1 if failed else 0

    def set_bool(self, node: str, parameter: str, value: bool, timeout: float) -> int:
        return self.set_parameters(node, {parameter: value}, timeout)

    def sim_reset(self, task: str | None, seed: int | None, timeout: float) -> int:
        from star_msgs_py.contract import SIM_NODE_NAME

        values = {k: v for k, v in (("task", task), ("seed", seed)) if v is not None}
        if values and self.set_parameters(SIM_NODE_NAME, values, timeout):
            return 1
        return self.trigger("sim/reset", timeout)

    def health(self, seconds: float, max_age_s: float, discovery_s: float = 10.0) -> int:
        """Listen to every contract topic for ``seconds``; print one row per topic, a summary
        line and what ``/dev/shm`` holds (:mod:`.shm`; zombie segments do not change the status).

        The window opens once discovery has settled (the set of topics with publishers
        unchanged for :data:`DISCOVERY_SETTLE_S`, at most ``discovery_s``): a new process does
        not see the graph at once, and a window opened before would call live topics missing.
        """
        from rosgraph_msgs.msg import Clock

        from star_msgs_py.contract import TOPICS, message_class
        from star_msgs_py.qos import subscriber_qos
        from star_msgs_py.stamps import stamp_to_ns

        from ..recording.clock_check import header_stamp_ns
        from .health import Observed, assess, summary_line
        from .shm import shm_usage

        seen = {key: Observed() for key in TOPICS}
        clock: list[int] = []

        def on_message(key: str):
            stamped = "header" in message_class(TOPICS[key].msg_type).get_fields_and_field_types()

            def record(data: bytes) -> None:
                seen[key].count += 1
                stamp = header_stamp_ns(data) if stamped else None   # (a String has no stamp)
                if stamp is not None:
                    seen[key].newest_stamp_ns = stamp
            return record

        subs = [self.node.create_subscription(message_class(spec.msg_type), spec.name,
                                              on_message(key), subscriber_qos(spec), raw=True)
                for key, spec in TOPICS.items()]
        subs.append(self.node.create_subscription(
            Clock, TOPICS["clock"].name, lambda m: clock.append(stamp_to_ns(m.clock)),
            subscriber_qos(TOPICS["clock"])))
        self._await_discovery([spec.name for spec in TOPICS.values()], discovery_s)
        for key, observed in seen.items():
            if TOPICS[key].qos != "latched":    # a latched sample came once, at matching
                observed.count = 0
        clock.clear()
        time.sleep(seconds)
        for key, spec in TOPICS.items():
            seen[key].publishers = self.node.count_publishers(spec.name)
        uses_sim_time = bool(clock)
        now = clock[-1] if clock else time.time_ns()
        rows = assess({k: (TOPICS[k].name, TOPICS[k].rate_hz, seen[k]) for k in TOPICS},
                      seconds, now, uses_sim_time, max_age_s=max_age_s)
        for row in rows:
            print(row.row())
        print(summary_line(rows, uses_sim_time))
        print(shm_usage().line())
        for sub in subs:
            self.node.destroy_subscription(sub)
        return 0 if all(r.status == "ok" for r in rows) else 1

    def _await_discovery(self, names: list[str], timeout: float) -> None:
        """Return once some of ``names`` have publishers and that set stayed the same for
        :data:`DISCOVERY_SETTLE_S`, or after ``timeout`` (nothing there: all are missing)."""
        deadline = time.monotonic() + timeout
        published, since = frozenset(), time.monotonic()
        while time.monotonic() < deadline:
            now = frozenset(n for n in names if self.node.count_publishers(n))
            if now != published:
                published, since = now, time.monotonic()
            elif published and time.monotonic() - since >= DISCOVERY_SETTLE_S:
                return
            time.sleep(0.05)


DISCOVERY_SETTLE_S = 0.5


if __name__ == "__main__":
    raise SystemExit(main())
