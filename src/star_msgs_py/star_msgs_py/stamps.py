"""builtin_interfaces/Time <-> integer nanoseconds."""
from __future__ import annotations

from builtin_interfaces.msg import Time

from .errors import ContractError


def stamp_to_ns(stamp: Time) -> int:
    """Nanoseconds since the epoch (or since sim start) of a header stamp."""
    return int(stamp.sec) * 1_000_000_000 + int(stamp.nanosec)


def ns_to_stamp(ns: int) -> Time:
    """A header stamp for ``ns`` nanoseconds; negative times raise."""
    ns = int(ns)
    if ns < 0:
        raise ContractError(f"stamp must be non-negative, got {ns} ns")
    return Time(sec=ns // 1_000_000_000, nanosec=ns % 1_000_000_000)
