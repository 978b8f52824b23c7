"""Lockstep evaluation messages <-> diagnostic_msgs/DiagnosticArray.

In lockstep the sim waits for the policy: physics advances only as far as the policy node
permits, so an evaluation gives the same result on any computer. Two latched topics carry it:

* ``lockstep/hold`` (sim -> policy): the sim stands still at ``time_ns`` of the episode that
  began at ``epoch_ns`` (in the sim process ``session``, a random id: a restarted sim starts
  again at time 0, and its episodes must not take an earlier process's latched permit), and
  every sample it published so far is listed by contract key with
  its stamp (``stamps``), so the policy can wait for exactly those samples.
* ``lockstep/permit`` (policy -> sim): for episode ``epoch_ns`` of ``session``, the sim may
  take the physics
  steps that start before ``until_ns``, once it has received the commands listed in
  ``commands`` (contract key -> stamp of the newest one the policy published).

Standard, stamped messages with typed key/value pairs (like the episode status), so rosbag2
and Foxglove read them and no custom interface package is needed. One DiagnosticStatus per
message, named ``lockstep_hold`` or ``lockstep_permit``; integers are decimal strings (exact).
"""
from __future__ import annotations

from dataclasses import dataclass, field

from diagnostic_msgs.msg import DiagnosticArray, DiagnosticStatus, KeyValue

from .errors import FieldError
from .stamps import ns_to_stamp

HOLD_NAME, PERMIT_NAME = "lockstep_hold", "lockstep_permit"
_STAMP, _COMMAND = "stamp/", "command/"


@dataclass(frozen=True)
class SimHold:
    """The sim stands at ``time_ns``; ``stamps`` (contract key -> ns) are the newest samples
    it published in this episode (a key without one in this episode is absent)."""

    session: int                  # the sim process's random id
    epoch_ns: int
    time_ns: int
    stamps: dict[str, int] = field(default_factory=dict)

    @property
    def episode(self) -> tuple[int, int]:
        """Which episode this is, across sim restarts: (session, epoch_ns)."""
        return self.session, self.epoch_ns


@dataclass(frozen=True)
class Permit:
    """The sim may step while a step starts before ``until_ns`` and every command of
    ``commands`` (contract key -> stamp) has arrived; only for the episode ``epoch_ns`` of the
    sim process ``session``."""

    session: int
    epoch_ns: int
    until_ns: int
    commands: dict[str, int] = field(default_factory=dict)


def _encode(name: str, stamp_ns: int, values: dict[str, int]) -> DiagnosticArray:
    entry = DiagnosticStatus(level=DiagnosticStatus.OK, name=name, message="lockstep",
                             values=[KeyValue(key=k, value=str(int(v))) for k, v in values.items()])
    msg = DiagnosticArray(status=[entry])
    msg.header.stamp = ns_to_stamp(stamp_ns)
    return msg


def _decode(msg: DiagnosticArray, name: str, required: tuple[str, ...]) -> dict[str, int]:
    entries = [s for s in msg.status if s.name == name]
    if len(entries) != 1:
        raise FieldError(f"a {name} message needs exactly one DiagnosticStatus named {name!r}, "
                         f"got {len(entries)}")
    try:
        values = {kv.key: int(kv.value) for kv in entries[0].values}
    except ValueError as exc:
        raise FieldError(f"{name} values must be integers: {exc}") from None
    missing = [k for k in required if k not in values]
    if missing:
        raise FieldError(f"{name} lacks keys {missing}")
    return values


def _prefixed(values: dict[str, int], prefix: str) -> dict[str, int]:
    return {k[len(prefix):]: v for k, v in values.items() if k.startswith(prefix)}


def encode_hold(hold: SimHold) -> DiagnosticArray:
    """A DiagnosticArray stamped ``hold.time_ns``."""
    return _encode(HOLD_NAME, hold.time_ns, {
        "session": hold.session, "epoch_ns": hold.epoch_ns, "time_ns": hold.time_ns,
        **{_STAMP + k: v for k, v in hold.stamps.items()}})


def decode_hold(msg: DiagnosticArray) -> SimHold:
    """The SimHold of a message made by :func:`encode_hold`; anything else raises."""
    values = _decode(msg, HOLD_NAME, ("session", "epoch_ns", "time_ns"))
    return SimHold(values["session"], values["epoch_ns"], values["time_ns"],
                   _prefixed(values, _STAMP))


def encode_permit(permit: Permit) -> DiagnosticArray:
    """A DiagnosticArray stamped ``permit.until_ns``."""
    return _encode(PERMIT_NAME, permit.until_ns, {
        "session": permit.session, "epoch_ns": permit.epoch_ns, "until_ns": permit.until_ns,
        **{_COMMAND + k: v for k, v in permit.commands.items()}})


def decode_permit(msg: DiagnosticArray) -> Permit:
    """The Permit of a message made by :func:`encode_permit`; anything else raises."""
    values = _decode(msg, PERMIT_NAME, ("session", "epoch_ns", "until_ns"))
    return Permit(values["session"], values["epoch_ns"], values["until_ns"],
                  _prefixed(values, _COMMAND))
