"""What each float comparison of the suite measured, beside the tolerance it states.

``pytest --tolerance-report DIR`` records, at every call of ``np.allclose``, ``np.isclose``,
``np.testing.assert_allclose`` and every ``== pytest.approx(...)`` made from a test file, the
largest absolute error ``|actual − expected|`` and the largest relative error
``|actual − expected| / |expected|`` over the compared values, with the tolerances the call stated.
Each pytest process (every xdist worker) writes ``DIR/<pid>.json``; ``python
tests/tolerance_audit.py DIR`` merges them into one table, loosest first: the tolerance over the
error measured, per call site (file:line). It is how the suite's tolerances were set within ~10×
of what their scenes measure (docs/verification.md says so per test)."""
import collections
import inspect
import json
import math
import os
import sys
from pathlib import Path

import numpy as np

TESTS = Path(__file__).resolve().parent


def _site() -> str | None:
    """file:line of the comparison when a test file made it: the first frame outside this module,
    pytest's approx and NumPy (a comparison made inside tdem is not the suite's)."""
    frame = inspect.currentframe()
    while frame is not None:
        path = Path(frame.f_code.co_filename)
        if path != Path(__file__) and not {"_pytest", "numpy"} & set(path.parts):
            return f"{path.name}:{frame.f_lineno}" if path.parent == TESTS else None
        frame = frame.f_back
    return None


class Recorder:
    def __init__(self):
        self.sites = collections.defaultdict(lambda: {"calls": 0, "max_abs_error": 0.0, "max_rel_error": 0.0,
                                                      "rel": None, "abs": None, "kind": None, "failed": 0})

    def record(self, kind, actual, expected, rel, abs_, passed):
        site = _site()
        if site is None:
            return
        try:
            a = np.asarray(actual, dtype=np.float64)
            e = np.asarray(expected, dtype=np.float64)
            a, e = np.broadcast_arrays(a, e)
        except (TypeError, ValueError):
            return
        finite = np.isfinite(a) & np.isfinite(e)
        if not finite.any():
            return
        error = np.abs(a - e)[finite]
        scale = np.abs(e)[finite]
        with np.errstate(divide="ignore", invalid="ignore"):
            relative = np.where(error == 0, 0.0, error / scale)
        entry = self.sites[site]
        entry["calls"] += 1
        entry["kind"] = kind
        entry["rel"], entry["abs"] = rel, abs_
        entry["max_abs_error"] = max(entry["max_abs_error"], float(error.max()))
        entry["max_rel_error"] = max(entry["max_rel_error"], float(relative.max()))
        entry["failed"] += 0 if passed else 1

    def write(self, folder: Path):
        folder.mkdir(parents=True, exist_ok=True)
        (folder / f"{os.getpid()}.json").write_text(json.dumps(self.sites, indent=1))


def install(recorder: Recorder, patch):
    """Wrap NumPy's comparisons and pytest.approx's scalar comparison (``patch``: a MonkeyPatch)."""
    from _pytest.approx import ApproxScalar

    def wrap_numpy(name, default_rtol, default_atol):
        original = getattr(np, name)

        def wrapped(a, b, rtol=default_rtol, atol=default_atol, *args, **kwargs):
            result = original(a, b, rtol, atol, *args, **kwargs)
            recorder.record(name, a, b, rtol, atol, bool(np.all(result)))
            return result
        patch.setattr(np, name, wrapped)

    wrap_numpy("allclose", 1e-05, 1e-08)
    wrap_numpy("isclose", 1e-05, 1e-08)
    original_assert = np.testing.assert_allclose

    def assert_allclose(actual, desired, rtol=1e-07, atol=0, *args, **kwargs):
        try:
            original_assert(actual, desired, rtol, atol, *args, **kwargs)
        except AssertionError:
            recorder.record("assert_allclose", actual, desired, rtol, atol, False)
            raise
        recorder.record("assert_allclose", actual, desired, rtol, atol, True)
    patch.setattr(np.testing, "assert_allclose", assert_allclose)

    original_eq = ApproxScalar.__eq__

    def approx_eq(self, actual):
        result = original_eq(self, actual)
        try:
            if isinstance(actual, (bool, np.bool_)) or isinstance(self.expected, (bool, np.bool_)):
                return result
            float(actual), float(self.expected)
        except (TypeError, ValueError):
            return result
        recorder.record("approx", actual, self.expected, self.rel, self.abs, bool(result))
        return result
    patch.setattr(ApproxScalar, "__eq__", approx_eq)


def merge(folder: Path) -> dict:
    sites = {}
    for path in sorted(folder.glob("*.json")):
        for site, entry in json.loads(path.read_text()).items():
            if site in sites:
                kept = sites[site]
                kept["calls"] += entry["calls"]
                kept["failed"] += entry["failed"]
                kept["max_abs_error"] = max(kept["max_abs_error"], entry["max_abs_error"])
                kept["max_rel_error"] = max(kept["max_rel_error"], entry["max_rel_error"])
            else:
                sites[site] = entry
    return sites


def slack(entry) -> float:
    """How many times the loosest stated tolerance exceeds the error measured (inf: exact)."""
    ratios = []
    if entry["rel"] is not None and entry["rel"] > 0:
        ratios.append(entry["rel"] / entry["max_rel_error"] if entry["max_rel_error"] > 0 else math.inf)
    if entry["abs"] is not None and entry["abs"] > 0:
        ratios.append(entry["abs"] / entry["max_abs_error"] if entry["max_abs_error"] > 0 else math.inf)
    return max(ratios) if ratios else 0.0


def main(argv):
    sites = merge(Path(argv[1]))
    print(f"{'site':42s} {'kind':16s} {'rel':>9s} {'abs':>9s} {'rel err':>9s} {'abs err':>9s} {'slack':>9s}")
    for site, entry in sorted(sites.items(), key=lambda item: -slack(item[1])):
        fmt = lambda x: "-" if x is None else f"{x:9.1e}"  # noqa: E731
        print(f"{site:42s} {entry['kind']:16s} {fmt(entry['rel'])} {fmt(entry['abs'])} "
              f"{entry['max_rel_error']:9.1e} {entry['max_abs_error']:9.1e} {slack(entry):9.1e}")


if __name__ == "__main__":
    main(sys.argv)
