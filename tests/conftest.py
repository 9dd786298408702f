"""Taichi starts once per test session, on the CPU with every core (two on the CI machine), or on
the GPU when ``TDEM_TEST_ARCH=gpu`` (``bench/gpu_check.py``). The engine's kernels compile once
per choice of physics and serve every scene of the session.

The suite runs one pytest worker per core, so each worker's scenes step on one thread: the
default's trial of both ways (tdem.run.stepping_path) would time the other worker, not the code, and
compile the parallel kernel in every worker. Tests of the parallel kernel force it
(``Simulation(case, stepping="all threads")``); tests/test_stepping_path.py tests the choice."""
import os

import pytest


@pytest.fixture(scope="session", autouse=True)
def one_thread_beside_the_other_workers():
    import sys

    import tdem.run.stepping_path as stepping_path

    with pytest.MonkeyPatch.context() as patch:
        patch.setattr(stepping_path, "MIN_PARTICLES_FOR_THREADS", sys.maxsize)
        yield


@pytest.fixture(scope="session", autouse=True)
def taichi_cpu():
    from tdem.backend.runtime import init_taichi

    arch = os.environ.get("TDEM_TEST_ARCH", "cpu")
    return init_taichi(arch=arch)



def pytest_addoption(parser):
    parser.addoption("--tolerance-report", metavar="DIR", default=None,
                     help="record each float comparison's measured error beside its tolerance "
                          "(tests/tolerance_audit.py; merge with `python tests/tolerance_audit.py DIR`)")


def pytest_configure(config):
    folder = config.getoption("--tolerance-report")
    if folder:
        import tolerance_audit

        config._tolerance_audit = (tolerance_audit.Recorder(), pytest.MonkeyPatch(), folder)
        tolerance_audit.install(*config._tolerance_audit[:2])


def pytest_unconfigure(config):
    audit = getattr(config, "_tolerance_audit", None)
    if audit:
        from pathlib import Path

        recorder, patch, folder = audit
        patch.undo()
        recorder.write(Path(folder))
