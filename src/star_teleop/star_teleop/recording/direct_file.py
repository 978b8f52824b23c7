"""A write-only file stream that bypasses the page cache (``O_DIRECT``), for the episode file.

At the contract's full load the recorder writes ~150 MB/s. Through the page cache every byte is
copied by the kernel into freshly allocated cache pages: on the 2-core machine that copy cost
2.2-2.7 CPU ms per MB (``perf``: half of the recorder's CPU in ``copy_folio_from_iter_atomic``),
while ``O_DIRECT`` writes of the same data took 0.05 ms per MB and ran at 1.2 GB/s. So the
stream collects what it is given in a page-aligned buffer and writes whole 4 KiB blocks with
``pwrite`` on an ``O_DIRECT`` descriptor. :meth:`flush` makes everything written so far part
of the file: it also writes the last, partial block (padded) and truncates the file to its
exact length, so a ``kill -9`` after a flush loses nothing before it, and the bytes are exactly
those a buffered file would hold. Where ``O_DIRECT`` is refused (tmpfs, some network file
systems) :func:`open_episode_file` returns an ordinary buffered file.
"""
from __future__ import annotations

import errno
import mmap
import os
from pathlib import Path

BLOCK = 4096
BUFFER = 8 << 20                  # bytes collected before whole blocks are written


class DirectFile:
    """``write`` / ``tell`` / ``flush`` / ``fileno`` / ``close`` of a new file, via O_DIRECT."""

    def __init__(self, fd: int) -> None:
        self._fd = fd
        self._buffer = mmap.mmap(-1, BUFFER)      # page-aligned, as O_DIRECT requires
        self._view = memoryview(self._buffer)
        self._fill = 0                            # bytes in the buffer, from self._start on
        self._start = 0                           # file offset of the buffer (block-aligned)
        self._dirty = False                       # written to since the last flush
        self.closed = False

    def tell(self) -> int:
        return self._start + self._fill

    def writable(self) -> bool:
        return True

    def fileno(self) -> int:
        return self._fd

    def write(self, data) -> int:
        source = memoryview(data).cast("B")
        done = 0
        while done < len(source):
            n = min(len(source) - done, BUFFER - self._fill)
            self._view[self._fill:self._fill + n] = source[done:done + n]
            self._fill += n
            done += n
            self._dirty = True
            if self._fill == BUFFER:
                self._write_blocks()
        return len(source)

    def _write_blocks(self) -> None:
        """Write the buffer's whole blocks; keep the partial last one at the buffer's start."""
        whole = self._fill - self._fill % BLOCK
        if whole:
            _pwrite_all(self._fd, self._view[:whole], self._start)
            rest = self._fill - whole
            self._buffer.move(0, whole, rest)
            self._start += whole
            self._fill = rest

    def flush(self) -> None:
        """Everything written so far into the file (its exact length), without waiting for
        the disk to make it durable (``os.fsync(fileno())`` does that); nothing to do when
        nothing was written since the last flush (the file is not touched after an fsync)."""
        if not self._dirty:
            return
        self._write_blocks()
        if self._fill:
            padded = self._fill + (-self._fill) % BLOCK
            self._view[self._fill:padded] = bytes(padded - self._fill)
            _pwrite_all(self._fd, self._view[:padded], self._start)
        os.ftruncate(self._fd, self._start + self._fill)
        self._dirty = False

    def close(self) -> None:
        if self.closed:
            return
        try:
            self.flush()
        finally:
            self._release()

    def abandon(self) -> None:
        """Close without writing what is still buffered (after a write error)."""
        if not self.closed:
            self._release()

    def _release(self) -> None:
        self.closed = True
        os.close(self._fd)
        try:
            self._view.release()
            self._buffer.close()
        except BufferError:
            pass        # a slice is still referenced (e.g. by a write error's traceback): GC


def _pwrite_all(fd: int, view: memoryview, offset: int) -> None:
    try:
        n = os.pwrite(fd, view, offset)
    except OSError as exc:
        if exc.errno != errno.EINVAL:
            raise
        n = 0        # the kernel cut the length to a limit (RLIMIT_FSIZE): unaligned, refused
    if n < len(view):
        # A short or refused write (a file size limit, a full disk) leaves an unaligned rest
        # that O_DIRECT cannot take: write it through a plain descriptor of the same file,
        # which completes it or raises the real error (EFBIG, ENOSPC).
        plain = os.open(f"/proc/self/fd/{fd}", os.O_WRONLY)
        try:
            view, offset = view[n:], offset + n
            while len(view):
                n = os.pwrite(plain, view, offset)
                view, offset = view[n:], offset + n
        finally:
            os.close(plain)


def open_episode_file(path: Path, direct: bool = True):
    """A new file (never an existing one) for writing: a :class:`DirectFile` when ``direct`` and
    the file system takes ``O_DIRECT``, else a buffered binary file."""
    if direct and hasattr(os, "O_DIRECT"):
        try:
            fd = os.open(path, os.O_WRONLY | os.O_CREAT | os.O_EXCL | os.O_DIRECT, 0o644)
        except OSError as exc:
            if exc.errno != errno.EINVAL:     # EINVAL: this file system refuses O_DIRECT
                raise
            path.unlink(missing_ok=True)      # O_EXCL: if it exists now, that open made it
        else:
            return DirectFile(fd)
    return open(path, "xb")
