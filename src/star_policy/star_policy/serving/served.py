"""What the server does with one observation, without the network: check it, run the one shared
model, answer openpi-style.

:class:`ServedPolicy` wraps a :class:`VTLAPolicy`; :meth:`answer` takes a received observation
dict and returns ``{"actions": (H, 64) float32, "state": (64,) float32, "policy_timing":
{"infer_ms": ...}}`` (openpi's Policy.infer keys; the transport adds ``server_timing``). A
lock makes the model run one observation at a time whichever client sent it.
"""
from __future__ import annotations

import threading
import time
from collections.abc import Mapping

import numpy as np

from ..model.policy import VTLAPolicy
from .protocol import PROTOCOL, observation_from_wire


class ServedPolicy:
    """One model, many clients: checked observations in, chunks out, one at a time."""

    def __init__(self, policy: VTLAPolicy, name: str = ""):
        self.policy = policy
        cfg = policy.model.cfg
        self.cameras = tuple(cfg.vision.cameras)
        self.tactile_size = cfg.tactile.image_size if cfg.recipe.use_tactile else None
        self.metadata = {
            "protocol": PROTOCOL, "server": "star-serve", "model": name or cfg.name,
            "action_horizon": int(cfg.action_horizon), "action_dim": 64, "state_dim": 64,
            "cameras": list(self.cameras), "image_size": int(cfg.vision.image_size),
            "use_tactile": bool(cfg.recipe.use_tactile),
            "tactile_image_size": int(cfg.tactile.image_size),
            "num_parameters": int(policy.model.num_parameters()),
            "device": str(policy.model.device),
        }
        self.answered = 0
        self._lock = threading.Lock()

    def answer(self, obs: Mapping) -> dict:
        """The answer dict; :class:`MalformedObservation` / ValueError for an unusable one."""
        raw, options = observation_from_wire(obs, self.cameras, self.tactile_size,
                                             self.metadata["action_horizon"])
        with self._lock:
            start = time.monotonic()
            actions = self.policy.infer(raw.images, raw.tactile_images, raw.state,
                                        raw.instruction, seed=options["seed"],
                                        num_steps=options["num_steps"], rtc=options["rtc"])
            infer_ms = (time.monotonic() - start) * 1e3
            self.answered += 1
        return {"actions": np.asarray(actions, dtype=np.float32), "state": raw.state.copy(),
                "policy_timing": {"infer_ms": infer_ms}}
