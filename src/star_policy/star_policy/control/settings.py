"""config/policy.yaml -> :class:`PolicySettings` (node parameters override it by name)."""
from __future__ import annotations

import dataclasses
import os
from dataclasses import dataclass, field
from pathlib import Path

import yaml

from star_msgs_py.paths import config_path

from .safety import SafetyLimits

AGE_GROUPS = ("cameras", "tactile", "joint_states", "ee_pose")


@dataclass(frozen=True)
class InferenceSettings:
    num_steps: int = 10
    seed: int = -1
    device: str = "cpu"
    dtype: str = "float32"
    num_threads: int = 0
    mask_tactile: bool = False      # hide every tactile token when sampling (Tab. III "mask T")

    def torch_threads(self) -> int:
        """``num_threads``, or for 0 every core but one (left to the executor and DDS)."""
        return self.num_threads if self.num_threads > 0 else max(1, (os.cpu_count() or 2) - 1)


@dataclass(frozen=True)
class LockstepSettings:
    """Lockstep evaluation (control/lockstep.py): the sim waits for this node."""

    enabled: bool = False
    latency_s: float = 0.1          # the target computer's observation -> chunk latency
    timeout_s: float = 30.0         # announced samples missing this long: warn, go on


@dataclass(frozen=True)
class RTCSettings:
    """Real-time chunking (star_policy/model/rtc.py): each chunk continues the executing one."""

    enabled: bool = False
    max_guidance: float = 5.0       # the paper's beta: cap of the guidance weight


@dataclass(frozen=True)
class RemoteSettings:
    """How the node reaches a star-serve server (``server`` set; star_policy/serving/client.py)."""

    token: str = ""                 # the server's shared token ('': $STAR_SERVE_TOKEN, else none)
    timeout_s: float = 10.0         # connect / answer deadline; past it the connection is dropped
    reconnect_min_s: float = 0.5    # first reconnect delay after a failure, doubling ...
    reconnect_max_s: float = 8.0    # ... up to this
    startup_timeout_s: float = 60.0  # at start, wait this long for the server, then give up


@dataclass(frozen=True)
class PolicySettings:
    server: str = ""
    rate_hz: float = 30.0
    replan_steps: int = 25
    temporal_ensemble: bool = False
    ensemble_decay: float = 0.01
    stats_period_s: float = 10.0
    inference: InferenceSettings = field(default_factory=InferenceSettings)
    max_age_s: dict[str, float] = field(default_factory=lambda: dict.fromkeys(AGE_GROUPS, 0.2))
    limits: SafetyLimits = field(default_factory=SafetyLimits)
    lockstep: LockstepSettings = field(default_factory=LockstepSettings)
    remote: RemoteSettings = field(default_factory=RemoteSettings)
    rtc: RTCSettings = field(default_factory=RTCSettings)

    @classmethod
    def load(cls, path: str | Path | None = None) -> "PolicySettings":
        path = Path(path) if path else config_path("policy.yaml")
        with open(path, encoding="utf-8") as handle:
            data = yaml.safe_load(handle) or {}
        try:
            return cls.from_dict(data)
        except TypeError as exc:       # a nested section with a key its dataclass lacks
            raise ValueError(f"{path}: {exc}") from exc
        except ValueError as exc:
            raise ValueError(f"{path}: {exc}") from exc

    @classmethod
    def from_dict(cls, data: dict) -> "PolicySettings":
        data = dict(data)
        known = {f.name for f in dataclasses.fields(cls)}
        unknown = sorted(set(data) - known)
        if unknown:
            raise ValueError(f"unknown policy settings {unknown}")
        if "inference" in data:
            data["inference"] = InferenceSettings(**data["inference"])
        if "limits" in data:
            data["limits"] = SafetyLimits(**data["limits"])
        if "lockstep" in data:
            data["lockstep"] = LockstepSettings(**data["lockstep"])
        if "remote" in data:
            data["remote"] = RemoteSettings(**data["remote"])
        if "rtc" in data:
            data["rtc"] = RTCSettings(**data["rtc"])
        if "max_age_s" in data:
            ages = {k: float(v) for k, v in data["max_age_s"].items()}
            if set(ages) != set(AGE_GROUPS):
                raise ValueError(f"max_age_s needs exactly {list(AGE_GROUPS)}, got {sorted(ages)}")
            data["max_age_s"] = ages
        return cls(**data)

    def flat(self) -> dict[str, object]:
        """Every setting as a dotted ROS parameter name -> default value."""
        out: dict[str, object] = {}

        def walk(prefix: str, value) -> None:
            if dataclasses.is_dataclass(value):
                for f in dataclasses.fields(value):
                    walk(f"{prefix}{f.name}.", getattr(value, f.name))
            elif isinstance(value, dict):
                for k, v in value.items():
                    walk(f"{prefix}{k}.", v)
            else:
                out[prefix[:-1]] = value
        walk("", self)
        return out

    @classmethod
    def from_flat(cls, flat: dict[str, object]) -> "PolicySettings":
        nested: dict = {}
        for name, value in flat.items():
            *parents, leaf = name.split(".")
            node = nested
            for p in parents:
                node = node.setdefault(p, {})
            node[leaf] = value
        return cls.from_dict(nested)

    def stream_max_age_s(self, keys: tuple[str, ...]) -> dict[str, float]:
        """Max age per observation stream key (observations.stream_keys) from the groups."""
        def group(key: str) -> str:
            if key.endswith("/image"):
                return "cameras"
            if key.endswith("/tactile"):
                return "tactile"
            return "ee_pose" if key.endswith("ee_pose") else "joint_states"
        return {k: self.max_age_s[group(k)] for k in keys if k != "instruction"}
