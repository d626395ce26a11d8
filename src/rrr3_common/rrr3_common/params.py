"""ROS 2 parameters declared from the one parameter schema (the packaged YAML), with descriptors.

Every parameter set has one schema: ``<package>/config/<name>.yaml``, each entry a default with its
descriptor (type, unit, description, bounds, size, choices, read_only; ``rrr3_model.schema``). The
dataclass configs (``RobotParams``, ``PlantConfig``, ``ControllerConfig``, ``ButterflyParams``) load
their defaults from it and check their fields with it; the nodes declare their parameters from the
same entries, each through one ``NodeParameters`` (the one settings path of every node: declare,
validate, read): its groups are declared with a ``ParameterDescriptor`` each (its ``ParamSpec``:
``declare_parameters`` / ``declare_dataclass``), one ``ParameterValidator`` is the
``add_on_set_parameters_callback`` callback (bounds, also element-wise for arrays, which rclpy
does not check, sizes and choices, refused with a clear reason; a core may add its own check of
one parameter, e.g. the controller's mode), an undeclared override is refused, and each group's
start-up values are read once (checked against the same specs; the node then rebuilds the
dataclass, which checks again with the same schema). ``declare_settings`` is that path for a node
whose only parameters are its own settings.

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
    "NodeParameters",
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
            validator.require(full, value)
        out[key] = value
    return out


#: A core's own check of one parameter's value: raises one of its errors for a bad value.
CoreCheck = Callable[[Any], Any]


class ParameterValidator:
    """On-set callback: bounds (element-wise for arrays) and choices of every spec'd parameter.

    specs: full parameter name -> ParamSpec; extra: optional callables (params) -> reason or None,
    run after the per-parameter checks. ``add_check`` gives one parameter a core's own check,
    run before its spec's (e.g. the controller's mode: the registry's wording, with the valid
    modes).
    """

    def __init__(self, specs: Mapping[str, ParamSpec],
                 extra: Sequence[Callable[[list], str | None]] = ()):
        self.specs = dict(specs)
        self.extra = list(extra)
        self.checks: dict[str, tuple[CoreCheck, tuple[type[BaseException], ...]]] = {}

    def add_check(self, name: str, check: CoreCheck,
                  errors: tuple[type[BaseException], ...]) -> None:
        """Check ``name``'s values with ``check(value)`` too, which raises one of ``errors`` for a
        bad one: at start-up that error itself (``require``), on a set its message as the reason."""
        self.checks[name] = (check, tuple(errors))

    def reason(self, name: str, value: Any) -> str | None:
        """Why ``value`` is not acceptable for ``name`` (None if it is): the core's check (its
        message), then ParamSpec.reason."""
        if name in self.checks:
            check, errors = self.checks[name]
            try:
                check(value)
            except errors as exc:
                return str(exc)
        spec = self.specs.get(name)
        return None if spec is None else spec.reason(name, value)

    def require(self, name: str, value: Any) -> None:
        """Raise if ``value`` is not acceptable for ``name``: the core's check raises its own
        error, the spec's refusal is a ParameterSpecError ``bad parameter <reason>``."""
        if name in self.checks:
            self.checks[name][0](value)
        spec = self.specs.get(name)
        why = None if spec is None else spec.reason(name, value)
        if why:
            raise ParameterSpecError(f"bad parameter {why}")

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


class NodeParameters:
    """A node's one settings path: declare its parameters from their schemas (descriptors), check
    them with one validator, refuse undeclared overrides, read the validated start-up values.

        params = NodeParameters(node)
        params.declare_dataclass("robot", load_robot_params(), ROBOT_SPECS, prefix="robot.")
        params.declare_schema("own", load_node_settings("rrr3_control", "controller_node"))
        params.add_check("mode", check_mode, (ControlError,))    # a core's own check, optional
        params.start()                 # the validator as on-set callback; undeclared: refused
        robot = RobotParams(**params.read("robot"))              # keyed without the prefix

    Each ``declare*`` call makes a group (its names, its prefix) and adds its specs to the one
    validator; ``read(group)`` checks every start-up value (overrides bypass the on-set callback,
    and rclpy does not check array bounds): a bad one raises ParameterSpecError naming it, or the
    core check's own error. A group may be read before ``start`` (a later group's defaults may
    follow from it: the simulator's initial pose from the robot's home pose); ``start`` comes
    once every parameter is declared. ``validator`` is the on-set callback ``start`` installs.
    """

    def __init__(self, node: Any) -> None:
        self.node = node
        self.validator = ParameterValidator({})
        self._groups: dict[str, tuple[list[str], str]] = {}
        self.started = False

    def declare(self, group: str, defaults: Mapping[str, Any], specs: Mapping[str, ParamSpec],
                prefix: str = "") -> list[str]:
        """Declare ``prefix + name`` for every name of ``defaults`` with its spec (descriptors,
        ``declare_parameters``) as the group ``group``; returns the full names."""
        if group in self._groups:
            raise ParameterSpecError(f"parameter group {group!r} is declared already")
        if self.started:
            raise ParameterSpecError(f"parameter group {group!r} declared after start(): "
                                     "declare every parameter first")
        names = declare_parameters(self.node, defaults, specs, prefix)
        self.validator.specs.update({prefix + k: specs[k] for k in defaults})
        self._groups[group] = (names, prefix)
        return names

    def declare_dataclass(self, group: str, instance: Any, specs: Mapping[str, ParamSpec],
                          prefix: str = "", skip: Iterable[str] = ()) -> list[str]:
        """``declare`` with one parameter per field of the dataclass ``instance`` (its values the
        defaults)."""
        return self.declare(group, _dataclass_defaults(instance, skip), specs, prefix)

    def declare_schema(self, group: str, schema: Schema, prefix: str = "") -> list[str]:
        """``declare`` with the defaults and specs of ``schema`` (a node's own settings:
        ``load_node_settings``)."""
        return self.declare(group, schema.defaults, schema.specs, prefix)

    def add_check(self, name: str, check: CoreCheck,
                  errors: tuple[type[BaseException], ...]) -> None:
        """Check the values of the declared parameter ``name`` (full name) with a core's own
        ``check(value)`` too, before its spec (ParameterValidator.add_check)."""
        self.validator.add_check(name, check, errors)

    def start(self) -> None:
        """Once every parameter is declared: install the validator as the on-set callback and
        refuse an override of an undeclared name (``refuse_undeclared``)."""
        if self.started:
            return
        self.started = True
        self.node.add_on_set_parameters_callback(self.validator)
        refuse_undeclared(self.node)

    def read(self, group: str) -> dict[str, Any]:
        """The validated start-up values of ``group``, keyed without its prefix."""
        try:
            names, prefix = self._groups[group]
        except KeyError:
            raise ParameterSpecError(f"no parameter group {group!r} declared "
                                     f"(declared: {', '.join(self._groups)})") from None
        return read_parameters(self.node, names, prefix, self.validator)


def declare_settings(node, settings: NodeSettings, prefix: str = "") -> dict[str, Any]:
    """Declare ``settings`` on ``node`` (descriptors), install their validator as the on-set
    callback, refuse undeclared overrides, and return the validated start-up values (keyed
    without ``prefix``): ``NodeParameters`` for a node whose only parameters are its own settings
    (the batch executables)."""
    params = NodeParameters(node)
    params.declare_schema("settings", settings, prefix)
    params.start()
    return params.read("settings")
