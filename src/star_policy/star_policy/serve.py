"""``star-serve`` (``ros2 run star_policy serve``): one checkpoint served over openpi's websocket
protocol, for policy nodes (``server: ws://host:port``) and openpi clients on other computers.

It binds to 127.0.0.1 unless ``--host`` says otherwise; on a lab network give it a shared
``--token`` (or ``STAR_SERVE_TOKEN`` in the environment, which stays out of the process list):
clients then need it (openpi's ``WebsocketClientPolicy(api_key=...)``, the node's
``remote.token``). No ROS: the server only needs torch and the checkpoint.
"""
from __future__ import annotations

import argparse
import asyncio
import ipaddress
import logging
import os
import signal
import sys

DESCRIPTION = __doc__.split("\n\n")[0]
_DTYPES = ("float32", "bfloat16")


def _parser() -> argparse.ArgumentParser:
    p = argparse.ArgumentParser(prog="star-serve", description=DESCRIPTION)
    p.add_argument("--checkpoint", required=True,
                   help="a star-train checkpoint directory, e.g. runs/tiny/checkpoints/last")
    p.add_argument("--host", default="127.0.0.1",
                   help="address to bind (default 127.0.0.1: this computer only; 0.0.0.0: all)")
    p.add_argument("--port", type=int, default=8000, help="TCP port (0: any free one; default 8000)")
    p.add_argument("--token", default=os.environ.get("STAR_SERVE_TOKEN") or None,
                   help="shared token clients must send (default: $STAR_SERVE_TOKEN, else none)")
    p.add_argument("--device", default="cpu", help="torch device (cpu, cuda, cuda:1, ...)")
    p.add_argument("--dtype", default="float32", choices=_DTYPES)
    p.add_argument("--num-threads", type=int, default=0,
                   help="torch intra-op threads (0: torch's default)")
    return p


def _is_loopback(host: str) -> bool:
    try:
        return ipaddress.ip_address(host).is_loopback
    except ValueError:
        return host == "localhost"


def main(argv: list[str] | None = None) -> int:
    args = _parser().parse_args(argv)
    logging.basicConfig(level=logging.INFO, format="[star-serve] %(message)s", stream=sys.stdout)
    log = logging.getLogger("star_serve")
    import torch

    from .model.policy import VTLAPolicy
    from .serving.served import ServedPolicy
    from .serving.server import PolicyServer

    if args.num_threads > 0:
        torch.set_num_threads(args.num_threads)
    try:
        policy = VTLAPolicy.from_checkpoint(args.checkpoint, device=args.device,
                                            dtype=getattr(torch, args.dtype))
    except (OSError, ValueError) as exc:
        print(f"star-serve: cannot load {args.checkpoint}: {exc}", file=sys.stderr)
        return 2
    served = ServedPolicy(policy)
    server = PolicyServer(served, args.host, args.port, args.token)
    if not _is_loopback(args.host) and server.token is None:
        log.warning("listening on %s without a token: anyone who reaches this port can drive "
                    "the model (give --token or STAR_SERVE_TOKEN)", args.host)

    def ready(port: int) -> None:
        meta = served.metadata
        log.info("%s from %s (%.1f M parameters, %s) serving on ws://%s:%d (health: "
                 "http://%s:%d/healthz), token %s", meta["model"], args.checkpoint,
                 meta["num_parameters"] / 1e6, meta["device"], args.host, port, args.host, port,
                 "required" if server.token else "not required")
        sys.stdout.flush()

    async def run() -> None:
        loop = asyncio.get_running_loop()
        for sig in (signal.SIGINT, signal.SIGTERM):
            loop.add_signal_handler(sig, server.request_stop)
        await server.run(on_ready=ready)

    try:
        asyncio.run(run())
    except OSError as exc:                  # e.g. the port is taken
        print(f"star-serve: cannot listen on {args.host}:{args.port}: {exc}", file=sys.stderr)
        return 2
    log.info("stopped after %d answers (%d refused observations)", served.answered, server.errors)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
