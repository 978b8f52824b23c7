"""Paddle logic: sensor_msgs/Joy buttons -> teleoperation state and episode actions.

Buttons act on their press (rising edge); the first message only records the buttons' state,
so a button held while the node starts does nothing. ``engage`` toggles teleoperation (a
program sets it explicitly instead: :meth:`Paddle.set_engaged`, the glove node's ``engaged``),
``clutch`` held suspends the arms (reposition the trackers, then release), and the episode
buttons ask the recorder to start, stop or discard an episode.
"""
from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass, field

from star_msgs_py.errors import ShapeError

ACTIONS: tuple[str, ...] = ("engage", "clutch", "start_episode", "stop_episode", "discard_episode")
EPISODE_ACTIONS: tuple[str, ...] = ("start_episode", "stop_episode", "discard_episode")


@dataclass(frozen=True)
class PaddleConfig:
    """``config/teleop.yaml`` section ``paddle``: Joy button index of every action."""

    buttons: dict[str, int] = field(default_factory=lambda: {a: i for i, a in enumerate(ACTIONS)})

    def __post_init__(self) -> None:
        unknown = set(self.buttons) - set(ACTIONS)
        missing = set(ACTIONS) - set(self.buttons)
        if unknown or missing:
            raise ValueError(f"paddle buttons: unknown {sorted(unknown)}, missing {sorted(missing)}; "
                             f"actions are {ACTIONS}")
        if any(int(i) < 0 for i in self.buttons.values()):
            raise ValueError(f"paddle button indices must be >= 0, got {self.buttons}")
        if len(set(self.buttons.values())) != len(self.buttons):
            raise ValueError(f"two paddle actions share a button: {self.buttons}")


class Paddle:
    """Teleoperation state driven by the paddle's buttons."""

    def __init__(self, config: PaddleConfig = PaddleConfig()):
        self.config = config
        self.engaged = False
        self.clutched = False
        self._previous: dict[str, bool] | None = None

    @property
    def arms_active(self) -> bool:
        """The arms follow the trackers: engaged and the clutch not held."""
        return self.engaged and not self.clutched

    def set_engaged(self, engaged: bool) -> str | None:
        """Engage or disengage explicitly (not a toggle): the event (``"engage"`` or
        ``"disengage"``), or None when the state already was ``engaged``."""
        if bool(engaged) == self.engaged:
            return None
        self.engaged = bool(engaged)
        return "engage" if self.engaged else "disengage"

    def update(self, buttons: Sequence[int]) -> list[str]:
        """Feed one Joy ``buttons`` array; returns the actions pressed now, in ACTIONS order.

        ``engage`` is reported as ``"engage"`` or ``"disengage"``; clutch press and release
        as ``"clutch"`` and ``"unclutch"``. A too-short array raises and changes nothing.
        """
        needed = max(self.config.buttons.values()) + 1
        if len(buttons) < needed:
            raise ShapeError(f"Joy message has {len(buttons)} buttons; the paddle button map "
                             f"needs {needed} ({self.config.buttons})")
        pressed = {a: bool(buttons[i]) for a, i in self.config.buttons.items()}
        previous, self._previous = self._previous, pressed
        if previous is None:
            return []
        events = []
        for action in ACTIONS:
            if pressed[action] and not previous[action]:
                if action == "engage":
                    self.engaged = not self.engaged
                    events.append("engage" if self.engaged else "disengage")
                elif action == "clutch":
                    self.clutched = True
                    events.append("clutch")
                else:
                    events.append(action)
            elif action == "clutch" and previous[action] and not pressed[action]:
                self.clutched = False
                events.append("unclutch")
        return events
