"""Failed trials keep their MCAP: the project's recorder node (``star_teleop.record_node``)
records every trial of an evaluation session on sim time, one episode per trial, through its
contract services; a successful trial's episode is discarded unless ``keep_all``."""
from __future__ import annotations

from pathlib import Path

from rclpy.parameter import Parameter

from star_msgs_py import contract
from star_msgs_py.contract import SERVICES

from ..simulation import SIM_TIME, SimSession, call


class TrialRecorder:
    """A TrialRunner observer owning a RecorderNode in ``session``."""

    def __init__(self, session: SimSession, directory: str | Path, keep_all: bool = False,
                 timeout_s: float = 60.0):
        from star_teleop.record_node import RecorderNode

        self.keep_all, self.timeout_s = keep_all, timeout_s
        self.node = session.add(RecorderNode(context=session.context, parameter_overrides=[
            SIM_TIME, Parameter("output_dir", value=str(directory)),
            Parameter("operator", value="star-eval"), Parameter("min_free_space_mb", value=100.0)]))
        self._trigger = contract.service_class(SERVICES["recorder/start"].srv_type)
        self._clients = {key: session.probe.create_client(self._trigger, SERVICES[key].name)
                         for key in ("recorder/start", "recorder/stop", "recorder/discard")}
        self._path: str | None = None

    def _call(self, key: str) -> str:
        response = call(self._clients[key].call_async(self._trigger.Request()), self.timeout_s, key)
        if not response.success:
            raise RuntimeError(f"{key} failed: {response.message}")
        return response.message

    def begin(self, task: str, seed: int, episode_start_ns: int) -> None:
        self.node.set_parameters([Parameter("task", value=f"{task}_seed{seed}")])
        self._path = self._call("recorder/start")

    def end(self, result) -> dict:
        keep = self.keep_all or not result.status.success
        self._call("recorder/stop" if keep else "recorder/discard")
        return {"mcap": self._path if keep else None}
