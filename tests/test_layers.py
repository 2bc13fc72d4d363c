"""The layer order of pyproject.toml's import-linter contracts holds, no module imports in a cycle, and
docs/development.md's layout table names exactly the modules in the tree."""

from __future__ import annotations

import contextlib
import os
import re
import subprocess
import sys
import tomllib
from pathlib import Path
from typing import Iterator

import grimp
import pytest

ROOT = Path(__file__).resolve().parents[1]
PACKAGES = ("wmr_mj", "controllers")


def _config() -> dict:
    return tomllib.loads((ROOT / "pyproject.toml").read_text())["tool"]["importlinter"]


def _layers() -> list[grimp.Layer]:
    """The layers contract of pyproject.toml as grimp layers, top to bottom ("a | b": independent siblings)."""
    (contract,) = [c for c in _config()["contracts"] if c["type"] == "layers"]
    return [grimp.Layer(*(name.strip() for name in layer.split("|"))) for layer in contract["layers"]]


@pytest.fixture(scope="module")
def graph() -> grimp.ImportGraph:
    """The import graph of this checkout (imports inside functions and under TYPE_CHECKING included)."""
    sys.path.insert(0, str(ROOT))
    try:
        built = grimp.build_graph(*PACKAGES, include_external_packages=True, cache_dir=None)
    finally:
        sys.path.remove(str(ROOT))
    assert "wmr_mj.compose.build" in built.modules  # this checkout's layout, not an installed copy's
    return built


@contextlib.contextmanager
def _extra_import(graph: grimp.ImportGraph, importer: str, imported: str) -> Iterator[None]:
    """``graph`` with one more import while the block runs (to show that a check can fail)."""
    assert not graph.direct_import_exists(importer=importer, imported=imported)
    graph.add_import(importer=importer, imported=imported)
    try:
        yield
    finally:
        graph.remove_import(importer=importer, imported=imported)


def test_the_import_contracts_pass_as_lint_imports_runs_them():
    env = {**os.environ, "PYTHONPATH": os.pathsep.join([str(ROOT), os.environ.get("PYTHONPATH", "")])}
    code = ("import sys; from importlinter.cli import lint_imports; "
            "sys.exit(lint_imports(config_filename='pyproject.toml', no_cache=True, no_logo=True))")
    done = subprocess.run([sys.executable, "-c", code], cwd=ROOT, env=env, capture_output=True, text=True)
    assert done.returncode == 0, done.stdout + done.stderr
    assert "0 broken" in done.stdout


def test_the_layers_cover_every_module_of_wmr_mj(graph):
    named = {name for layer in _layers() for name in layer.module_tails}
    for module in graph.modules:
        if module.startswith("wmr_mj.") and module.count(".") >= 1:
            top = ".".join(module.split(".")[:2])
            assert top in named, f"{module}: its package {top} is in no layer of [tool.importlinter]"


def test_an_import_of_a_higher_layer_is_caught(graph):
    assert graph.find_illegal_dependencies_for_layers(_layers()) == set()
    with _extra_import(graph, "wmr_mj.plants.base", "wmr_mj.run.runner"):
        illegal = graph.find_illegal_dependencies_for_layers(_layers())
    assert {(d.importer, d.imported) for d in illegal} == {("wmr_mj.plants", "wmr_mj.run")}


def test_controllers_import_neither_mujoco_nor_wmr_mj(graph):
    for forbidden in ("mujoco", "wmr_mj"):
        assert not graph.chain_exists("controllers", forbidden, as_packages=True), forbidden
    with _extra_import(graph, "controllers.irl", "wmr_mj.params"):
        assert graph.chain_exists("controllers", "wmr_mj", as_packages=True)


def _cycles(graph: grimp.ImportGraph) -> list[list[str]]:
    """Strongly connected sets of more than one project module (Tarjan, iterative)."""
    modules = sorted(m for m in graph.modules if m.split(".")[0] in PACKAGES)
    edges = {m: sorted(i for i in graph.find_modules_directly_imported_by(m) if i.split(".")[0] in PACKAGES)
             for m in modules}
    index: dict[str, int] = {}
    low: dict[str, int] = {}
    stack: list[str] = []
    on_stack: set[str] = set()
    found = []
    for root in modules:
        if root in index:
            continue
        work = [(root, iter(edges[root]))]
        index[root] = low[root] = len(index)
        stack.append(root)
        on_stack.add(root)
        while work:
            node, children = work[-1]
            child = next(children, None)
            if child is not None:
                if child not in index:
                    index[child] = low[child] = len(index)
                    stack.append(child)
                    on_stack.add(child)
                    work.append((child, iter(edges[child])))
                elif child in on_stack:
                    low[node] = min(low[node], index[child])
                continue
            work.pop()
            if work:
                low[work[-1][0]] = min(low[work[-1][0]], low[node])
            if low[node] == index[node]:
                component = []
                while True:
                    member = stack.pop()
                    on_stack.discard(member)
                    component.append(member)
                    if member == node:
                        break
                if len(component) > 1:
                    found.append(sorted(component))
    return found


def test_no_module_imports_in_a_cycle(graph):
    assert _cycles(graph) == []
    with _extra_import(graph, "wmr_mj.run.memory", "wmr_mj.run.prepare"):  # prepare imports memory
        assert _cycles(graph) == [["wmr_mj.run.memory", "wmr_mj.run.prepare"]]


def _table_rows() -> dict[str, set[str]]:
    """Folder -> the names of the layout table of docs/development.md (``name`` a module, ``name/`` a package)."""
    text = (ROOT / "docs" / "development.md").read_text()
    rows = {}
    for line in text.splitlines():
        match = re.match(r"\| `((?:wmr_mj|controllers)(?:/[a-z_]+)*/)` \| (.*) \|$", line)
        if match:  # the names outside the parenthesised descriptions
            rows[match.group(1)] = set(re.findall(r"`([a-z_]+/?)`", re.sub(r"\([^)]*\)", "", match.group(2))))
    return rows


def _tree() -> dict[str, set[str]]:
    """Folder -> its modules (without __init__) and subpackages (``name/``), for every package of the project."""
    tree = {}
    for package in PACKAGES:
        for init in sorted((ROOT / package).rglob("__init__.py")):
            folder = init.parent
            names = {p.stem for p in folder.glob("*.py") if p.name != "__init__.py"}
            names |= {f"{p.name}/" for p in folder.iterdir() if (p / "__init__.py").is_file()}
            tree[f"{folder.relative_to(ROOT).as_posix()}/"] = names
    return tree


def test_the_layout_table_names_every_module_and_only_those():
    rows, tree = _table_rows(), _tree()
    assert set(rows) == set(tree), "docs/development.md: the layout table's package rows differ from the packages"
    for folder, names in tree.items():
        assert rows[folder] == names, (f"docs/development.md, row {folder}: missing {sorted(names - rows[folder])}, "
                                       f"not in the tree {sorted(rows[folder] - names)}")
