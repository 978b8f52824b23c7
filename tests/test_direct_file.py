"""The episode file's O_DIRECT stream (recording/direct_file.py): the same bytes as a buffered
file for any sequence of writes and flushes, the exact length after every flush (what a kill -9
leaves), the real error at a file size limit (the kernel refuses the cut O_DIRECT write with
EINVAL), and a buffered file on request."""
import os
import resource
import signal

import numpy as np
import pytest

from star_teleop.recording.direct_file import BLOCK, BUFFER, DirectFile, open_episode_file


def test_same_bytes_as_a_buffered_file_and_exact_length_after_each_flush(tmp_path):
    direct = open_episode_file(tmp_path / "direct.bin")
    if not isinstance(direct, DirectFile):
        pytest.skip(f"{tmp_path} refuses O_DIRECT")
    rng = np.random.default_rng(0)
    expected = bytearray()
    sizes = [1, 7, BLOCK - 1, BLOCK, BLOCK + 1, 3 << 20, BUFFER, BUFFER + 5, 100, 0, 12345]
    for k, size in enumerate(sizes * 2):
        data = rng.integers(0, 256, size, dtype=np.uint8).tobytes()
        assert direct.write(data) == size and direct.tell() == len(expected) + size
        expected += data
        if k % 3 == 2:
            direct.flush()
            assert (tmp_path / "direct.bin").read_bytes() == bytes(expected)   # as after a kill
    direct.close()
    assert (tmp_path / "direct.bin").read_bytes() == bytes(expected)
    with pytest.raises(FileExistsError):
        open_episode_file(tmp_path / "direct.bin")                        # never overwrites


def test_a_file_size_limit_raises_the_real_error(tmp_path):
    direct = open_episode_file(tmp_path / "limited.bin")
    if not isinstance(direct, DirectFile):
        pytest.skip(f"{tmp_path} refuses O_DIRECT")
    soft, hard = resource.getrlimit(resource.RLIMIT_FSIZE)
    previous = signal.signal(signal.SIGXFSZ, signal.SIG_IGN)
    resource.setrlimit(resource.RLIMIT_FSIZE, (1_000_000, hard))
    try:
        with pytest.raises(OSError) as error:
            for _ in range(20):
                direct.write(os.urandom(300_000))
                direct.flush()
    finally:
        resource.setrlimit(resource.RLIMIT_FSIZE, (soft, hard))
        signal.signal(signal.SIGXFSZ, previous)
    assert error.value.strerror == "File too large"
    direct.abandon()
    assert (tmp_path / "limited.bin").stat().st_size <= 1_000_000


def test_direct_false_gives_a_buffered_file(tmp_path):
    f = open_episode_file(tmp_path / "plain.bin", direct=False)
    assert not isinstance(f, DirectFile)
    f.write(b"abc")
    f.close()
    assert (tmp_path / "plain.bin").read_bytes() == b"abc"
