"""Taichi starts once per test session, on the CPU with two threads (the CI machine), and
restarts between test modules once the session has used many of Taichi's field trees (each
Simulation adds some; Taichi frees none while it runs)."""
import pytest

# Restart Taichi before a module when more trees than this are in use (of 512).
RESTART_ABOVE_FIELD_TREES = 250


@pytest.fixture(scope="session", autouse=True)
def taichi_cpu():
    from tdem.runtime import init_taichi

    return init_taichi(arch="cpu", threads=2)


@pytest.fixture(scope="module", autouse=True)
def room_for_fields(taichi_cpu):
    from tdem.runtime import field_trees_in_use, restart_taichi

    if field_trees_in_use() > RESTART_ABOVE_FIELD_TREES:
        restart_taichi()
