"""hairgen/heap.py: the memory freed in this process's malloc heaps handed back to the system."""

import ctypes
import sys

import pytest

from hairgen import heap


def resident_mib() -> float:
    with open("/proc/self/status") as f:
        for line in f:
            if line.startswith("VmRSS:"):
                return int(line.split()[1]) / 1024
    raise AssertionError("no VmRSS in /proc/self/status")


def test_trim_hands_back_the_pages_freed_under_a_live_allocation():
    """glibc keeps what is freed below a live allocation in its heap: 96 MB of small blocks
    freed under one still held stay resident until `trim` returns them (elsewhere, where the C
    library has no malloc_trim, it does nothing and says so)."""
    if not (sys.platform.startswith("linux") and hasattr(ctypes.CDLL(None), "malloc_trim")):
        assert heap.trim() is False
        pytest.skip("no glibc malloc_trim here")
    blocks = [bytearray(64 * 1024) for _ in range(1536)]  # below glibc's mmap threshold
    held = bytearray(64 * 1024)  # above them in the heap: free() cannot shrink it past this
    before = resident_mib()
    del blocks
    freed = resident_mib()
    assert heap.trim() is True
    after = resident_mib()
    assert freed > before - 48  # free() kept most of them
    assert after < freed - 48
    del held
