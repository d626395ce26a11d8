"""A node module never imports another node module (team rule): shared graph
pieces (QoS profiles, the stamp pairing key, the entry point) live in rrr3_common. Checked on the
source text (AST of every ``*_node.py`` under src/), so no import is hidden inside a function."""
from __future__ import annotations

import ast
import pathlib

SRC = pathlib.Path(__file__).resolve().parents[1] / "src"


def _imported_modules(path: pathlib.Path, package: str) -> set:
    out: set[str] = set()
    for node in ast.walk(ast.parse(path.read_text(), str(path))):
        if isinstance(node, ast.Import):
            out.update(a.name for a in node.names)
        elif isinstance(node, ast.ImportFrom):
            base = node.module or ""
            if node.level:  # relative: resolve against the module's own package
                base = ".".join([package] + ([base] if base else []))
            out.add(base)
            out.update(f"{base}.{a.name}" for a in node.names)
    return out


def test_no_node_module_imports_another_node_module():
    nodes = sorted(SRC.glob("*/*/*_node.py"))
    assert len(nodes) >= 3, nodes  # simulator, trajectory, controller at least
    names = {f"{p.parent.name}.{p.stem}" for p in nodes}
    offenders = {}
    for path in nodes:
        package = path.parent.name
        own = f"{package}.{path.stem}"
        bad = sorted(m for m in _imported_modules(path, package) if m in names - {own})
        if bad:
            offenders[own] = bad
    assert not offenders, f"node modules importing node modules: {offenders}"
