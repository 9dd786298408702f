"""Taichi starts once per test session, on the CPU with two threads (the CI machine), or on the
GPU when ``TDEM_TEST_ARCH=gpu`` (``bench/gpu_check.py``), and restarts between test modules
once the session has used many of Taichi's field trees (each Simulation adds some; Taichi
frees none while it runs)."""
import os

import pytest

# Restart Taichi before a module when more trees than this are in use (of 512).
RESTART_ABOVE_FIELD_TREES = 250


@pytest.fixture(scope="session", autouse=True)
def taichi_cpu():
    from tdem.runtime import init_taichi

    arch = os.environ.get("TDEM_TEST_ARCH", "cpu")
    return init_taichi(arch=arch, threads=2 if arch == "cpu" else None)


@pytest.fixture(scope="module", autouse=True)
def room_for_fields(taichi_cpu):
    from tdem.runtime import field_trees_in_use, restart_taichi

    if field_trees_in_use() > RESTART_ABOVE_FIELD_TREES:
        restart_taichi()
