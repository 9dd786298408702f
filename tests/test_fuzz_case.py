"""Bad input, found by mutation (hypothesis): a valid case file is changed at random — a key
deleted or added, a value replaced by one of the wrong type, non-finite, out of range, huge or
empty, a path that does not exist, a mesh file emptied, garbled, degenerate, with a NaN vertex
or with lines instead of triangles — and tdem must either take
the case or refuse it with exit status 1 and one line that names the key: never a traceback.
A mutated case that tdem takes must then run and leave a readable run folder."""
import contextlib
import copy
import io
import math
import tempfile
from pathlib import Path

import h5py
import numpy as np
import tomli_w
import trimesh
from hypothesis import HealthCheck, assume, given, settings
from hypothesis import strategies as st

from tdem.cli import main

# A small scene that uses every kind of table: two materials, a plane and a mesh wall, an
# insertion stream and particles given by position.
VALID = {
    "simulation": {"name": "fuzz", "duration": 0.002, "seed": 3, "rayleigh_fraction": 0.2,
                   "domain_min": [-0.05, -0.05, -0.01], "domain_max": [0.05, 0.05, 0.1],
                   "gravity": [0.0, 0.0, -9.81], "stop_when_settled": False},
    "output": {"snapshot_interval": 0.001, "log_interval": 0.0005},
    "contact": {"model": "hertz_mindlin", "tangential": "history"},
    "material": [{"name": "grain", "youngs_modulus": 1e8, "poisson_ratio": 0.3, "density": 2500.0},
                 {"name": "steel", "youngs_modulus": 2e9, "poisson_ratio": 0.3, "density": 7800.0}],
    "interaction": [{"materials": ["grain", "grain"], "restitution": 0.3, "friction": 0.5},
                    {"materials": ["grain", "steel"], "restitution": 0.5, "friction": 0.3}],
    "particle_type": [{"name": "bead", "diameter": 0.01, "material": "grain"}],
    "wall": [{"name": "floor", "material": "steel", "plane": {"point": [0, 0, 0], "normal": [0, 0, 1]}},
             {"name": "plate", "material": "steel", "mesh": "plate.obj", "translate": [0, 0, 0.05]},
             {"name": "baffle", "material": "steel", "builder": "plate",
              "builder_params": {"corners": [[0.04, -0.04, 0.0], [0.04, 0.04, 0.0], [0.04, 0.04, 0.04],
                                                [0.04, -0.04, 0.04]]}}],
    "insertion": [{"particle_type": "bead", "rate": 2000.0, "count": 4, "velocity": [0, 0, -0.5],
                   "region": {"box_min": [-0.03, -0.03, 0.065], "box_max": [0.03, 0.03, 0.09]}}],
    "particles": [{"particle_type": "bead", "positions": [[0.0, 0.0, 0.006], [0.02, 0.0, 0.006]],
                   "velocities": [[0.0, 0.0, 0.0], [0.0, 0.0, -0.1]]}],
}

# Values that replace a key's value: wrong types, non-finite, zero, negative, tiny, huge,
# empty, and a path that does not exist.
ODD_VALUES = st.one_of(
    st.sampled_from([math.nan, math.inf, -math.inf, 0, 0.0, -1, -1.0, 1e-300, 1e300, 10**12, 2**62,
                     "", "text", "auto", "missing/wall.stl", True, False, [], {}, [1.0, 2.0],
                     [[0.0, 0.0, 0.0]], [0.0, 0.0, 0.0], {"x": 1.0}, 0.5, 1, 3]),
    st.floats(allow_nan=True, allow_infinity=True),
    st.integers(min_value=-2**63, max_value=2**63 - 1),
    st.text(max_size=8),
)


def _paths(node, prefix=()):
    """Every key and list element of the case, as a path of keys and indices."""
    items = node.items() if isinstance(node, dict) else enumerate(node) if isinstance(node, list) else ()
    for key, value in items:
        yield prefix + (key,)
        yield from _paths(value, prefix + (key,))


PATHS = list(_paths(VALID))


def _at(node, path):
    for key in path:
        node = node[key]
    return node


TABLE_PATHS = [()] + [path for path in PATHS if isinstance(_at(VALID, path), dict)]


@st.composite
def mutations(draw):
    """A valid case with one or two random changes; returns (case, mesh text or None, what)."""
    raw = copy.deepcopy(VALID)
    changed = []
    for _ in range(draw(st.integers(1, 2))):
        operation = draw(st.sampled_from(["replace", "replace", "delete", "add"]))
        if operation == "add":
            path = draw(st.sampled_from(TABLE_PATHS))
            try:
                table = _at(raw, path)
            except (KeyError, IndexError, TypeError):
                continue  # an earlier change removed this table
            if not isinstance(table, dict):
                continue
            key = draw(st.sampled_from(["bogus", "durationn", "Diameter"]))
            table[key] = draw(ODD_VALUES)
            path = path + (key,)
        else:
            path = draw(st.sampled_from(PATHS))
            try:
                parent = _at(raw, path[:-1])
                if operation == "delete":
                    del parent[path[-1]]
                else:
                    parent[path[-1]] = draw(ODD_VALUES)
            except (KeyError, IndexError, TypeError):
                continue  # an earlier change removed this path
        changed.append(path)
    mesh = draw(st.sampled_from([None, None, None, "empty", "garbage", "degenerate", "nan", "lines", "quads"]))
    return raw, mesh, changed


# Keys a case may leave out (they have defaults), and the enumerations a case may switch.
OPTIONAL = [("simulation", "name"), ("simulation", "seed"), ("simulation", "rayleigh_fraction"),
            ("simulation", "gravity"), ("simulation", "stop_when_settled"), ("output", "snapshot_interval"),
            ("output", "log_interval"), ("contact",), ("contact", "tangential"), ("wall", 1, "translate"),
            ("insertion", 0, "velocity"), ("particles", 0, "velocities"), ("insertion",), ("particles",)]
SWITCHES = {("contact", "tangential"): "none", ("contact", "limit_force"): True,
            ("contact", "tangential_damping"): False, ("contact", "history_rotation"): "project",
            ("simulation", "stop_when_settled"): True}
NUMBER_PATHS = [path for path in PATHS if isinstance(_at(VALID, path), (int, float))
                and not isinstance(_at(VALID, path), bool)]


@st.composite
def plausible_mutations(draw):
    """A valid case with a few changes a user might make — a number scaled by 0.5 to 2, an
    optional key left out, a setting switched — most of which tdem must take and run."""
    raw = copy.deepcopy(VALID)
    changed = []
    for _ in range(draw(st.integers(1, 3))):
        operation = draw(st.sampled_from(["scale", "scale", "omit", "switch"]))
        path = draw(st.sampled_from({"scale": NUMBER_PATHS, "omit": OPTIONAL,
                                     "switch": list(SWITCHES)}[operation]))
        try:
            parent = _at(raw, path[:-1])
            if operation == "scale":
                value = parent[path[-1]] * draw(st.floats(0.5, 2.0))
                parent[path[-1]] = round(value) if isinstance(parent[path[-1]], int) else value
            elif operation == "omit":
                del parent[path[-1]]
            else:
                parent[path[-1]] = SWITCHES[path]
        except (KeyError, IndexError, TypeError):
            continue
        changed.append(path)
    return raw, None, changed


def _write_mesh(folder: Path, flaw: str | None):
    path = folder / "plate.obj"
    if flaw == "empty":
        path.write_text("")
    elif flaw == "garbage":
        path.write_bytes(b"\x00\x01 not a mesh \xff" * 10)
    elif flaw == "lines":  # vertices and polylines, no faces
        path.write_text("v -0.04 -0.04 0\nv 0.04 -0.04 0\nv 0.04 0.04 0\nl 1 2\nl 2 3\n")
    elif flaw == "quads":  # not triangles, but a valid mesh: trimesh splits the quad
        path.write_text("v -0.04 -0.04 0\nv 0.04 -0.04 0\nv 0.04 0.04 0\nv -0.04 0.04 0\nf 1 2 3 4\n")
    else:
        vertices = np.array([[-0.04, -0.04, 0], [0.04, -0.04, 0], [0.04, 0.04, 0], [-0.04, 0.04, 0]], float)
        if flaw == "degenerate":
            vertices[2] = vertices[1]  # both triangles collapse to a line
            vertices[3] = vertices[0]
        if flaw == "nan":
            vertices[1, 2] = math.nan
        trimesh.Trimesh(vertices, np.array([[0, 1, 2], [0, 2, 3]]), process=False).export(path)


def _tdem(*arguments) -> tuple[int, str]:
    """``tdem ARGUMENTS`` in this process; its exit status and what it printed to stderr."""
    stderr = io.StringIO()
    with contextlib.redirect_stderr(stderr), contextlib.redirect_stdout(io.StringIO()):
        status = main([str(argument) for argument in arguments])
    return status, stderr.getvalue()


def _key_names(path) -> set[str]:
    return {str(key) for key in path if isinstance(key, str)}


def _assert_refused_in_one_line(status: int, message: str, changed):
    assert status == 1, message
    lines = message.strip().splitlines()
    assert len(lines) == 1 and lines[0].startswith("error: "), message
    assert "Traceback" not in message
    # the message names the key: one the mutation touched, or the table it lies in
    named = set().union(*(_key_names(path) for path in changed)) or {"simulation"}
    assert any(name in lines[0] for name in named) or "mesh" in lines[0], (lines[0], changed)


def _checked(folder: Path, mutation) -> bool:
    """Write the mutated case (and its mesh) into ``folder`` and run ``tdem check`` on it: True
    when tdem takes it; a refusal must be one line naming the key."""
    raw, mesh_flaw, changed = mutation
    _write_mesh(folder, mesh_flaw)
    (folder / "case.toml").write_text(tomli_w.dumps(raw))
    status, message = _tdem("check", folder / "case.toml")
    if status == 0:
        return True
    if mesh_flaw and not changed:
        assert "plate" in message or "mesh" in message, message
    _assert_refused_in_one_line(status, message, changed or [("wall",)])
    return False


@settings(max_examples=150, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(mutations())
def test_a_mutated_case_is_taken_or_refused_in_one_line_naming_the_key(mutation):
    with tempfile.TemporaryDirectory() as folder:
        _checked(Path(folder), mutation)


@settings(max_examples=4, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(st.one_of(plausible_mutations(), mutations()))
def test_a_mutated_case_that_is_taken_runs_to_a_readable_run_folder(mutation):
    with tempfile.TemporaryDirectory() as folder:
        folder = Path(folder)
        # a refusal was checked by _checked (one line naming the key); this test is about the
        # cases tdem takes, so hypothesis draws again until it has four of them
        assume(_checked(folder, mutation))
        # a taken case runs (for a few steps: the mutation may have made it long)
        status, message = _tdem("simulate", "--case", folder / "case.toml", "--out", folder / "run",
                                "--quiet", "--no-analysis", "--threads", 2, "--set", "simulation.duration=0.0005",
                                "--set", "output.frame_interval=0")
        if status != 0:  # an honest refusal at run time (e.g. an unstable mutated material)
            lines = message.strip().splitlines()
            assert lines and lines[-1].startswith("error: ") and "Traceback" not in message, message
            assert "Taichi is already running" not in message
        with h5py.File(folder / "run" / "run.h5", "r") as h5:
            assert h5["final"].attrs["complete"]
            assert np.all(np.isfinite(h5["final"]["position"][()]))
