"""Taichi starts once per test session, on the CPU with two threads (the CI machine)."""
import pytest


@pytest.fixture(scope="session", autouse=True)
def taichi_cpu():
    from tdem.runtime import init_taichi

    return init_taichi(arch="cpu", threads=2)
