"""Local vs remote-on-loopback inference latency with the ``cpu`` preset (issue 14).

Local: ``VTLAPolicy.infer`` in this process. Remote: the policy node's client
(``RemotePolicy.infer``: the observation packed openpi-style, sent over a websocket on
127.0.0.1, the answer unpacked) against ``star-serve`` in its own process on the same
checkpoint, with the same torch thread count; the server's own model time (its
``policy_timing.infer_ms``) is shown beside. Per call, the round trip less the server's model call is what serving
adds (packing, loopback transfer, the server's checks, unpacking). The two run one after the other (the server idles
during the local run) on the same inputs and seeds, and the chunks are checked identical.

Usage: ``python bench/serve.py [--repeats 10] [--threads 1]``
"""
from __future__ import annotations

import argparse
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import numpy as np
import torch

sys.path.insert(0, str(Path(__file__).resolve().parent))
from _common import median, percentile, print_table  # noqa: E402
from policy_node import INSTRUCTION, bench_checkpoint  # noqa: E402


def observation():
    from star_msgs_py.contract import CAMERAS
    from star_msgs_py.taxels import default_layout
    from star_policy.model.preprocessing import RawObservation

    rng = np.random.default_rng(2)
    images = {n: rng.integers(0, 256, (224, 224, 3), dtype=np.uint8) for n in CAMERAS}
    tactile = default_layout().tactile_image(rng.uniform(0.0, 2.0, (2, 268)).astype(np.float32))
    state = np.zeros(64, np.float32)
    state[[6, 13]] = 1.0
    return RawObservation(images, tactile, state, INSTRUCTION)


def timed(fn, repeats: int, warmup: int = 2) -> tuple[list[float], list]:
    out = [fn(k) for k in range(warmup)]
    samples = []
    for k in range(warmup, warmup + repeats):
        start = time.perf_counter()
        out.append(fn(k))
        samples.append(time.perf_counter() - start)
    return samples, out


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--repeats", type=int, default=10)
    parser.add_argument("--threads", type=int, default=1, help="torch threads, both sides")
    args = parser.parse_args()
    from star_policy.model.policy import VTLAPolicy
    from star_policy.serving.client import RemotePolicy
    from star_policy.serving.protocol import observation_to_wire, packb

    torch.set_num_threads(args.threads)
    obs = observation()
    with tempfile.TemporaryDirectory() as work:
        checkpoint = bench_checkpoint(Path(work) / "ckpt")
        policy = VTLAPolicy.from_checkpoint(checkpoint)
        local, local_out = timed(lambda k: policy.infer(obs.images, obs.tactile_images, obs.state,
                                                        obs.instruction, seed=k), args.repeats)
        del policy
        proc = subprocess.Popen([sys.executable, "-m", "star_policy.serve", "--checkpoint",
                                 str(checkpoint), "--host", "127.0.0.1", "--port", "0",
                                 "--num-threads", str(args.threads)],
                                stdout=subprocess.PIPE, stderr=subprocess.STDOUT, text=True)
        try:
            port = None
            for line in proc.stdout:
                if " serving on ws://" in line:
                    port = int(line.split(" serving on ws://")[1].split(" ")[0].rsplit(":", 1)[1])
                    break
            if port is None:
                raise SystemExit("star-serve did not start")
            remote = RemotePolicy(f"ws://127.0.0.1:{port}", timeout_s=120.0)
            remote.connect()
            server_ms, overhead = [], []

            def call(k):
                start = time.perf_counter()
                chunk = remote.infer(obs, seed=k)
                server_ms.append(remote.last_timing["infer_ms"])
                overhead.append(time.perf_counter() - start - server_ms[-1] / 1e3)
                return chunk
            far, far_out = timed(call, args.repeats)
            remote.close()
        finally:
            proc.terminate()
            proc.wait(timeout=30)
    same = all(np.array_equal(a, b) for a, b in zip(local_out, far_out))
    server = server_ms[2:]
    payload = len(packb(observation_to_wire(obs, seed=0)))
    ms = lambda xs: (f"{1e3 * median(xs):.0f}", f"{1e3 * percentile(xs, 90):.0f}")  # noqa: E731
    print_table(f"cpu preset, {args.threads} torch thread(s), {args.repeats} calls each "
                f"(observation message {payload / 1e6:.2f} MB; identical chunks: {same})",
                ["path", "median ms", "p90 ms"],
                [["local VTLAPolicy.infer", *ms(local)],
                 ["remote on loopback (RemotePolicy.infer)", *ms(far)],
                 ["  of which the server's model call", *ms([x / 1e3 for x in server])]])
    print(f"remote - local (medians): {1e3 * (median(far) - median(local)):+.0f} ms; per call, "
          f"round trip - the server's model call (packing, loopback, checks, unpacking): median "
          f"{1e3 * median(overhead[2:]):.1f} ms, p90 {1e3 * percentile(overhead[2:], 90):.1f} ms")
    return 0 if same else 1


if __name__ == "__main__":
    raise SystemExit(main())
