"""Write config/params/<executable>.yaml from the parameters the nodes really declare.

    python scripts/write_params.py          # rewrite every file
    python scripts/write_params.py --check  # exit 1 if a file differs (what the test checks)

Each node is built in a private rclpy context (the policy node with a tiny untrained
checkpoint, the replay with a generated session: their required source parameters are then
written with their real defaults, empty); the declared parameters, sorted, are written with
the descriptions below (``star_msgs_py.params_files``). Topic and service remappings
(``topics.*``, ``services.*``) and the policy settings of config/policy.yaml are described
generically.
"""
from __future__ import annotations

import argparse
import re
import sys
import tempfile
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT / "tests"))       # policy_fixtures.tiny_checkpoint

DESCRIPTIONS: dict[str, dict[str, str]] = {
    "sim": {
        "config_file": "sim.yaml to read ('': config/sim.yaml); the parameters below override it",
        "task": "task of config/tasks (takes effect at the next /sim/reset)",
        "seed": "episode seed (takes effect at the next /sim/reset)",
        "realtime": "pace at real time; false: as fast as the CPU allows (others: use_sim_time)",
        "render_width": "camera width in pixels (0: native)",
        "render_height": "camera height in pixels (0: native)",
        "tactile_noise": "add the tactile sensor noise model",
        "lockstep.enabled": "wait for the policy node's permits (star-eval)",
        "lockstep.timeout_s": "no permit for this long: warn once, run free",
        "disturbance.enabled": "send arms and hands off their targets in short windows (star-collect --disturb)",
        "disturbance.seed": "with the episode seed: the disturbance windows' draws",
    },
    "glove": {
        "config_file": "teleop.yaml to read ('': config/teleop.yaml)",
        "sides": "hands to teleoperate",
        "engaged": "teleoperation engaged (set explicitly; the paddle's engage press toggles it)",
    },
    "replay": {
        "mcap_path": "MCAP to replay glove/tracker/paddle streams from (or set motion)",
        "motion": "'session': publish a generated session instead of a file",
        "loop": "replay again and again (else the node exits when done)",
        "speed": "playback speed factor",
        "restamp": "rewrite header stamps to the publish time",
        "delay_s": "wait this long before playing (DDS discovery)",
        "wait_for_subscribers_s": "then wait at most this long for a subscriber on every stream",
        "duration_s": "length of a generated session",
        "rate_hz": "glove/tracker rate of a generated session",
        "config_file": "teleop.yaml for the generated session and the paddle buttons",
        "engage": "set the glove node's 'engaged' true before playing; engage presses masked",
        "glove_node": "the glove node that 'engage' engages",
    },
    "record": {
        "config_file": "recorder.yaml to read ('': config/recorder.yaml)",
        "output_dir": "directory the episodes are written to",
        "episode_prefix": "episode directory name prefix ('': the task)",
        "compression": "MCAP chunk compression: none, lz4 or zstd",
        "chunk_size_mb": "MCAP chunk size",
        "flush_period_s": "a chunk goes to the OS at least this often (crash loss bound)",
        "fsync": "also fsync each flushed chunk (survives power loss)",
        "chunk_crc": "CRC every chunk (star-recover verifies them)",
        "queue_max_mb": "writer queue bound; beyond it messages are dropped and counted",
        "min_free_space_mb": "refuse to start an episode on a disk with less free space",
        "task": "task name written into each episode",
        "operator": "operator name written into each episode",
        "max_clock_offset_s": "refuse a start while a stream is stamped this far off the "
                              "node's clock (<= 0: no check)",
        "stream_executor": "taker: the recorder's own wait set (less CPU); node: rclpy's executor",
        "direct_io": "write the episode file past the page cache (O_DIRECT) where possible",
    },
    "infer": {
        "checkpoint": "checkpoint directory made by star-train (or set replay_dataset)",
        "replay_dataset": "an exported sim dataset whose recorded actions are replayed",
        "config_file": "policy.yaml to read ('': config/policy.yaml); dotted settings override it",
        "enabled": "publish commands (false: hold; settable live)",
        "inference.device": "torch device of the model, e.g. cpu or cuda",
        "limits.max_chunk_joint_offset_rad": "hand joint target farther than this from the "
                                             "current joint: refuse the chunk",
        "lockstep.enabled": "answer the sim's lockstep holds with permits (star-eval)",
        **{f"max_age_s.{group}": f"{group} older than this: hold and compute no chunk"
           for group in ("cameras", "tactile", "joint_states", "ee_pose")},
    },
    "expert": {
        "config_dir": "directory of the experts' YAML files ('': config/experts)",
        "rate_hz": "command rate",
        "hold_s": "hold the final pose this long after a plan ends",
        "variation_seed": "seed of the per-episode variation of the scripted motions",
        "variation_scale": "scale of that variation (config/experts/variation.yaml; 0: the nominal plan)",
        "lockstep.enabled": "act on the episode's tick grid as the sim reaches each tick",
    },
}
GENERIC = {"use_sim_time": "follow /clock (sim time) instead of the wall clock",
           "services.queue_depth": "requests a service holds while answering one (a burst up to it is answered)"}
BUILTIN = {"start_type_description_service"}      # rclpy's own, read-only
REQUIRED_DEFAULTS = {"infer": {"checkpoint": ""}, "replay": {"motion": ""}}
HEADER = ("Parameters of `star-{exe}` (node {node}) and their defaults, written by\n"
          "scripts/write_params.py from what the node declares. Use: star-{exe} --ros-args\n"
          "--params-file config/params/{exe}.yaml (edit a copy); -p NAME:=VALUE after it wins.")


def describe(exe: str, name: str) -> str:
    if name in DESCRIPTIONS[exe]:
        return DESCRIPTIONS[exe][name]
    if name in GENERIC:
        return GENERIC[name]
    if name.startswith("topics."):
        return f"topic of contract stream {name[len('topics.'):]}"
    if name.startswith("services."):
        return f"service name of contract service {name[len('services.'):]}"
    if exe == "infer":
        return POLICY_COMMENTS.get(name, "config/policy.yaml setting of this name")
    return ""


def yaml_comments(path: Path) -> dict[str, str]:
    """``dotted.key -> its trailing comment`` of a nested YAML file (continuation comment
    lines under a key are left out)."""
    comments, stack = {}, []
    for line in path.read_text(encoding="utf-8").splitlines():
        match = re.match(r"^(?P<indent> *)(?P<key>[A-Za-z_]\w*):(?P<rest>.*)$", line)
        if not match:
            continue
        depth = len(match["indent"]) // 2
        stack[depth:] = [match["key"]]
        if "#" in match["rest"]:
            comments[".".join(stack)] = match["rest"].split("#", 1)[1].strip()
    return comments


POLICY_COMMENTS = yaml_comments(ROOT / "config" / "policy.yaml")


def build(exe: str, context, tmp: Path):
    from rclpy.parameter import Parameter

    if exe == "sim":
        from star_sim_bridge.sim_node import SimNode
        return SimNode(context=context)
    if exe == "glove":
        from star_teleop.glove_node import GloveTeleopNode
        return GloveTeleopNode(context=context)
    if exe == "replay":
        from star_teleop.replay_node import ReplayNode
        return ReplayNode(context=context, parameter_overrides=[
            Parameter("motion", value="session"), Parameter("delay_s", value=3600.0)])
    if exe == "record":
        from star_teleop.record_node import RecorderNode
        return RecorderNode(context=context)
    if exe == "infer":
        from policy_fixtures import tiny_checkpoint
        from star_policy.infer_node import PolicyNode
        return PolicyNode(context=context, parameter_overrides=[
            Parameter("checkpoint", value=str(tiny_checkpoint(tmp / "ckpt")))])
    if exe == "expert":
        from star_sim_bridge.expert_node import ExpertNode
        return ExpertNode(context=context)
    raise ValueError(exe)


def declared(exe: str, tmp: Path) -> tuple[str, list]:
    """The node name and its declared parameters (name, default, description), sorted."""
    import rclpy
    from rclpy.signals import SignalHandlerOptions

    from star_msgs_py.params_files import ParamEntry

    context = rclpy.Context()
    rclpy.init(context=context, args=[], signal_handler_options=SignalHandlerOptions.NO)
    node = build(exe, context, tmp)
    try:
        values = {name: p.value for name, p in node._parameters.items()
                  if name not in BUILTIN}
        values.update(REQUIRED_DEFAULTS.get(exe, {}))
        if exe == "replay":
            values["delay_s"] = 1.0
        return node.get_name(), [ParamEntry(n, values[n], describe(exe, n)) for n in sorted(values)]
    finally:
        node.destroy_node()
        context.try_shutdown()


def render(exe: str, tmp: Path) -> str:
    from star_msgs_py.params_files import format_params_file

    node, entries = declared(exe, tmp)
    return format_params_file(node, entries, HEADER.format(exe=exe, node=node))


def main(argv: list[str] | None = None) -> int:
    from star_msgs_py.params_files import params_file

    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--check", action="store_true", help="compare instead of writing")
    parser.add_argument("executables", nargs="*", default=list(DESCRIPTIONS))
    args = parser.parse_args(argv)
    stale = []
    with tempfile.TemporaryDirectory() as tmp:
        for exe in args.executables:
            text, path = render(exe, Path(tmp)), params_file(exe)
            if args.check:
                if not path.is_file() or path.read_text(encoding="utf-8") != text:
                    stale.append(str(path))
            else:
                path.write_text(text, encoding="utf-8")
                print(f"wrote {path}")
    if stale:
        print(f"out of date (python scripts/write_params.py): {stale}", file=sys.stderr)
        return 1
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
