"""config/sim.yaml -> :class:`SimConfig` (with overrides, e.g. from node parameters)."""
from __future__ import annotations

import dataclasses
from dataclasses import dataclass
from pathlib import Path

import yaml

from star_msgs_py.contract import CameraSpec
from star_msgs_py.paths import config_path

from .disturbance import DisturbanceSettings
from .kinematics import IkParams

STREAMS = ("joint_states", "ee_pose", "tactile", "cameras", "clock", "episode_status",
           "task_detection")


@dataclass(frozen=True)
class RenderSettings:
    """Offscreen rendering knobs; ``width``/``height`` None renders at native resolution."""

    width: int | None = None
    height: int | None = None
    shadows: bool = False
    msaa_samples: int = 0
    reflections: bool = False
    skybox: bool = False

    def size(self, camera: CameraSpec) -> tuple[int, int]:
        """(width, height) a camera renders at."""
        return (self.width or camera.width, self.height or camera.height)


@dataclass(frozen=True)
class SimConfig:
    task: str
    seed: int
    realtime: bool
    timestep: float
    settle_time: float
    contact_solref: tuple[float, ...]
    contact_solimp: tuple[float, ...]
    rates: dict[str, float]
    render: RenderSettings
    tactile_noise: bool
    ik: IkParams
    lockstep: bool = False            # wait for the policy's permits (lockstep.py)
    lockstep_timeout_s: float = 30.0  # no permit for this long: warn once, run free
    disturbance: DisturbanceSettings = DisturbanceSettings()   # off: the commands as sent

    @classmethod
    def load(cls, path: str | Path | None = None, **overrides) -> "SimConfig":
        """Read sim.yaml (default config/sim.yaml); keyword overrides replace top-level fields
        (``task``, ``seed``, ``realtime``, ``timestep``, ``tactile_noise``, ``lockstep``,
        ``lockstep_timeout_s``, ``render`` and ``disturbance`` as their settings or a dict of
        fields to change, ``rates`` merged into the file's rates)."""
        path = path or config_path("sim.yaml")
        with open(path, encoding="utf-8") as handle:
            doc = yaml.safe_load(handle)
        try:
            return cls._from_doc(doc, overrides)
        except KeyError as exc:
            raise ValueError(f"{path}: missing key {exc}") from exc
        except (TypeError, ValueError) as exc:   # TypeError: a section with an unknown key
            raise ValueError(f"{path}: {exc}") from exc

    @classmethod
    def _from_doc(cls, doc: dict, overrides: dict) -> "SimConfig":
        rates = {k: float(v) for k, v in doc["rates"].items()}
        missing = set(STREAMS) - set(rates)
        if missing:
            raise ValueError(f"sim config lacks rates for {sorted(missing)}")
        render = doc.get("render", {})
        config = cls(task=str(doc["task"]), seed=int(doc["seed"]), realtime=bool(doc["realtime"]),
                     timestep=float(doc["physics"]["timestep"]),
                     settle_time=float(doc["physics"]["settle_time"]),
                     contact_solref=tuple(map(float, doc["physics"]["contact_solref"])),
                     contact_solimp=tuple(map(float, doc["physics"]["contact_solimp"])), rates=rates,
                     render=RenderSettings(**render),
                     tactile_noise=bool(doc.get("tactile", {}).get("noise", True)),
                     ik=IkParams(**doc.get("ik", {})),
                     lockstep=bool(doc.get("lockstep", {}).get("enabled", False)),
                     lockstep_timeout_s=float(doc.get("lockstep", {}).get("timeout_s", 30.0)),
                     disturbance=_disturbance(doc.get("disturbance") or {}))
        for section in ("render", "disturbance"):
            if isinstance(overrides.get(section), dict):
                overrides[section] = dataclasses.replace(getattr(config, section),
                                                         **overrides[section])
        if "rates" in overrides:
            overrides["rates"] = {**config.rates, **overrides["rates"]}
        config = dataclasses.replace(config, **overrides)
        bad = {k: v for k, v in config.rates.items() if not v > 0}
        if bad or config.timestep <= 0:
            raise ValueError(f"sim config needs positive rates and timestep, got "
                             f"{bad or config.timestep}")
        return config


def _disturbance(doc: dict) -> DisturbanceSettings:
    if "duration_s" in doc:
        doc = {**doc, "duration_s": tuple(map(float, doc["duration_s"]))}
    return DisturbanceSettings(**doc)
