"""Process settings for training and benchmarks on small CPUs."""

from __future__ import annotations

import ctypes
import os

import torch

_M_TRIM_THRESHOLD, _M_TOP_PAD, _M_MMAP_THRESHOLD = -1, -2, -3


def single_thread_cpu() -> None:
    """One intra-op thread per process (seeds run in parallel processes), and a glibc malloc that keeps
    freed activation buffers instead of returning them to the OS: on a VM every fresh page of a 256x256
    activation is a page fault (docs/training_speed.md says what it costs)."""
    torch.set_num_threads(1)
    os.environ.setdefault("OMP_NUM_THREADS", "1")
    os.environ.setdefault("OPENBLAS_NUM_THREADS", "1")  # the BLAS of numba's products (read when it loads)
    try:
        libc = ctypes.CDLL("libc.so.6")
        libc.mallopt(_M_MMAP_THRESHOLD, 32 << 20)
        libc.mallopt(_M_TRIM_THRESHOLD, 1 << 30)
        libc.mallopt(_M_TOP_PAD, 64 << 20)
    except (OSError, AttributeError):  # not glibc: keep the defaults
        pass
