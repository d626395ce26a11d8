"""ROS 2 parameters declared from the one parameter schema (the packaged YAML), with descriptors.

Every parameter set has one schema: ``<package>/config/<name>.yaml``, each entry a default with its
descriptor (type, unit, description, bounds, size, choices, read_only; ``rrr3_model.schema``). The
dataclass configs (``RobotParams``, ``PlantConfig``, ``ControllerConfig``, ``ButterflyParams``) load
their defaults from it and check their fields with it; the nodes declare their parameters from the
same entries: ``declare_parameters`` / ``declare_dataclass`` give each a ``ParameterDescriptor``
(its ``ParamSpec``), ``read_parameters`` reads the start-up values once (checked against the specs;
the node then rebuilds the dataclass, which checks again with the same schema), and
``ParameterValidator`` is the ``add_on_set_parameters_callback`` callback: bounds (also
element-wise for arrays, which rclpy does not check), sizes and choices, refused with a clear
reason.

Types: float -> DOUBLE, int -> INTEGER, bool -> BOOL, str -> STRING, tuple/list of floats ->
DOUBLE_ARRAY, of ints -> INTEGER_ARRAY. Names may carry a prefix (``robot.l1``). A list of strings
whose default may be empty (``[]`` has no ROS type) says so in its YAML entry: ``type:
string_array`` (declared with dynamic typing; the validator requires a list of strings).

A node's own settings (those of no core dataclass: timing, timeouts, decimations...) live in its
package's ``config/<node>.yaml`` in the same entry format (``load_node_settings``).
``refuse_undeclared`` turns a mistyped override (``-p Mode:=rac``) into a clear error instead of a
silently ignored parameter. docs/nodes.md's tables and the ``--params-file`` files are generated
from the same schemas (tools/params_schema.py).

Layering: this module lives in rrr3_common, below rrr3_sim, rrr3_control and rrr3_bringup and above
the ROS-free rrr3_model only (its schema module), so each node's package declares it without a
cycle (docs/architecture.md). It needs rcl_interfaces (the descriptor messages) but not rclpy:
``node`` is any rclpy Node.
"""

from __future__ import annotations

import dataclasses
import math
from collections.abc import Callable, Iterable, Mapping, Sequence
from typing import Any

from rcl_interfaces.msg import (
    FloatingPointRange,
    IntegerRange,
    ParameterDescriptor,
    ParameterType,
    SetParametersResult,
)

from rrr3_model.errors import SchemaError
from rrr3_model.schema import ParamSpec, Schema, infer_type, load_schema

from .errors import ParameterSpecError

__all__ = [
    "ParamSpec",
    "declare_parameters",
    "declare_dataclass",
    "read_parameters",
    "ParameterValidator",
    "NodeSettings",
    "load_node_settings",
    "load_specs",
    "declare_settings",
    "refuse_undeclared",
    "ROBOT_SPECS",
]


_ROS_TYPES = {
    "bool": ParameterType.PARAMETER_BOOL, "int": ParameterType.PARAMETER_INTEGER,
    "double": ParameterType.PARAMETER_DOUBLE, "string": ParameterType.PARAMETER_STRING,
    "bool_array": ParameterType.PARAMETER_BOOL_ARRAY,
    "int_array": ParameterType.PARAMETER_INTEGER_ARRAY,
    "double_array": ParameterType.PARAMETER_DOUBLE_ARRAY,
    "string_array": ParameterType.PARAMETER_STRING_ARRAY,
}


def _ros_type(value: Any) -> int:
    ptype = infer_type(value)
    if ptype is None or ptype not in _ROS_TYPES:
        raise ParameterSpecError(f"cannot declare a ROS parameter for the value {value!r} "
                                 "(empty or mixed lists have no ROS type)")
    return _ROS_TYPES[ptype]


def _ros_value(value: Any, ptype: int) -> Any:
    if ptype == ParameterType.PARAMETER_DOUBLE_ARRAY:
        return [float(v) for v in value]
    if ptype == ParameterType.PARAMETER_INTEGER_ARRAY:
        return [int(v) for v in value]
    if isinstance(value, tuple):
        return list(value)
    return value


#: ``ParamSpec.value_type`` values besides '' (the ROS type of the default).
VALUE_TYPES = ("string_array",)
_PLAIN = ParamSpec("")


def _descriptor(name: str, spec: ParamSpec, ptype: int) -> ParameterDescriptor:
    desc = spec.description
    if spec.choices:
        desc += f" (one of: {', '.join(spec.choices)})"
    if spec.value_type == "string_array":  # an empty default has no type: the validator checks it
        return ParameterDescriptor(name=name, description=desc + " (a list of strings)",
                                   read_only=spec.read_only, dynamic_typing=True)
    d = ParameterDescriptor(name=name, type=ptype, description=desc, read_only=spec.read_only)
    if ptype == ParameterType.PARAMETER_DOUBLE and (spec.lo is not None or spec.hi is not None):
        d.floating_point_range = [FloatingPointRange(
            from_value=-math.inf if spec.lo is None else float(spec.lo),
            to_value=math.inf if spec.hi is None else float(spec.hi), step=0.0)]
    elif ptype == ParameterType.PARAMETER_INTEGER and (spec.lo is not None or spec.hi is not None):
        d.integer_range = [IntegerRange(
            from_value=-(2 ** 62) if spec.lo is None else int(spec.lo),
            to_value=2 ** 62 if spec.hi is None else int(spec.hi), step=1)]
    elif spec.lo is not None or spec.hi is not None:
        d.additional_constraints = f"every element in [{spec.lo}, {spec.hi}]"
    return d


def declare_parameters(node, defaults: Mapping[str, Any], specs: Mapping[str, ParamSpec],
                       prefix: str = "") -> list[str]:
    """Declare ``prefix + name`` for every name in ``defaults`` with its spec; returns the full
    names.

    Every default needs a spec (a missing one is a ParameterSpecError: no undocumented parameter).
    """
    names = []
    missing = sorted(set(defaults) - set(specs))
    if missing:
        raise ParameterSpecError(f"no ParamSpec for parameter(s) {missing}")
    for name, value in defaults.items():
        ptype = (ParameterType.PARAMETER_STRING_ARRAY if specs[name].value_type == "string_array"
                 else _ros_type(value))
        full = prefix + name
        node.declare_parameter(full, _ros_value(value, ptype),
                               _descriptor(full, specs[name], ptype))
        names.append(full)
    return names


def _dataclass_defaults(instance: Any, skip: Iterable[str] = ()) -> dict[str, Any]:
    out = {}
    for f in dataclasses.fields(instance):
        if f.name in skip:
            continue
        out[f.name] = getattr(instance, f.name)
    return out


def declare_dataclass(node, instance: Any, specs: Mapping[str, ParamSpec], prefix: str = "",
                      skip: Iterable[str] = ()) -> list[str]:
    """Declare one parameter per field of the dataclass ``instance`` (defaults = its values)."""
    return declare_parameters(node, _dataclass_defaults(instance, skip), specs, prefix)


def read_parameters(node, names: Sequence[str], prefix: str = "",
                    validator: ParameterValidator | None = None) -> dict[str, Any]:
    """Values of the declared parameters ``names`` (full names), keyed without ``prefix``.

    validator: also check the start-up values (overrides bypass the on-set callback, and rclpy
    does not check array bounds); a bad one raises ParameterSpecError naming the parameter.
    """
    out = {}
    for full in names:
        key = full[len(prefix):] if prefix and full.startswith(prefix) else full
        value = node.get_parameter(full).value
        if validator is not None and validator.specs.get(full, _PLAIN).value_type == "string_array":
            value = () if value is None else tuple(value)  # -p name:=[] leaves it unset
        if validator is not None:
            why = validator.reason(full, value)
            if why:
                raise ParameterSpecError(f"bad parameter {why}")
        out[key] = value
    return out


class ParameterValidator:
    """On-set callback: bounds (element-wise for arrays) and choices of every spec'd parameter.

    specs: full parameter name -> ParamSpec; extra: optional callables (params) -> reason or None,
    run after the generic checks (e.g. the controller's mode check).
    """

    def __init__(self, specs: Mapping[str, ParamSpec],
                 extra: Sequence[Callable[[list], str | None]] = ()):
        self.specs = dict(specs)
        self.extra = list(extra)

    def reason(self, name: str, value: Any) -> str | None:
        """Why ``value`` is not acceptable for ``name`` (None if it is; ParamSpec.reason)."""
        spec = self.specs.get(name)
        return None if spec is None else spec.reason(name, value)

    def __call__(self, params: list) -> SetParametersResult:
        for p in params:
            why = self.reason(p.name, p.value)
            if why:
                return SetParametersResult(successful=False, reason=why)
        for check in self.extra:
            why = check(params)
            if why:
                return SetParametersResult(successful=False, reason=why)
        return SetParametersResult(successful=True, reason="")


#: Robot geometry and inertia (rrr3_model RobotParams), from rrr3_model/config/robot.yaml:
#: read-only, declared under the prefix 'robot.'.
ROBOT_SPECS: Mapping[str, ParamSpec] = load_schema("rrr3_model", "robot").specs

#: A node's own parameters (defaults and specs) as its packaged YAML gives them.
NodeSettings = Schema


def load_node_settings(package: str, node: str) -> NodeSettings:
    """The own parameters of ``node`` from ``<package>/config/<node>.yaml`` (package data).

    Each top-level key is a parameter entry (rrr3_model.schema: ``default`` and ``description``
    with the unit in brackets; optional ``type``, ``unit``, ``lo``/``hi``, ``size``,
    ``read_only`` (default true), ``choices``). Raises ParameterSpecError naming the file and the
    entry on anything else.
    """
    return load_specs(package, node)


def load_specs(package: str, name: str) -> Schema:
    """The Schema of ``<package>/config/<name>.yaml`` (rrr3_model.schema.load_schema), its errors
    as ParameterSpecError."""
    try:
        return load_schema(package, name)
    except SchemaError as exc:
        raise ParameterSpecError(str(exc)) from None


def refuse_undeclared(node) -> None:
    """Raise ParameterSpecError when ``node`` got an override (``-p name:=value``, a parameter file,
    ``parameter_overrides``) for a parameter it never declared: rclpy would silently ignore it,
    so ``-p Mode:=rac`` would run the default mode. Call it once every parameter is declared."""
    overrides = getattr(node, "_parameter_overrides", None) or {}  # rclpy keeps them there
    unknown = sorted(n for n in overrides if not node.has_parameter(n))
    if unknown:
        declared = sorted(node._parameters) if hasattr(node, "_parameters") else []
        raise ParameterSpecError(
            f"node {node.get_name()!r}: unknown parameter(s) {unknown} (not declared, would be "
            "ignored); "
            f"declared: {', '.join(declared)}")


def declare_settings(node, settings: NodeSettings, prefix: str = "") -> dict[str, Any]:
    """Declare ``settings`` on ``node`` (descriptors), install their validator as the on-set
    callback, refuse undeclared overrides, and return the validated start-up values (keyed
    without ``prefix``). For nodes whose only parameters are their own settings (the batch
    executables); a node with more parameters declares them all, then calls
    ``refuse_undeclared``."""
    names = declare_parameters(node, settings.defaults, settings.specs, prefix)
    validator = ParameterValidator({prefix + k: v for k, v in settings.specs.items()})
    node.add_on_set_parameters_callback(validator)
    refuse_undeclared(node)
    return read_parameters(node, names, prefix, validator)
