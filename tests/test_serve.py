"""star-serve on loopback against openpi's own client (PyPI openpi-client 0.1.2, unchanged):
metadata on connect, the same chunk as the model in-process, openpi's timing keys, error
replies that keep the connection, the health check, the token, one model for two clients; and
the node's client (RemotePolicy) with its reconnect back-off."""
import threading
import urllib.request

import numpy as np
import pytest
import websockets
from openpi_client import msgpack_numpy
from openpi_client.websocket_client_policy import WebsocketClientPolicy

from policy_fixtures import tiny_checkpoint
from star_msgs_py.vectors import ACTIVE_MASK
from star_policy.model.policy import VTLAPolicy
from star_policy.model.preprocessing import RawObservation
from star_policy.serving.client import Backoff, RemotePolicy, ServerError
from star_policy.serving.protocol import (MalformedObservation, observation_from_wire,
                                          observation_to_wire, packb, unpackb)
from star_policy.serving.served import ServedPolicy
from star_policy.serving.server import PolicyServer

HOST = "127.0.0.1"


@pytest.fixture(scope="module")
def policy(tmp_path_factory):
    return VTLAPolicy.from_checkpoint(tiny_checkpoint(tmp_path_factory.mktemp("serve") / "ckpt"))


@pytest.fixture
def server(policy):
    srv = PolicyServer(ServedPolicy(policy), HOST, 0).start()
    yield srv
    srv.stop()


def raw_observation(served: ServedPolicy, seed: int = 0) -> RawObservation:
    rng = np.random.default_rng(seed)
    images = {c: rng.integers(0, 255, (48, 64, 3), dtype=np.uint8) for c in served.cameras}
    size = served.tactile_size
    tactile = rng.random((2, size, size, 3), dtype=np.float32) if size else None
    state = np.where(ACTIVE_MASK, rng.normal(0, 0.1, 64), 0.0).astype(np.float32)
    return RawObservation(images, tactile, state, "pick up the can")


def test_wire_format_is_openpi_msgpack_numpy_both_ways():
    value = {"a": np.arange(6, dtype=np.float32).reshape(2, 3), "b": np.int64(7), "c": "x",
             "d": {"e": np.zeros((0, 4), np.uint8)}}
    for ours, theirs in ((packb, msgpack_numpy.unpackb), (msgpack_numpy.packb, unpackb)):
        back = theirs(ours(value))
        assert back["a"].dtype == np.float32 and np.array_equal(back["a"], value["a"])
        assert back["b"] == 7 and back["b"].dtype == np.int64 and back["c"] == "x"
        assert back["d"]["e"].shape == (0, 4)


def test_observation_checks_name_the_problem(policy):
    served = ServedPolicy(policy)
    wire = observation_to_wire(raw_observation(served))
    raw, options = observation_from_wire(wire, served.cameras, served.tactile_size)
    assert options == {"seed": None, "num_steps": None, "rtc": None}
    assert raw.instruction == "pick up the can"
    cases = [({k: v for k, v in wire.items() if k != "state"}, "missing keys ['state']"),
             ({**wire, "state": wire["state"].astype(np.float64)}, "'state' must be float32"),
             ({**wire, "state": np.full(64, np.nan, np.float32)}, "NaN"),
             ({**wire, "images": {}}, "lacks cameras"),
             ({**wire, "seed": "3"}, "'seed' must be an integer")]
    for obs, text in cases:
        with pytest.raises(MalformedObservation, match=text.replace("[", r"\[").replace("]", r"\]")):
            observation_from_wire(obs, served.cameras, served.tactile_size)


def test_openpi_client_gets_metadata_and_the_models_chunk(server, policy):
    client = WebsocketClientPolicy(host=HOST, port=server.port)
    meta = client.get_server_metadata()
    assert meta["server"] == "star-serve" and meta["action_horizon"] == 50
    assert meta["cameras"] == list(server.served.cameras)
    obs = raw_observation(server.served)
    first = client.infer(observation_to_wire(obs, seed=5))
    local = policy.infer(obs.images, obs.tactile_images, obs.state, obs.instruction, seed=5)
    assert first["actions"].dtype == np.float32 and first["actions"].shape == (50, 64)
    np.testing.assert_array_equal(first["actions"], local)      # same model, same noise
    assert np.array_equal(first["state"], obs.state)
    assert first["policy_timing"]["infer_ms"] > 0 and first["server_timing"]["infer_ms"] > 0
    assert "prev_total_ms" not in first["server_timing"]      # openpi: from the second answer on
    second = client.infer(observation_to_wire(obs, seed=6))
    assert second["server_timing"]["prev_total_ms"] > 0
    assert not np.array_equal(second["actions"], first["actions"])


def test_malformed_observation_is_answered_and_the_connection_stays(server):
    client = WebsocketClientPolicy(host=HOST, port=server.port)
    good = observation_to_wire(raw_observation(server.served), seed=1)
    with pytest.raises(RuntimeError, match="malformed observation: missing keys"):
        client.infer({"state": good["state"]})
    bad_image = {**good, "images": {c: np.zeros((4, 4), np.uint8) for c in server.served.cameras}}
    with pytest.raises(RuntimeError, match=r"must be \(H, W, 3\)"):
        client.infer(bad_image)
    client._ws.send(b"\xc1 not msgpack")                      # raw garbage on the same socket
    assert "not a msgpack-numpy message" in client._ws.recv(timeout=30)
    assert client.infer(good)["actions"].shape == (50, 64)     # same connection, still served
    assert server.errors == 3 and server.connections == 1


def test_health_check_answers_ok(server):
    with urllib.request.urlopen(f"http://{HOST}:{server.port}/healthz", timeout=30) as reply:
        assert reply.status == 200 and reply.read() == b"OK\n"


def test_token_refuses_clients_without_it(policy):
    srv = PolicyServer(ServedPolicy(policy), HOST, 0, token="s3cret").start()
    try:
        for key in (None, "wrong"):
            with pytest.raises(websockets.InvalidStatus, match="401"):
                WebsocketClientPolicy(host=HOST, port=srv.port, api_key=key)
        assert srv.refused == 2
        client = WebsocketClientPolicy(host=HOST, port=srv.port, api_key="s3cret")
        assert client.infer(observation_to_wire(raw_observation(srv.served)))["actions"].shape == (50, 64)
    finally:
        srv.stop()


def test_two_clients_share_one_model(server):
    results, errors = {}, []

    def run(k):
        try:
            client = WebsocketClientPolicy(host=HOST, port=server.port)
            obs = raw_observation(server.served, seed=k)
            results[k] = [client.infer(observation_to_wire(obs, seed=k))["actions"] for _ in range(2)]
        except Exception as exc:       # surfaced below
            errors.append(exc)
    threads = [threading.Thread(target=run, args=(k,)) for k in range(2)]
    for t in threads:
        t.start()
    for t in threads:
        t.join()
    assert not errors and server.served.answered == 4 and server.connections == 2
    for k in range(2):                  # each client got its own (deterministic) answers
        np.testing.assert_array_equal(results[k][0], results[k][1])
    assert not np.array_equal(results[0][0], results[1][0])


def test_backoff_doubles_to_its_cap_and_resets():
    b = Backoff(0.5, 3.0)
    assert b.ready(0.0)
    assert [b.failed(0.0) for _ in range(5)] == [0.5, 1.0, 2.0, 3.0, 3.0]
    assert not b.ready(2.9) and b.ready(3.0)
    b.succeeded()
    assert b.ready(0.0) and b.failed(10.0) == 0.5


def test_remote_policy_fails_fast_while_backing_off_and_reconnects(policy):
    served = ServedPolicy(policy)
    srv = PolicyServer(served, HOST, 0).start()
    port = srv.port
    now = [0.0]
    events = []
    remote = RemotePolicy(f"ws://{HOST}:{port}", backoff=Backoff(1.0, 4.0), clock_s=lambda: now[0],
                          on_event=lambda kind, text: events.append(kind))
    obs = raw_observation(served)
    assert remote.connect()["action_horizon"] == 50
    assert remote.infer(obs, seed=2).shape == (50, 64) and remote.last_timing["server_infer_ms"] > 0
    srv.stop()
    with pytest.raises(ServerError, match="connection lost") as lost:
        remote.infer(obs)
    assert lost.value.connection and events == ["lost"] and not remote.connected
    with pytest.raises(ServerError, match="next try in 1.0 s"):
        remote.infer(obs)                    # inside the back-off: no network, fails fast
    srv = PolicyServer(served, HOST, port).start()
    try:
        now[0] = 1.0
        assert remote.infer(obs, seed=2).shape == (50, 64)
        assert events == ["lost", "reconnected"] and remote.reconnects == 1
        assert remote.backoff.failures == 0
    finally:
        srv.stop()
        remote.close()
