#!/usr/bin/env python3
"""Derived parameter products of the one schema (the packaged YAML, rrr3_model.schema).

    python tools/params_schema.py            # write docs/nodes.md tables and the params files
    python tools/params_schema.py --check    # exit 1 (and name the files) when any of them drifted

Products:

* the parameter tables of docs/nodes.md, between ``<!-- params:<node> begin -->`` and
  ``<!-- params:<node> end -->`` (one per executable);
* standard ``--params-file`` YAML per graph node (``<node>: ros__parameters: ...``, nested by the
  ``robot.`` / ``disturbance.`` prefixes) at ``src/<pkg>/<pkg>/config/params/<node>.yaml``,
  installed by setup.py to ``share/<pkg>/config/params/<node>.yaml``: every parameter the node
  declares, at the node's default.

A node's parameters are sections of schemas (``NODES``); a few defaults are derived from another
schema's value, exactly as the node derives them (``DERIVED``). tests/test_params_schema.py checks
the products against the schema and starts each graph node with its file.
"""

from __future__ import annotations

import argparse
import re
import sys
from pathlib import Path
from typing import Any, NamedTuple

import yaml

from rrr3_model.schema import ParamSpec, Schema, read_schema

__all__ = ["Section", "NODES", "PARAMS_FILE_NODES", "DERIVED", "SKIP", "node_parameters",
           "params_file_text", "params_file_path", "docs_table", "render_docs", "main"]

ROOT = Path(__file__).resolve().parents[1]
DOCS = ROOT / "docs" / "nodes.md"
#: the packages' sources, where the schemas are read
SRC = ROOT / "src"


class Section(NamedTuple):
    """Parameters of one schema declared by a node, under ``prefix``."""

    prefix: str
    package: str
    schema: str


_ROBOT = Section("robot.", "rrr3_model", "robot")
#: Node name -> (package that owns the executable, its sections in declaration order).
NODES: dict[str, tuple[str, list[Section]]] = {
    "simulator": ("rrr3_sim", [_ROBOT, Section("", "rrr3_sim", "plant"),
                               Section("disturbance.", "rrr3_sim", "disturbance_parameters"),
                               Section("sensors.", "rrr3_sim", "sensors"),
                               Section("", "rrr3_sim", "simulator_node")]),
    "controller": ("rrr3_control", [_ROBOT, Section("", "rrr3_control", "controller"),
                                    Section("", "rrr3_control", "controller_node")]),
    "trajectory": ("rrr3_control", [_ROBOT, Section("", "rrr3_control", "trajectory"),
                                    Section("", "rrr3_control", "setpoint_grid"),
                                    Section("", "rrr3_control", "trajectory_node")]),
    "cell": ("rrr3_bringup", [Section("", "rrr3_bringup", "cell")]),
    "recorder": ("rrr3_recording", [Section("", "rrr3_recording", "recorder")]),
    "play": ("rrr3_bringup", [Section("", "rrr3_bringup", "play")]),
    "report": ("rrr3_bringup", [Section("", "rrr3_bringup", "report")]),
    "reproduce": ("rrr3_bringup", [Section("", "rrr3_bringup", "reproduce")]),
    "compare": ("rrr3_bringup", [Section("", "rrr3_bringup", "compare")]),
}
#: The graph nodes that get a --params-file (the batch executables run a job with their defaults).
PARAMS_FILE_NODES = ("simulator", "controller", "trajectory")
#: (node, parameter) -> (package, schema, name) whose default the node takes as this default.
DERIVED: dict[tuple[str, str], tuple[str, str, str]] = {
    ("simulator", "initial_pose"): ("rrr3_model", "robot", "home_pose"),  # [] = the home pose
    ("trajectory", "home_pose"): ("rrr3_model", "robot", "home_pose"),    # [] = the home pose
    ("trajectory", "period"): ("rrr3_control", "controller", "control_period"),
}
#: (node, parameter) of a schema that the node does not declare as such: plant.yaml's disturbance
#: mapping, declared flat as disturbance.* (disturbance_parameters.yaml).
SKIP = {("simulator", "disturbance")}


def _schema(package: str, name: str) -> Schema:
    """The schema ``<package>/config/<name>.yaml`` of this source tree (not the installed copy:
    the products follow an edit before any build)."""
    return read_schema(SRC / package / package / "config" / f"{name}.yaml", name,
                       f"{package}/config/{name}.yaml")


def node_parameters(node: str) -> dict[str, tuple[Any, ParamSpec]]:
    """Full parameter name -> (the node's default, its ParamSpec), in declaration order."""
    out: dict[str, tuple[Any, ParamSpec]] = {}
    for section in NODES[node][1]:
        schema = _schema(section.package, section.schema)
        for name, spec in schema.specs.items():
            if (node, name) in SKIP:
                continue
            value = schema.defaults[name]
            if (node, name) in DERIVED:
                pkg, other, key = DERIVED[(node, name)]
                value = _schema(pkg, other).defaults[key]
            out[section.prefix + name] = (value, spec)
    return out


def _plain(value: Any) -> Any:
    return list(value) if isinstance(value, tuple) else value


def params_file_text(node: str) -> str:
    """The --params-file YAML of ``node``: every declared parameter at its default."""
    params: dict[str, Any] = {}
    for full, (value, _) in node_parameters(node).items():
        head, _, leaf = full.rpartition(".")
        if head:
            params.setdefault(head, {})[leaf] = _plain(value)
        else:
            params[leaf] = _plain(value)
    header = (
        f"# Generated by tools/params_schema.py from the parameter schema (the packaged YAML):\n"
        f"# every parameter of the {node} node at its default. Do not edit: edit the schema\n"
        f"# and run `python tools/params_schema.py`. Use: --ros-args --params-file <this>.\n"
    )
    body = yaml.safe_dump(
        {node: {"ros__parameters": params}}, sort_keys=False, default_flow_style=None, width=100
    )
    return header + body


def params_file_path(node: str) -> Path:
    """Where the params file of ``node`` lives in the source tree (installed to share/<pkg>/...)."""
    package = NODES[node][0]
    return ROOT / "src" / package / package / "config" / "params" / f"{node}.yaml"


def _fmt(value: Any) -> str:
    if isinstance(value, bool):
        return "true" if value else "false"
    if isinstance(value, (list, tuple)):
        return "[" + ", ".join(_fmt(v) for v in value) + "]"
    if isinstance(value, dict):
        return yaml.safe_dump(value, default_flow_style=True).strip()
    if isinstance(value, str):
        return f"'{value}'" if value == "" else value
    return repr(value)


def _bounds(spec: ParamSpec) -> str:
    parts = []
    if spec.choices:
        parts.append(" \\| ".join(spec.choices))
    if spec.lo is not None or spec.hi is not None:
        lo = "-inf" if spec.lo is None else _fmt(spec.lo)
        hi = "inf" if spec.hi is None else _fmt(spec.hi)
        parts.append(f"{lo} .. {hi}")
    if spec.size is not None:
        parts.append(f"size {spec.size}")
    return "; ".join(parts) or "-"


def docs_table(node: str) -> str:
    """The markdown table of ``node``'s parameters (name, type, default, unit, bounds, rw, what)."""
    rows = [
        "| parameter | type | default | unit | bounds / choices | run time | description |",
        "|---|---|---|---|---|---|---|",
    ]
    for full, (value, spec) in node_parameters(node).items():
        derived = (node, full) in DERIVED
        default = _fmt(value) + (" (derived)" if derived else "")
        ptype = spec.type or _infer(value)
        desc = spec.description.replace("|", "\\|")
        unit = spec.unit or (re.findall(r"\[([^\]]*)\]", spec.description) or ["-"])[-1]
        rows.append(
            f"| `{full}` | {ptype} | {default} | {unit} | {_bounds(spec)} | "
            f"{'read-only' if spec.read_only else 'writable'} | {desc} |"
        )
    return "\n".join(rows)


def _infer(value: Any) -> str:
    from rrr3_model.schema import infer_type

    return infer_type(value) or "-"


def _markers(node: str) -> tuple[str, str]:
    return f"<!-- params:{node} begin -->", f"<!-- params:{node} end -->"


def render_docs(text: str) -> str:
    """``text`` (docs/nodes.md) with every node's table block regenerated; a missing block is a
    ValueError (add the two markers where the table belongs)."""
    for node in NODES:
        begin, end = _markers(node)
        if begin not in text or end not in text:
            raise ValueError(f"docs/nodes.md lacks the markers {begin} ... {end}")
        head, rest = text.split(begin, 1)
        _, tail = rest.split(end, 1)
        source = ", ".join(
            f"`{s.package}/config/{s.schema}.yaml`" + (f" (as `{s.prefix}*`)" if s.prefix else "")
            for s in NODES[node][1]
        )
        block = (
            f"{begin}\n_Generated from {source} by `tools/params_schema.py`._\n\n"
            f"{docs_table(node)}\n{end}"
        )
        text = head + block + tail
    return text


def main(argv: list[str] | None = None) -> int:
    """Write (default) or check (--check) the docs tables and the params files."""
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--check", action="store_true", help="exit 1 if a product differs")
    args = ap.parse_args(argv)
    products = {DOCS: render_docs(DOCS.read_text(encoding="utf-8"))}
    products.update({params_file_path(n): params_file_text(n) for n in PARAMS_FILE_NODES})
    drifted = [
        p
        for p, text in products.items()
        if not p.is_file() or p.read_text(encoding="utf-8") != text
    ]
    if args.check:
        for p in drifted:
            print(
                f"params_schema: {p.relative_to(ROOT)} is not what the schema gives: run "
                "python tools/params_schema.py",
                file=sys.stderr,
            )
        return 1 if drifted else 0
    for p in drifted:
        p.parent.mkdir(parents=True, exist_ok=True)
        p.write_text(products[p], encoding="utf-8")
        print(f"params_schema: wrote {p.relative_to(ROOT)}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
