"""The house in layers: each package of tdem imports only the packages below it (the layer rule
of docs/guide/design.md), no two modules import each other, round about or directly, and a
function imports one of tdem's modules itself only to keep Taichi or a heavy package out of its
module's import.

Read from the source with :mod:`ast` (every import, at the top of a module or inside a function;
those under ``if TYPE_CHECKING:`` are annotations, not imports, and are left out), so it needs
neither Taichi nor any optional package."""
from __future__ import annotations

import ast
from functools import cache
from pathlib import Path

import pytest

REPO = Path(__file__).resolve().parents[1]
# Bottom to top: a module may import its own package and those listed before it.
LAYERS = ("version", "geometry", "backend", "contact", "case", "scene", "engine", "io", "analysis", "render",
          "run", "study", "cli")
# Where each of tdem's packages lives in the checkout (pyproject's package-dir).
FOLDERS = {"tdem": REPO / "tdem", "tdem.geometry": REPO / "geometry", "tdem.render": REPO / "render"}
# What a function-local import may keep out of its module's import: Taichi (which
# tdem.backend.taichi_api imports by name, as the TDEM_TAICHI flavour says) and the heavy or
# optional packages.
TAICHI_MODULE = "tdem.backend.taichi_api"
HEAVY_PACKAGES = {"taichi", "matplotlib", "pyvoro2", "dask", "distributed", "dask_jobqueue", "trimesh", "scipy",
                  "h5py", "imageio", "PIL", "tqdm"}
# The command line builds every command's parser for any command; its handlers import their layer
# when they run, so that `tdem --help` loads none of them.
LAZY_PACKAGES = ("tdem.cli",)


@cache
def modules() -> dict[str, Path]:
    """Every module of the package by its dotted name (``tdem.run.loop``)."""
    found = {}
    for package, folder in FOLDERS.items():
        for path in folder.rglob("*.py"):
            parts = path.relative_to(folder).with_suffix("").parts
            if package == "tdem" and parts[0] in ("geometry", "render"):
                continue
            name = ".".join((package, *parts))
            found[name.removesuffix(".__init__")] = path
    return found


def _type_checking_only(node) -> bool:
    return isinstance(node, ast.If) and isinstance(node.test, ast.Name) and node.test.id == "TYPE_CHECKING"


def _imports(name: str, tree: ast.AST) -> tuple[set[str], set[str]]:
    """(the tdem modules, the other top-level packages) the statements of ``tree`` import, in
    module ``name``: ``from P import n`` is an import of the module ``P.n`` where there is one,
    else of ``P`` itself."""
    known = modules()
    package = name if known[name].name == "__init__.py" else name.rpartition(".")[0]
    tdem, others = set(), set()

    def visit(node):
        if _type_checking_only(node):
            return
        if isinstance(node, ast.Import):
            for alias in node.names:
                (tdem if alias.name.split(".")[0] == "tdem" else others).add(alias.name)
        elif isinstance(node, ast.ImportFrom):
            base = node.module or ""
            if node.level:
                anchor = package.split(".")[:len(package.split(".")) - (node.level - 1)]
                base = ".".join(anchor + ([node.module] if node.module else []))
            if base.split(".")[0] != "tdem":
                others.add(base)
            else:
                submodules = {f"{base}.{alias.name}" for alias in node.names} & set(known)
                tdem.update(submodules)
                if len(submodules) < len(node.names):
                    tdem.add(base)
        for child in ast.iter_child_nodes(node):
            visit(child)

    visit(tree)
    return {target for target in tdem if target in known and target != name}, {other.split(".")[0] for other in others}


@cache
def _tree(name: str) -> ast.Module:
    return ast.parse(modules()[name].read_text(encoding="utf-8"))


def graph() -> dict[str, set[str]]:
    """Module → the tdem modules it imports, anywhere in it."""
    return {name: _imports(name, _tree(name))[0] for name in modules()}


@cache
def _module_level(name: str) -> tuple[frozenset[str], frozenset[str]]:
    """What importing ``name`` runs itself: the imports of its module-level statements and class
    bodies (not of its functions), with its parent packages, which Python imports first."""
    tree = _tree(name)
    statements = [node for node in tree.body if not isinstance(node, (ast.FunctionDef, ast.ClassDef))]
    statements += [item for node in tree.body if isinstance(node, ast.ClassDef) for item in node.body
                   if not isinstance(item, ast.FunctionDef)]
    tdem, others = _imports(name, ast.Module(body=statements, type_ignores=[]))
    parents = {".".join(name.split(".")[:i]) for i in range(1, len(name.split(".")))} & set(modules())
    return frozenset(tdem | parents), frozenset(others)


@cache
def heavy_on_import(name: str) -> frozenset[str]:
    """The heavy packages importing ``name`` loads, all the way down its module-level imports."""
    found, seen, todo = set(), {name}, [name]
    while todo:
        tdem, others = _module_level(todo.pop())
        found |= others & HEAVY_PACKAGES
        found |= {"taichi"} if TAICHI_MODULE in tdem | seen else set()
        todo += [target for target in tdem if target not in seen]
        seen |= tdem
    return frozenset(found)


def layer(name: str) -> int:
    """The layer of a module: its package's place in LAYERS; the top-level ``tdem`` (the public
    API) is above them all."""
    parts = name.split(".")
    return LAYERS.index(parts[1]) if len(parts) > 1 else len(LAYERS)


def test_every_module_of_tdem_belongs_to_a_layer():
    strays = [name for name in modules() if name != "tdem" and name.split(".")[1] not in LAYERS]
    assert not strays, f"modules outside the layers {LAYERS}: {strays}"


def test_no_import_runs_up_a_layer():
    upward = sorted(f"{source} imports {target}" for source, targets in graph().items() for target in targets
                    if layer(target) > layer(source))
    assert not upward, "\n".join(upward)


def test_no_two_modules_import_each_other_round_about():
    edges = graph()
    state: dict[str, int] = {}  # 1: on the path being walked, 2: done
    circles = []

    def walk(name, path):
        state[name] = 1
        for target in sorted(edges[name]):
            if state.get(target) == 1:
                circles.append(path[path.index(target):] + [target])
            elif target not in state:
                walk(target, path + [target])
        state[name] = 2

    for name in sorted(edges):
        if name not in state:
            walk(name, [name])
    assert not circles, "import circles: " + "; ".join(" -> ".join(circle) for circle in circles)


def test_a_function_imports_a_module_of_tdem_only_to_keep_taichi_or_a_heavy_package_out():
    idle = []
    for name in modules():
        if name.startswith(LAZY_PACKAGES):
            continue
        for function in ast.walk(_tree(name)):
            if not isinstance(function, (ast.FunctionDef, ast.AsyncFunctionDef)):
                continue
            body = ast.Module(body=[node for node in function.body], type_ignores=[])
            local, _ = _imports(name, body)
            for target in local:
                kept_out = heavy_on_import(target) - heavy_on_import(name)
                if not kept_out and name != "tdem":
                    idle.append(f"{name}.{function.name} imports {target} (it could be imported at the top)")
    assert not idle, "\n".join(sorted(idle))


def test_taichi_itself_stays_out_of_the_case_the_scene_and_the_command_line():
    for name in ("tdem.case", "tdem.scene", "tdem.cli", "tdem.analysis"):
        assert "taichi" not in heavy_on_import(name), name
    assert "taichi" in heavy_on_import("tdem.engine.forces")   # the check sees Taichi where it is


@pytest.mark.parametrize("source, target, upward", [
    ("tdem.engine.forces", "tdem.run.simulation", True),    # the engine reaching up to a run
    ("tdem.io.liggghts_export", "tdem.run.loop", True),
    ("tdem.run.loop", "tdem.scene.settling", False),
    ("tdem.cli.study", "tdem.study.sweep", False),
])
def test_the_rule_tells_an_arrow_up_from_one_down(source, target, upward):
    assert (layer(target) > layer(source)) is upward
