"""No import cycle among the workspace's modules, not even through imports inside functions.

The import graph is read from the sources (``ast``: every ``import`` and ``from ... import``
statement anywhere in a module: top level, functions, methods, ``if TYPE_CHECKING`` blocks), not
from an interpreter, so an import hidden in a function body counts like a top-level one. Nodes are
the modules of every Python package under src/ (rrr3_common, rrr3_model, rrr3_sim, rrr3_control,
rrr3_bringup); ``from pkg import name`` is an edge to ``pkg.name`` when that is a module, else to
``pkg``; relative imports are resolved against the importing module. A cycle is a strongly
connected component of more than one module (or a module importing itself); the test names its
modules and one import statement per edge.
"""
from __future__ import annotations

import ast
import os

REPO = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
SRC = os.path.join(REPO, "src")

#: edge (importer, imported) -> "file:line" of one statement that makes it
Edges = dict[tuple[str, str], str]


def source_modules(src: str = SRC) -> dict[str, str]:
    """module name -> file, for every Python package src/<pkg>/<pkg>/ (ament_python layout)."""
    found: dict[str, str] = {}
    for pkg in sorted(os.listdir(src)):
        root = os.path.join(src, pkg, pkg)
        if not os.path.isfile(os.path.join(root, "__init__.py")):
            continue
        for folder, dirs, files in os.walk(root):
            dirs[:] = sorted(d for d in dirs if d != "__pycache__")
            for name in sorted(files):
                if not name.endswith(".py"):
                    continue
                rel = os.path.relpath(os.path.join(folder, name), os.path.join(src, pkg))
                parts = rel[:-3].split(os.sep)
                if parts[-1] == "__init__":
                    parts = parts[:-1]
                found[".".join(parts)] = os.path.join(folder, name)
    return found


def _is_package(module: str, modules: dict[str, str]) -> bool:
    return modules.get(module, "").endswith("__init__.py")


def import_edges(modules: dict[str, str]) -> Edges:
    """Every import between ``modules`` (see the module docstring)."""
    edges: Edges = {}
    for module, path in modules.items():
        with open(path, encoding="utf-8") as fh:
            tree = ast.parse(fh.read(), filename=path)
        package = module if _is_package(module, modules) else module.rpartition(".")[0]
        for node in ast.walk(tree):
            if not isinstance(node, (ast.Import, ast.ImportFrom)):
                continue
            targets: list[str] = []
            if isinstance(node, ast.Import):
                targets = [a.name for a in node.names]
            elif isinstance(node, ast.ImportFrom):
                if node.level:
                    base = package.split(".")
                    base = base[:len(base) - (node.level - 1)]
                    prefix = ".".join(base + ([node.module] if node.module else []))
                else:
                    prefix = node.module or ""
                for alias in node.names:
                    sub = f"{prefix}.{alias.name}"
                    targets.append(sub if sub in modules else prefix)
            for target in targets:
                while target and target not in modules:  # import a.b.c of a non-module: its module
                    target = target.rpartition(".")[0]
                if target:
                    where = f"{os.path.relpath(path, REPO)}:{node.lineno}"
                    edges.setdefault((module, target), where)
    return edges


def cycles(nodes: set[str], edges: Edges) -> list[list[str]]:
    """Strongly connected components with a cycle (Tarjan), each sorted; sorted list."""
    succ: dict[str, list[str]] = {n: [] for n in nodes}
    for a, b in edges:
        succ[a].append(b)
    index: dict[str, int] = {}
    low: dict[str, int] = {}
    stack: list[str] = []
    on: set[str] = set()
    out: list[list[str]] = []
    counter = [0]

    def visit(v: str) -> None:  # recursion depth <= number of modules (~60)
        index[v] = low[v] = counter[0]
        counter[0] += 1
        stack.append(v)
        on.add(v)
        for w in succ[v]:
            if w not in index:
                visit(w)
                low[v] = min(low[v], low[w])
            elif w in on:
                low[v] = min(low[v], index[w])
        if low[v] == index[v]:
            comp = []
            while True:
                w = stack.pop()
                on.discard(w)
                comp.append(w)
                if w == v:
                    break
            if len(comp) > 1 or (v, v) in edges:
                out.append(sorted(comp))

    for n in sorted(nodes):
        if n not in index:
            visit(n)
    return sorted(out)


def test_the_sources_are_found():
    modules = source_modules()
    for pkg in ("rrr3_common", "rrr3_model", "rrr3_sim", "rrr3_control", "rrr3_study",
                "rrr3_recording", "rrr3_bringup"):
        assert pkg in modules, f"package {pkg} not found under {SRC}"
    assert "rrr3_bringup.cell" in modules and "rrr3_bringup.graph_parameters" in modules


def test_the_import_graph_has_no_cycle():
    modules = source_modules()
    edges = import_edges(modules)
    assert ("rrr3_bringup.cell", "rrr3_bringup.cell_run") in edges  # the reader sees the imports
    found = cycles(set(modules), edges)
    detail = []
    for comp in found:
        members = set(comp)
        detail.append(" <-> ".join(comp) + ":\n" + "\n".join(
            f"    {a} -> {b} ({where})" for (a, b), where in sorted(edges.items())
            if a in members and b in members))
    assert not found, "import cycles:\n" + "\n".join(detail)


def test_imports_inside_functions_count(tmp_path):
    """The checker itself: a cycle made only by an import inside a function is found, relative
    and absolute forms alike; a chain without a way back is not a cycle."""
    pkg = tmp_path / "demo_pkg" / "demo_pkg"
    pkg.mkdir(parents=True)
    (pkg / "__init__.py").write_text("")
    (pkg / "a.py").write_text("from . import b\n")
    (pkg / "b.py").write_text("def f():\n    from .c import g\n    return g\n")
    (pkg / "c.py").write_text("def g():\n    import demo_pkg.a\n")
    (pkg / "d.py").write_text("from demo_pkg.a import x\n")
    modules = source_modules(str(tmp_path))
    assert set(modules) == {"demo_pkg", "demo_pkg.a", "demo_pkg.b", "demo_pkg.c", "demo_pkg.d"}
    edges = import_edges(modules)
    assert cycles(set(modules), edges) == [["demo_pkg.a", "demo_pkg.b", "demo_pkg.c"]]
    (pkg / "c.py").write_text("def g():\n    import demo_pkg\n")
    assert cycles(set(modules), import_edges(modules)) == []


#: The packages' layers, lowest first: a package imports only packages of lower layers (never one
#: of its own layer nor above). rrr3_common is the ROS shell's toolbox (parameters, entry points,
#: stamps); the ROS-free packages below never import it (ROS_FREE; tests/test_ros_free.py runs
#: them where ROS cannot be imported).
LAYERS = (("rrr3_model",), ("rrr3_common",), ("rrr3_sim", "rrr3_control"),
          ("rrr3_study", "rrr3_examples"), ("rrr3_recording",), ("rrr3_bringup",),
          ("rrr3_testing",))
ROS_FREE = {"rrr3_model", "rrr3_study"}


def package_edges(edges: Edges) -> dict[tuple[str, str], str]:
    """(importer package, imported package) -> one statement, for imports across packages."""
    out: dict[tuple[str, str], str] = {}
    for (a, b), where in sorted(edges.items()):
        pa, pb = a.split(".")[0], b.split(".")[0]
        if pa != pb:
            out.setdefault((pa, pb), f"{a} -> {b} ({where})")
    return out


def layer_violations(pkg_edges: dict[tuple[str, str], str]) -> list[str]:
    """Every cross-package import that goes sideways, up, or from a ROS-free package into
    rrr3_common."""
    level = {p: i for i, layer in enumerate(LAYERS) for p in layer}
    bad = []
    for (pa, pb), where in sorted(pkg_edges.items()):
        if pa not in level or pb not in level:
            continue
        if level[pb] >= level[pa] or (pa in ROS_FREE and pb == "rrr3_common"):
            bad.append(f"{pa} may not import {pb}: {where}")
    return bad


def test_every_package_has_a_layer():
    packages = {m.split(".")[0] for m in source_modules()}
    assert packages == {p for layer in LAYERS for p in layer}, packages


def test_packages_import_only_lower_layers():
    pkg_edges = package_edges(import_edges(source_modules()))
    assert ("rrr3_bringup", "rrr3_study") in pkg_edges  # the reader sees cross-package imports
    bad = layer_violations(pkg_edges)
    assert not bad, "imports against the layers:\n" + "\n".join(bad)


def test_the_layer_rule_finds_an_upward_import():
    edges = {("rrr3_study.scenario", "rrr3_bringup.cell"): "x:1",
             ("rrr3_sim.plant", "rrr3_control.controllers"): "x:2",
             ("rrr3_study.sweep", "rrr3_common.params"): "x:3",
             ("rrr3_bringup.cell", "rrr3_study.scenario"): "x:4"}
    bad = layer_violations(package_edges(edges))
    assert len(bad) == 3 and all("rrr3_bringup.cell -> rrr3_study" not in b for b in bad), bad
