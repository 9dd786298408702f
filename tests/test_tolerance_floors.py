"""Every float comparison in the suite states what it means: no hidden absolute floor.

``np.allclose`` and ``np.isclose`` add ``atol=1e-8`` to any relative tolerance, and
``pytest.approx(x, rel=r)`` keeps ``abs=1e-12``: on a quantity of ~1e-6 (an overlap in metres, a
cell volume in m³) the floor decides, not the tolerance the line reads. So each call must name
both: ``rtol=`` and ``atol=`` for NumPy's comparisons (``atol=0`` for a purely relative one, or an
absolute tolerance in the quantity's unit), and ``abs=`` for ``pytest.approx`` (alone: an absolute
tolerance; with ``rel=``: ``abs=0`` for a purely relative one)."""
import ast
from pathlib import Path

import pytest

TESTS = Path(__file__).resolve().parent
# the keywords each comparison must be given, by the name it is called by
REQUIRED_KEYWORDS = {"allclose": {"rtol", "atol"}, "isclose": {"rtol", "atol"},
                     "assert_allclose": {"rtol", "atol"}, "approx": {"abs"}}


def implicit_floors(source: str, filename: str = "<test>") -> list[str]:
    """``file:line name`` of each comparison call in ``source`` that leaves a tolerance to its default."""
    found = []
    for node in ast.walk(ast.parse(source, filename)):
        if not isinstance(node, ast.Call):
            continue
        name = node.func.attr if isinstance(node.func, ast.Attribute) else getattr(node.func, "id", None)
        if name not in REQUIRED_KEYWORDS:
            continue
        given = {keyword.arg for keyword in node.keywords}
        if None in given:  # **kwargs: cannot be read statically, so it is refused too
            given.discard(None)
        missing = REQUIRED_KEYWORDS[name] - given
        if missing:
            found.append(f"{filename}:{node.lineno} {name} without {', '.join(sorted(missing))}=")
    return found


def test_no_comparison_in_the_suite_leaves_its_floor_implicit():
    found = [line for path in sorted(TESTS.glob("*.py"))
             for line in implicit_floors(path.read_text(), path.name)]
    assert not found, "comparisons with an implicit tolerance:\n" + "\n".join(found)


@pytest.mark.parametrize("call", ["np.allclose(a, b)", "np.allclose(a, b, rtol=1e-9)", "np.isclose(a, b, atol=0)",
                                  "np.testing.assert_allclose(a, b, rtol=1e-9)", "x == pytest.approx(y)",
                                  "x == pytest.approx(y, rel=1e-9)", "x == approx(y, rel=1e-9)"])
def test_the_check_finds_a_comparison_that_leaves_a_floor_implicit(call):
    assert implicit_floors(call)


@pytest.mark.parametrize("call", ["np.allclose(a, b, rtol=1e-9, atol=0)", "np.isclose(a, b, rtol=0, atol=1e-15)",
                                  "x == pytest.approx(y, rel=1e-9, abs=0)", "x == pytest.approx(y, abs=1e-12)"])
def test_the_check_takes_a_comparison_that_states_both(call):
    assert not implicit_floors(call)
