"""Fast DDS shared-memory segments in ``/dev/shm``: how much memory they hold, and how much of
it belongs to processes that are gone.

Every Fast DDS participant on the shared-memory transport keeps a segment file
``fastrtps_<16 characters>`` beside a lock file ``<segment>_el`` that its process holds
(``flock``, exclusive) while it lives. A process killed hard (``kill -9``, the OOM killer)
never removes them, and ``/dev/shm`` is memory: such zombie segments pile up until the machine
runs out (18 GB of 24 on ours after two days of killed runs). A segment whose lock can be taken
is a zombie; ``fastdds shm clean`` removes them. This module only looks: it takes a free lock
for an instant and lets it go at once, as the cleaner does before deleting.
"""
from __future__ import annotations

import fcntl
import os
import re
from dataclasses import dataclass
from pathlib import Path

SHM_DIR = Path("/dev/shm")
_SEGMENT_LOCK = re.compile(r"^fastrtps_[0-9a-z]{16}_el$")


@dataclass(frozen=True)
class ShmUsage:
    """Bytes of the shared-memory file system in use and its size; Fast DDS segments, all and zombie."""

    used_bytes: int
    size_bytes: int
    segments: int
    segment_bytes: int
    zombie_segments: int
    zombie_bytes: int

    def line(self) -> str:
        """One line for ``star-ops health``."""
        gb = 1e9
        text = (f"shared memory: {self.used_bytes / gb:.2f} of {self.size_bytes / gb:.2f} GB used; "
                f"{self.segments} Fast DDS segments ({self.segment_bytes / gb:.2f} GB)")
        if self.zombie_segments:
            text += (f", {self.zombie_segments} of them left by dead processes "
                     f"({self.zombie_bytes / gb:.2f} GB): free them with `fastdds shm clean`")
        return text


def _held(lock: Path) -> bool:
    """Whether a live process holds this lock file (it cannot be taken without waiting)."""
    try:
        fd = os.open(lock, os.O_RDONLY)
    except FileNotFoundError:        # removed by its owner just now: not a zombie either
        return True
    try:
        fcntl.flock(fd, fcntl.LOCK_EX | fcntl.LOCK_NB)
    except BlockingIOError:
        return True
    else:
        fcntl.flock(fd, fcntl.LOCK_UN)
        return False
    finally:
        os.close(fd)


def _allocated(path: Path) -> int:
    """Bytes the file holds in memory (segments are sparse: only the touched pages count)."""
    try:
        return path.stat().st_blocks * 512
    except FileNotFoundError:
        return 0


def shm_usage(root: Path = SHM_DIR) -> ShmUsage:
    """Measure ``root`` (``/dev/shm``) and its Fast DDS segments; ``root`` missing: all zero."""
    try:
        fs = os.statvfs(root)
        names = os.listdir(root)
    except FileNotFoundError:
        return ShmUsage(0, 0, 0, 0, 0, 0)
    segments = zombies = segment_bytes = zombie_bytes = 0
    for name in names:
        if not _SEGMENT_LOCK.match(name):
            continue
        size = _allocated(root / name[:-3])
        segments += 1
        segment_bytes += size
        if not _held(root / name):
            zombies += 1
            zombie_bytes += size
    return ShmUsage((fs.f_blocks - fs.f_bfree) * fs.f_frsize, fs.f_blocks * fs.f_frsize,
                    segments, segment_bytes, zombies, zombie_bytes)
