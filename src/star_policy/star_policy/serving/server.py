"""The websocket transport of star-serve: openpi's protocol around a :class:`ServedPolicy`.

Per connection: the metadata dict first, then one answer per observation message, in order.
``server_timing`` in each answer is openpi's: ``infer_ms`` (this observation's model call, queue
included) and, from the second answer on, ``prev_total_ms`` (the previous observation from
receipt to sent answer). An observation the server cannot use (not msgpack, wrong keys, shapes
or dtypes, NaN) is answered by a text message saying why, and the connection stays open for the
next one (openpi closes it; its client raises on text either way). The model runs on one worker
thread, so clients share one model and the event loop keeps answering ``GET /healthz`` (200
``OK``) and new connections meanwhile. With a token, a handshake without ``Authorization:
Api-Key <token>`` (what openpi's client sends for ``api_key``) is refused with 401.
"""
from __future__ import annotations

import asyncio
import hmac
import http
import logging
import threading
import time
from concurrent.futures import ThreadPoolExecutor

import websockets
from websockets.asyncio.server import ServerConnection, serve

from .protocol import decode_request, packb
from .served import ServedPolicy

log = logging.getLogger("star_serve")
LOOPBACK = "127.0.0.1"


class PolicyServer:
    """Serves one :class:`ServedPolicy` on ``host:port`` (port 0: any free one, see ``port``)."""

    def __init__(self, served: ServedPolicy, host: str = LOOPBACK, port: int = 8000,
                 token: str | None = None):
        self.served, self.host, self.port = served, host, port
        self.token = token or None
        self.connections = 0           # opened so far
        self.open_connections = 0
        self.errors = 0                # observations answered with an error text
        self.refused = 0               # handshakes without the token
        self._executor = ThreadPoolExecutor(max_workers=1, thread_name_prefix="star-serve-model")
        self._stop: asyncio.Event | None = None
        self._loop: asyncio.AbstractEventLoop | None = None
        self._thread: threading.Thread | None = None
        self._ready = threading.Event()
        self._failure: BaseException | None = None

    # -- running --------------------------------------------------------------------------------
    async def run(self, on_ready=None) -> None:
        """Serve until :meth:`request_stop`; ``on_ready(port)`` once listening."""
        self._loop, self._stop = asyncio.get_running_loop(), asyncio.Event()
        async with serve(self._handler, self.host, self.port, compression=None, max_size=None,
                         process_request=self._process_request) as server:
            self.port = server.sockets[0].getsockname()[1]
            if on_ready is not None:
                on_ready(self.port)
            await self._stop.wait()

    def request_stop(self) -> None:
        """Stop serving (thread-safe); open connections are closed (1001 going away)."""
        if self._loop is not None and self._stop is not None:
            self._loop.call_soon_threadsafe(self._stop.set)

    def start(self, timeout_s: float = 30.0) -> "PolicyServer":
        """Serve from a background thread; returns once listening (``port`` is then set)."""
        def main() -> None:
            try:
                asyncio.run(self.run(on_ready=lambda _: self._ready.set()))
            except BaseException as exc:          # surfaced by start()
                self._failure = exc
                self._ready.set()
        self._thread = threading.Thread(target=main, name="star-serve", daemon=True)
        self._thread.start()
        if not self._ready.wait(timeout_s) or self._failure is not None:
            raise RuntimeError(f"star-serve did not start on {self.host}:{self.port}: {self._failure}")
        return self

    def stop(self) -> None:
        self.request_stop()
        if self._thread is not None:
            self._thread.join(timeout=10.0)
        self._executor.shutdown(wait=False, cancel_futures=True)

    @property
    def url(self) -> str:
        return f"ws://{self.host}:{self.port}"

    # -- protocol -------------------------------------------------------------------------------
    def _process_request(self, connection: ServerConnection, request):
        if request.path == "/healthz":
            return connection.respond(http.HTTPStatus.OK, "OK\n")
        if self.token is not None:
            given = request.headers.get("Authorization", "")
            if not hmac.compare_digest(given.encode(), f"Api-Key {self.token}".encode()):
                self.refused += 1
                log.warning("refused %s: no valid token", connection.remote_address)
                return connection.respond(http.HTTPStatus.UNAUTHORIZED,
                                          "star-serve: this server needs its token "
                                          "(header Authorization: Api-Key <token>)\n")
        return None

    async def _handler(self, websocket: ServerConnection) -> None:
        peer = websocket.remote_address
        self.connections += 1
        self.open_connections += 1
        log.info("connection from %s opened", peer)
        loop = asyncio.get_running_loop()
        previous_total_s = None
        try:
            await websocket.send(packb(self.served.metadata))
            async for message in websocket:
                received = time.monotonic()
                try:
                    obs = decode_request(message)
                    answer = await loop.run_in_executor(self._executor, self.served.answer, obs)
                except ValueError as exc:          # MalformedObservation and the model's checks
                    self.errors += 1
                    log.warning("observation from %s refused: %s", peer, exc)
                    await websocket.send(f"star-serve: malformed observation: {exc}")
                    continue
                except Exception as exc:           # keep serving the others
                    self.errors += 1
                    log.exception("inference failed for %s", peer)
                    await websocket.send(f"star-serve: inference failed: {type(exc).__name__}: {exc}")
                    continue
                timing = {"infer_ms": (time.monotonic() - received) * 1e3}
                if previous_total_s is not None:
                    timing["prev_total_ms"] = previous_total_s * 1e3
                answer["server_timing"] = timing
                await websocket.send(packb(answer))
                previous_total_s = time.monotonic() - received
        except websockets.ConnectionClosed:
            pass
        finally:
            self.open_connections -= 1
            log.info("connection from %s closed", peer)
