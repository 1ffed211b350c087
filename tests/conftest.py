"""Shared test setup: headless pygame and a deterministic hypothesis profile."""

import os

os.environ.setdefault("SDL_VIDEODRIVER", "dummy")
os.environ.setdefault("SDL_AUDIODRIVER", "dummy")

import pytest
from hypothesis import settings

settings.register_profile("ci", max_examples=200, deadline=None, derandomize=True)
# Mutation testing runs the kernels as Python (NUMBA_DISABLE_JIT=1), ~100x slower: fewer examples each.
settings.register_profile("interpreted", max_examples=25, deadline=None, derandomize=True)
settings.load_profile("interpreted" if os.environ.get("NUMBA_DISABLE_JIT") == "1" else "ci")


@pytest.fixture
def one_torch_thread():
    """Training results depend on torch's thread count; pin it for the test, then restore it (skipped,
    naming the extra, where torch is not installed)."""
    from extras import needs

    needs("train")
    import torch

    threads = torch.get_num_threads()
    torch.set_num_threads(1)
    yield
    torch.set_num_threads(threads)
