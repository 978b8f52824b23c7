"""Benchmark: rclpy executors under a node's message load, the reason every STAR node spins in
a single-threaded executor of its own (``star_msgs_py.runtime.SpinThread`` / ``node_main``).

One process per row: a node with 4 subscriptions (plus 30 idle publishers, as a busy node has
entities) takes 1000 JointState messages/s offered by a publisher thread of the same process
(as the sim publishes from its loop thread) for a few seconds. Reported: what the publisher
managed to send, what the callbacks received, and process CPU per 1000 messages; the
reference is rclpy's default, the multi-threaded executor with Python's 5 ms GIL switch
interval, in the same run.

    source scripts/env.sh && python bench/executors.py
"""
from __future__ import annotations

import argparse
import json
import os
import subprocess
import sys
import threading
import time
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parent))
from _common import print_table  # noqa: E402

EXECUTORS = ("multi", "single", "events")   # events: rclpy.experimental.EventsExecutor
SWITCH_INTERVALS = (5e-3, 1e-4)
SUBSCRIPTIONS = 4


def measure(executor_kind: str, switch_interval: float, seconds: float, rate_hz: float) -> dict:
    """One row, in this process: offered, sent, received messages and CPU seconds."""
    from star_msgs_py.runtime import claim_domain_id, force_localhost_discovery, shutdown_executor

    force_localhost_discovery()
    claim_domain_id()
    sys.setswitchinterval(switch_interval)
    import rclpy
    from rclpy.executors import MultiThreadedExecutor, SingleThreadedExecutor
    from sensor_msgs.msg import JointState

    from star_msgs_py.qos import COMMAND_QOS

    context = rclpy.Context()
    rclpy.init(context=context)
    node = rclpy.create_node("bench_subscriber", context=context)
    for i in range(30):
        node.create_publisher(JointState, f"/bench/idle_{i}", 10)
    received = [0]

    def on_message(_msg) -> None:
        received[0] += 1
    for i in range(SUBSCRIPTIONS):
        node.create_subscription(JointState, f"/bench/topic_{i}", on_message, COMMAND_QOS)
    source = rclpy.create_node("bench_publisher", context=context)
    pubs = [source.create_publisher(JointState, f"/bench/topic_{i}", COMMAND_QOS)
            for i in range(SUBSCRIPTIONS)]
    if executor_kind == "events":
        from rclpy.experimental import EventsExecutor
        executor = EventsExecutor(context=context)
    else:
        executor = (MultiThreadedExecutor(num_threads=4, context=context)
                    if executor_kind == "multi" else SingleThreadedExecutor(context=context))
    executor.add_node(node)
    stop = threading.Event()

    def spin() -> None:
        while not stop.is_set():
            executor.spin_once(timeout_sec=0.05)
    spinner = threading.Thread(target=spin, daemon=True)
    spinner.start()
    while any(p.get_subscription_count() < 1 for p in pubs):
        time.sleep(0.01)
    time.sleep(0.5)
    msg = JointState(name=[f"joint_{k}" for k in range(20)], position=[0.1] * 20)
    period = SUBSCRIPTIONS / rate_hz
    sent, start, cpu0 = 0, time.monotonic(), time.process_time()
    due = start
    while due - start < seconds:
        for pub in pubs:
            pub.publish(msg)
            sent += 1
        due += period
        time.sleep(max(0.0, due - time.monotonic()))
    wall = time.monotonic() - start                 # longer than ``seconds`` if publishing lagged
    time.sleep(0.5)                                 # let the callbacks drain
    cpu = time.process_time() - cpu0
    offered = int(round(seconds * rate_hz))
    result = {"offered": offered, "sent": sent, "received": received[0], "cpu_s": cpu,
              "publish_wall_s": wall}
    stop.set()
    spinner.join()
    shutdown_executor(executor)
    node.destroy_node()
    source.destroy_node()
    context.try_shutdown()
    return result


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--seconds", type=float, default=3.0)
    parser.add_argument("--rate", type=float, default=1000.0, help="messages/s offered in all")
    parser.add_argument("--row", nargs=2, metavar=("EXECUTOR", "SWITCH_S"), help=argparse.SUPPRESS)
    args = parser.parse_args()
    if args.row:
        print(json.dumps(measure(args.row[0], float(args.row[1]), args.seconds, args.rate)))
        return
    results = {}
    for kind in EXECUTORS:
        for interval in SWITCH_INTERVALS:
            out = subprocess.run([sys.executable, __file__, "--row", kind, str(interval),
                                  "--seconds", str(args.seconds), "--rate", str(args.rate)],
                                 capture_output=True, text=True, check=True, env=os.environ)
            results[(kind, interval)] = json.loads(out.stdout.strip().splitlines()[-1])
    reference = results[("multi", 5e-3)]
    ref_cpu_per_k = reference["cpu_s"] / max(reference["received"], 1) * 1000
    rows = []
    for (kind, interval), r in results.items():
        cpu_per_k = r["cpu_s"] / max(r["received"], 1) * 1000
        rows.append([f"{kind}-threaded", f"{interval * 1e3:g} ms", r["offered"], r["sent"],
                     r["publish_wall_s"], r["received"], cpu_per_k, ref_cpu_per_k / cpu_per_k])
    print_table(f"rclpy executors, {SUBSCRIPTIONS} subscriptions, {args.rate:g} msgs/s offered for "
                f"{args.seconds:g} s from a thread of the same process (reference: multi-threaded, "
                "5 ms GIL switch interval, rclpy's default)",
                ["executor", "GIL switch", "offered", "sent", "in wall s", "received",
                 "CPU s / 1000 msgs", "reference CPU / this"], rows)


if __name__ == "__main__":
    main()
