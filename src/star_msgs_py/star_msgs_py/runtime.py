"""Process plumbing shared by nodes, tests and benchmarks: localhost-only DDS, a private
ROS_DOMAIN_ID per run, a background executor, and console-script mains.
"""
from __future__ import annotations

import argparse
import fcntl
import os
import sys
import threading
import time
from collections.abc import Callable, Sequence
from pathlib import Path

_claimed: dict[int, int] = {}   # domain id -> the fd of its held lock


def force_localhost_discovery() -> None:
    """DDS discovery stays on loopback for every participant this process creates."""
    os.environ["ROS_AUTOMATIC_DISCOVERY_RANGE"] = "LOCALHOST"
    os.environ.pop("ROS_STATIC_PEERS", None)


def claim_domain_id(first: int = 20, last: int = 99) -> int:
    """Claim a ROS_DOMAIN_ID no other live process of this machine holds, set it, and return it.

    The claim is an flock on ``/tmp/star-ros-domain-<id>.lock`` held until the process exits,
    so concurrent test runs and benchmarks never share a DDS domain. A process claims once:
    later calls (a CLI's main run inside a test) return the domain it already holds, so its
    nodes and the processes it starts stay on one domain.
    """
    if _claimed:
        domain = next(iter(_claimed))
        os.environ["ROS_DOMAIN_ID"] = str(domain)
        return domain
    lock_dir = Path(os.environ.get("STAR_LOCK_DIR", "/tmp"))
    start = os.getpid() % (last - first + 1)
    for k in range(last - first + 1):
        domain = first + (start + k) % (last - first + 1)
        fd = os.open(lock_dir / f"star-ros-domain-{domain}.lock", os.O_CREAT | os.O_RDWR, 0o666)
        try:
            fcntl.flock(fd, fcntl.LOCK_EX | fcntl.LOCK_NB)
        except BlockingIOError:
            os.close(fd)
            continue
        _claimed[domain] = fd
        os.environ["ROS_DOMAIN_ID"] = str(domain)
        return domain
    raise RuntimeError(f"every ROS_DOMAIN_ID in {first}..{last} is claimed by another process")


GIL_SWITCH_INTERVAL_S = 1e-4


def short_gil_switch_interval() -> None:
    """Let a thread that wants the GIL get it within 0.1 ms instead of Python's default 5 ms.

    For processes where a compute thread that keeps releasing and retaking the GIL (torch ops,
    mj_step) shares the interpreter with busy executor threads: each retake could wait a full
    interval. Measured on the 2-core machine: the policy node's ``cpu`` chunk 245-273 ms vs
    278-282 ms; sim + expert + recorder in one process (star-collect) 11 s per 8.9 sim s
    episode vs 30-53 s. Process-wide; called by the mains and sessions that need it.
    """
    sys.setswitchinterval(GIL_SWITCH_INTERVAL_S)


def shutdown_executor(executor, timeout_sec: float = 1.0) -> None:
    """Shut an executor down and wait until no callback of it runs any more.

    rclpy 7.1's ``MultiThreadedExecutor.shutdown`` returns while its thread pool still runs
    queued callbacks (which then touch destroyed nodes); so the pool is drained here too,
    before the caller destroys its nodes.
    """
    executor.shutdown(timeout_sec=timeout_sec)
    pool = getattr(executor, "_executor", None)
    if pool is not None:
        pool.shutdown(wait=True)


def topic_parameter(node, key: str) -> str:
    """Topic name of contract key ``key`` for ``node``: parameter ``topics.<key>`` ('/' -> '.',
    e.g. ``topics.left_hand.tactile``), defaulting to the contract's name. Every node remaps its
    topics this one way."""
    from .contract import topic

    return _name_parameter(node, "topics." + key.replace("/", "."), topic(key).name)


def contract_publisher(node, key: str, qos=None):
    """A publisher of contract topic ``key`` on ``node``: the contract's type and QoS (or
    ``qos``), on the name of parameter ``topics.<key>`` (see :func:`topic_parameter`)."""
    from .contract import message_class, topic
    from .qos import qos_for

    spec = topic(key)
    return node.create_publisher(message_class(spec.msg_type), topic_parameter(node, key),
                                 qos or qos_for(spec))


def service_parameter(node, key: str) -> str:
    """Service name of contract key ``key``: parameter ``services.<key>`` ('/' -> '.')."""
    from .contract import SERVICES

    return _name_parameter(node, "services." + key.replace("/", "."), SERVICES[key].name)


def _name_parameter(node, param: str, default: str) -> str:
    if not node.has_parameter(param):
        node.declare_parameter(param, default)
    return node.get_parameter(param).value


def call_service(node, srv_type: type, name: str, request: object | None = None, *,
                 timeout_s: float = 30.0) -> object:
    """Call service ``name`` from ``node`` (spun by another thread) and return the response.

    Raises TimeoutError when the service does not appear, or does not answer, within
    ``timeout_s`` each; the client is destroyed either way.
    """
    client = node.create_client(srv_type, name)
    try:
        if not client.wait_for_service(timeout_sec=timeout_s):
            raise TimeoutError(f"service {name} is not available within {timeout_s} s")
        future = client.call_async(srv_type.Request() if request is None else request)
        deadline = time.monotonic() + timeout_s
        while not future.done():
            if time.monotonic() > deadline:
                raise TimeoutError(f"service {name} did not answer within {timeout_s} s")
            time.sleep(0.01)
        return future.result()
    finally:
        node.destroy_client(client)


class SpinThread:
    """Spin nodes in the background, each in a single-threaded executor and thread of its own,
    as if each had its own process; ``stop()`` (or leaving the ``with``) joins them.

    Why not one multi-threaded executor for all: rclpy's multi-threaded executor adds a thread
    pool hop and GIL hand-offs per callback; ``bench/executors.py`` measured 6.6-28x the CPU per
    message of a single-threaded one and lost a third of 1000 msgs/s, and one executor shared
    by the sim, the teleop and a test probe starved the sim's command subscriptions for seconds.
    Executors must be shut down before ``rclpy.shutdown()``, or the process aborts at exit.
    """

    def __init__(self, nodes: Sequence = (), *, context=None):
        self._context = context
        self._spinners: list[tuple[object, threading.Thread]] = []
        self._stopping = threading.Event()
        self._started = False
        for node in nodes:
            self.add(node)

    def add(self, node) -> None:
        """Spin ``node`` too (from now, if already started)."""
        from rclpy.executors import SingleThreadedExecutor

        executor = SingleThreadedExecutor(context=self._context)
        executor.add_node(node)
        thread = threading.Thread(target=self._spin, args=(executor,), daemon=True,
                                  name=f"star-spin-{node.get_name()}")
        self._spinners.append((executor, thread))
        if self._started:
            thread.start()

    def _spin(self, executor) -> None:
        from rclpy.executors import ExternalShutdownException

        while not self._stopping.is_set():
            try:
                executor.spin_once(timeout_sec=0.05)
            except (ExternalShutdownException, KeyboardInterrupt):
                break

    def start(self) -> "SpinThread":
        self._started = True
        for _, thread in self._spinners:
            thread.start()
        return self

    def stop(self) -> None:
        self._stopping.set()
        for executor, thread in self._spinners:
            if thread.is_alive():
                thread.join(timeout=5.0)
            shutdown_executor(executor, timeout_sec=1.0)
        self._spinners.clear()

    def __enter__(self) -> "SpinThread":
        return self.start()

    def __exit__(self, *exc) -> None:
        self.stop()


SIM_TIME_ENV = "STAR_USE_SIM_TIME"


def sim_time_requested() -> bool:
    """Whether ``STAR_USE_SIM_TIME`` (1/true/yes) puts every star-* node on sim time."""
    return os.environ.get(SIM_TIME_ENV, "").strip().lower() in ("1", "true", "yes", "on")


def node_main(prog: str, description: str, make_nodes: Callable[[], Sequence],
              argv: Sequence[str] | None = None, *, clock_source: bool = False,
              params: str | None = None) -> int:
    """Run a console-script node: ``--help`` prints usage; ROS arguments follow ``--ros-args``.

    ``make_nodes`` is called after ``rclpy.init`` and returns the nodes to spin until SIGINT or
    SIGTERM (or until a node sets its ``exit_requested`` event), in one single-threaded
    executor (see :class:`SpinThread` for why not a multi-threaded one); the GIL switch
    interval is shortened for the nodes' own worker threads. Either signal, in any state (in a
    callback; while the nodes are built it waits until they are), unwinds to the nodes'
    ``destroy_node`` (which seals what they write) and exits 0; cleanup cut short by
    :mod:`star_msgs_py.stop_signals`'s deadline exits 128 + the signal. rclpy's own signal handlers are not installed. Malformed ROS
    arguments, and a user error raised while the nodes are built (a missing parameter, a bad
    value, a missing file: see :mod:`star_msgs_py.cli`), end as one line and exit status 2;
    ``STAR_DEBUG=1`` shows their traceback. ``STAR_USE_SIM_TIME=1`` in the environment sets
    ``use_sim_time:=true`` on the nodes (a ``-p use_sim_time:=...`` given after it wins), except
    for the ``clock_source`` (star-sim, which publishes ``/clock``). ``params`` names the
    executable's ``config/params/<params>.yaml``, which ``--help`` lists
    (:mod:`star_msgs_py.params_files`).
    """
    import rclpy
    from rclpy.executors import ExternalShutdownException, SingleThreadedExecutor
    from rclpy.signals import SignalHandlerOptions

    from .cli import debug_enabled, report_user_error, user_error_types
    from .params_files import help_text
    from .stop_signals import StopRequested, StopSignals

    argv = list(sys.argv[1:] if argv is None else argv)
    ros_args = argv[argv.index("--ros-args"):] if "--ros-args" in argv else []
    own_args = argv[:len(argv) - len(ros_args)]
    epilog = ("ROS parameters and remappings go after --ros-args, e.g. --ros-args -p "
              f"use_sim_time:=true ({SIM_TIME_ENV}=1 sets it on every star-* node but star-sim)")
    listing = help_text(params) if params else ""
    parser = argparse.ArgumentParser(prog=prog, description=description,
                                     formatter_class=argparse.RawDescriptionHelpFormatter,
                                     epilog=epilog + ("\n\n" + listing if listing else ""))
    parser.parse_args(own_args)
    if sim_time_requested() and not clock_source:
        ros_args = ["--ros-args", "-p", "use_sim_time:=true", *ros_args[1:]]
    force_localhost_discovery()
    stop = StopSignals(prog)
    try:
        rclpy.init(args=["--ros-args", *ros_args[1:]] if ros_args else None,
                   signal_handler_options=SignalHandlerOptions.NO)
    except RuntimeError as exc:     # rclpy's RCLError: ROS arguments rcl cannot parse
        stop.finished()
        if debug_enabled():
            raise
        return report_user_error(prog, ValueError(f"invalid ROS arguments {ros_args[1:]}: {exc}"))
    nodes = []
    short_gil_switch_interval()
    executor = SingleThreadedExecutor()
    try:
        try:
            with stop.deferred():       # a signal now unwinds once every node exists
                nodes = list(make_nodes())
        except user_error_types() as exc:
            if debug_enabled():
                raise
            return report_user_error(prog, exc)
        for node in nodes:
            executor.add_node(node)
        while rclpy.ok() and not any(_exit_requested(node) for node in nodes):
            executor.spin_once(timeout_sec=0.1)     # a signal's handler runs between spins
    except (StopRequested, KeyboardInterrupt, ExternalShutdownException):
        pass
    finally:
        stop.unwinding()
        shutdown_executor(executor, timeout_sec=2.0)
        for node in nodes:
            node.destroy_node()
        if rclpy.ok():
            rclpy.shutdown()
        stop.finished()
    return max([int(getattr(node, "exit_code", 0)) for node in nodes], default=0)


def _exit_requested(node) -> bool:
    """A node that is done (star-replay after its replay) sets its ``exit_requested`` event;
    node_main then ends with the largest ``exit_code`` of its nodes."""
    event = getattr(node, "exit_requested", None)
    return event is not None and event.is_set()


def not_implemented_main(prog: str, description: str, missing: str,
                         argv: Sequence[str] | None = None) -> int:
    """A console script whose implementation has not landed: ``--help`` works, running says so."""
    parser = argparse.ArgumentParser(prog=prog, description=description)
    parser.parse_known_args(list(sys.argv[1:] if argv is None else argv))
    print(f"{prog}: not implemented yet: {missing}", file=sys.stderr)
    return 3
