"""Taichi starts once per test session, on the CPU with every core (two on the CI machine; the
scenes choose their way of stepping by measurement, as a user's do), or on the
GPU when ``TDEM_TEST_ARCH=gpu`` (``bench/gpu_check.py``). The engine's kernels compile once per
choice of physics and serve every scene of the session."""
import os

import pytest


@pytest.fixture(scope="session", autouse=True)
def taichi_cpu():
    from tdem.runtime import init_taichi

    arch = os.environ.get("TDEM_TEST_ARCH", "cpu")
    return init_taichi(arch=arch)

