"""The allocator settings of the entry points (glibc mallopt)."""

from __future__ import annotations

import sys

import numpy as np
import pytest

from corrkit.allocator import tune_allocator


@pytest.mark.skipif(not sys.platform.startswith("linux"), reason="glibc only")
def test_tuning_applies_once_and_numpy_still_allocates_and_frees():
    assert tune_allocator() is True
    assert tune_allocator() is True  # idempotent
    for size in (1 << 10, 1 << 20, 8 << 20, 100 << 20):  # below and above the mmap threshold
        a = np.ones(size // 8)
        assert a.sum() == size // 8
        del a
