"""tdem imports Taichi in one place (tdem/backend/taichi_api.py); TDEM_TAICHI picks a fork with the same
API, and a name it does not know is refused in one line naming the ones there are."""
import os
import subprocess
import sys


def _import_with(flavour: str) -> subprocess.CompletedProcess:
    env = {**os.environ, "TDEM_TAICHI": flavour}
    return subprocess.run([sys.executable, "-c", "import tdem.backend.taichi_api as api; print(api.FLAVOUR, api.ti.__name__)"],
                          env=env, capture_output=True, text=True)


def test_an_unknown_taichi_flavour_is_refused_naming_the_known_ones():
    done = _import_with("taichi-nightly")
    assert done.returncode != 0
    assert ("ImportError: TDEM_TAICHI='taichi-nightly': not a Taichi tdem runs on "
            "(one of taichi, quadrants, taichi-forge)") in done.stderr.splitlines()[-1]


def test_an_empty_flavour_is_upstream_taichi():
    done = _import_with("")
    assert done.returncode == 0, done.stderr
    assert done.stdout.split()[-2:] == ["taichi", "taichi"]


def test_no_module_of_tdem_imports_taichi_but_the_one_import_module():
    from pathlib import Path

    root = Path(__file__).resolve().parents[1]
    offenders = [str(path.relative_to(root)) for folder in ("tdem", "render", "geometry", "bench", "tests")
                 for path in (root / folder).rglob("*.py") if path.name != "taichi_api.py"
                 for line in path.read_text(encoding="utf-8").splitlines()
                 if line.strip().startswith(("import taichi", "from taichi"))]
    assert offenders == []
