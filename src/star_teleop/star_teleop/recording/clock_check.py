"""Are the recorded streams stamped on the recorder's own clock? Checked when an episode starts.

Next to ``star-sim`` the sim stamps its streams in sim time (seconds since its start) while a
node left on wall time stamps in seconds since 1970; an episode that mixes them records fine
and fails only at export (a stream "1.8e12 ms old"). So at ``start_episode`` the recorder
compares the header stamp of each live stream's newest message with its own clock: a stream
more than ``max_offset_s`` away is on another clock, and the start is refused with the fix,
one line. Which clock a stamp is on is told apart by its size: wall time counts from 1970
(any stamp after 2001 is one), sim time from the sim's start.

The stamp is read from the serialized message without deserializing it: every stamped
contract type begins with ``std_msgs/Header``, whose ``stamp`` (int32 sec, uint32 nanosec) is
the first thing after CDR's 4-byte encapsulation header.
"""
from __future__ import annotations

import struct
from collections.abc import Mapping

WALL_EPOCH_NS = 10**18                   # 2001-09-09 in wall time; 31 years of sim time
SIM_TIME_FIX = "use_sim_time:=true"


def header_stamp_ns(data: bytes) -> int | None:
    """The header stamp of a CDR-serialized message that starts with ``std_msgs/Header``, in ns;
    None for a zero stamp (never set) or a message too short to hold one."""
    if len(data) < 12:
        return None
    order = "<" if data[1] & 1 else ">"          # encapsulation: CDR_LE (0x0001) or CDR_BE
    sec, nanosec = struct.unpack_from(order + "iI", data, 4)
    stamp = sec * 10**9 + nanosec
    return stamp or None


def clock_name(uses_sim_time: bool) -> str:
    return "sim time" if uses_sim_time else "wall time"


def stamp_clock(stamp_ns: int) -> str:
    """Which clock a stamp is on: ``"wall time"`` or ``"sim time"``."""
    return "wall time" if stamp_ns >= WALL_EPOCH_NS else "sim time"


def clock_mismatch(now_ns: int, uses_sim_time: bool, stamps: Mapping[str, int],
                   max_offset_s: float) -> str | None:
    """One line saying which streams (topic -> newest header stamp) are stamped on another
    clock than the recorder's (``now_ns``, sim time if ``uses_sim_time``) and how to fix it;
    None when every stream is within ``max_offset_s`` of it."""
    limit = int(max_offset_s * 1e9)
    off = {name: stamp for name, stamp in stamps.items() if abs(now_ns - stamp) > limit}
    if not off:
        return None
    mine = clock_name(uses_sim_time)
    theirs = sorted({stamp_clock(stamp) for stamp in off.values()})
    worst = max(abs(now_ns - stamp) for stamp in off.values()) / 1e9
    shown = ", ".join(sorted(off)[:4]) + (f" and {len(off) - 4} more" if len(off) > 4 else "")
    if uses_sim_time:
        fix = (f"run the nodes that publish them with {SIM_TIME_FIX} too (or STAR_USE_SIM_TIME=1"
               f" for every star-* node), or this recorder with use_sim_time:=false")
    else:
        fix = (f"next to star-sim run this recorder and the glove/replay nodes with "
               f"{SIM_TIME_FIX} (or STAR_USE_SIM_TIME=1 for every star-* node)")
    return (f"{shown} stamped on {'/'.join(theirs)}, up to {worst:.3g} s from this recorder's "
            f"{mine}: {fix}")
