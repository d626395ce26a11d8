"""ROS 2 parameters declared from the YAML dataclasses (one source of truth), with descriptors.

Each node turns a frozen config dataclass (``RobotParams``, ``PlantConfig``, ``ControllerConfig``,
``ButterflyParams``) into ROS parameters: the dataclass instance loaded from the packaged YAML gives
the defaults and the types, a table of ``ParamSpec`` gives the description (with units), bounds and
whether the parameter is read-only (``ParameterDescriptor``). The node reads the values once
(``read_parameters``) and rebuilds the dataclass from them, so the dataclass's own validation applies
to command-line overrides too. ``ParameterValidator`` is the ``add_on_set_parameters_callback``
callback: it checks bounds (also element-wise for arrays, which rclpy does not check) and choices,
and refuses with a clear reason.

Types: float -> DOUBLE, int -> INTEGER, bool -> BOOL, str -> STRING, tuple/list of floats ->
DOUBLE_ARRAY, of ints -> INTEGER_ARRAY. Names may carry a prefix (``robot.l1``). A list of strings
whose default may be empty (``[]`` has no ROS type) says so in its YAML entry: ``type:
string_array`` (declared with dynamic typing; the validator requires a list of strings).

A node's own settings (those of no core dataclass: timing, timeouts, decimations...) live in its
package's ``config/<node>.yaml``, each entry a default with its descriptor (``load_node_settings``):
the YAML is their one source, as the dataclass YAMLs are for the rest. ``refuse_undeclared`` turns a
mistyped override (``-p Mode:=rac``) into a clear error instead of a silently ignored parameter.

Layering: this module lives in rrr3_common, below rrr3_sim, rrr3_control and rrr3_bringup, so each
node's package declares it in its package.xml without a cycle (docs/architecture.md). It needs
rcl_interfaces (the descriptor messages) but not rclpy: ``node`` is any rclpy Node.
"""

from __future__ import annotations

import dataclasses
import math
from dataclasses import dataclass
from importlib import resources
from types import MappingProxyType
from typing import Any, Callable, Dict, Iterable, List, Mapping, Optional, Sequence, Tuple

import yaml

from rcl_interfaces.msg import (FloatingPointRange, IntegerRange, ParameterDescriptor, ParameterType,
                                SetParametersResult)

from .errors import ParameterSpecError

__all__ = [
    "ParamSpec",
    "declare_parameters",
    "declare_dataclass",
    "read_parameters",
    "ParameterValidator",
    "NodeSettings",
    "load_node_settings",
    "declare_settings",
    "refuse_undeclared",
    "ROBOT_SPECS",
]


@dataclass(frozen=True)
class ParamSpec:
    """How one parameter is shown and checked.

    description: what it is, with its unit in brackets; lo, hi: inclusive bounds (numbers, applied to
    every element of an array); read_only: may not change after the node started; choices: the
    allowed strings (empty: any); value_type: '' (the ROS type follows the default's) or
    'string_array' (a list of strings whose default may be empty, which has no ROS type of its
    own: declared with dynamic typing, the validator then requires a list of strings).
    """

    description: str
    lo: Optional[float] = None
    hi: Optional[float] = None
    read_only: bool = True
    choices: Tuple[str, ...] = ()
    value_type: str = ""


def _ros_type(value: Any) -> int:
    if isinstance(value, bool):
        return ParameterType.PARAMETER_BOOL
    if isinstance(value, int):
        return ParameterType.PARAMETER_INTEGER
    if isinstance(value, float):
        return ParameterType.PARAMETER_DOUBLE
    if isinstance(value, str):
        return ParameterType.PARAMETER_STRING
    if isinstance(value, (list, tuple)) and value:
        if all(isinstance(v, bool) for v in value):
            return ParameterType.PARAMETER_BOOL_ARRAY
        if all(isinstance(v, int) and not isinstance(v, bool) for v in value):
            return ParameterType.PARAMETER_INTEGER_ARRAY
        if all(isinstance(v, (int, float)) and not isinstance(v, bool) for v in value):
            return ParameterType.PARAMETER_DOUBLE_ARRAY
        if all(isinstance(v, str) for v in value):
            return ParameterType.PARAMETER_STRING_ARRAY
    raise ParameterSpecError(f"cannot declare a ROS parameter for the value {value!r} "
                             "(empty or mixed lists have no ROS type)")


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
                       prefix: str = "") -> List[str]:
    """Declare ``prefix + name`` for every name in ``defaults`` with its spec; returns the full names.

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
        node.declare_parameter(full, _ros_value(value, ptype), _descriptor(full, specs[name], ptype))
        names.append(full)
    return names


def _dataclass_defaults(instance: Any, skip: Iterable[str] = ()) -> Dict[str, Any]:
    out = {}
    for f in dataclasses.fields(instance):
        if f.name in skip:
            continue
        out[f.name] = getattr(instance, f.name)
    return out


def declare_dataclass(node, instance: Any, specs: Mapping[str, ParamSpec], prefix: str = "",
                      skip: Iterable[str] = ()) -> List[str]:
    """Declare one parameter per field of the dataclass ``instance`` (defaults = its values)."""
    return declare_parameters(node, _dataclass_defaults(instance, skip), specs, prefix)


def read_parameters(node, names: Sequence[str], prefix: str = "",
                    validator: Optional["ParameterValidator"] = None) -> Dict[str, Any]:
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
                 extra: Sequence[Callable[[list], Optional[str]]] = ()):
        self.specs = dict(specs)
        self.extra = list(extra)

    def reason(self, name: str, value: Any) -> Optional[str]:
        """Why ``value`` is not acceptable for ``name`` (None if it is)."""
        spec = self.specs.get(name)
        if spec is None:
            return None
        if spec.value_type == "string_array":
            if value is None or (isinstance(value, (list, tuple)) and
                                 all(isinstance(v, str) for v in value)):
                return None
            return f"{name}: {value!r} is not a list of strings"
        if spec.choices and value not in spec.choices:
            return f"{name}: {value!r} is not one of {', '.join(spec.choices)}"
        if spec.lo is None and spec.hi is None:
            return None
        values = value if isinstance(value, (list, tuple)) else [value]
        for v in values:
            if isinstance(v, (int, float)) and not isinstance(v, bool):
                if not math.isfinite(float(v)) or (spec.lo is not None and v < spec.lo) or \
                        (spec.hi is not None and v > spec.hi):
                    return f"{name}: {value!r} is outside [{spec.lo}, {spec.hi}]"
        return None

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


#: Robot geometry and inertia (rrr3_model RobotParams): read-only, declared under the prefix 'robot.'.
ROBOT_SPECS: Dict[str, ParamSpec] = {
    "l1": ParamSpec("active link length l1 [m] (Appendix A)", 1e-3, 10.0),
    "l2": ParamSpec("passive link length l2 [m] (Appendix A)", 1e-3, 10.0),
    "l3": ParamSpec("platform centre to platform joint l3 [m] (Appendix A)", 1e-3, 10.0),
    "base_x": ParamSpec("motor x positions x_oi [m] (A.9)", -10.0, 10.0),
    "base_y": ParamSpec("motor y positions y_oi [m] (A.10)", -10.0, 10.0),
    "platform_joint_offsets": ParamSpec("platform joint offsets phi_i - phi [rad] (A.6-A.8)", -7.0, 7.0),
    "active_link_mass": ParamSpec("active link masses m1..m3 [kg]", 1e-6, 1e3),
    "active_link_inertia": ParamSpec("active link inertias I1..I3 [kg m^2]", 1e-9, 1e3),
    "passive_link_mass": ParamSpec("passive link masses m4..m6 [kg]", 1e-6, 1e3),
    "passive_link_inertia": ParamSpec("passive link inertias I4..I6 [kg m^2]", 1e-9, 1e3),
    "platform_mass": ParamSpec("platform mass m7 [kg]", 1e-6, 1e3),
    "platform_inertia": ParamSpec("platform inertia I7 [kg m^2]", 1e-9, 1e3),
    "inertia_reference_active": ParamSpec("reference point of the printed active link inertias [-]",
                                          choices=("centroidal", "proximal")),
    "inertia_reference_passive": ParamSpec("reference point of the printed passive link inertias [-]",
                                           choices=("centroidal", "proximal")),
    "gravity": ParamSpec("gravity in the plane of motion [m/s^2] (0, 0: horizontal)", -100.0, 100.0),
    "working_modes": ParamSpec("working mode sign per leg in A.1 [-] (+1 or -1)", -1, 1),
    "home_pose": ParamSpec("butterfly centre (x_p0 [m], y_p0 [m], phi_0 [rad])", -10.0, 10.0),
}


@dataclass(frozen=True)
class NodeSettings:
    """A node's own parameters as its packaged YAML gives them: ``defaults`` (name -> value) and
    ``specs`` (name -> ParamSpec), both read-only mappings with the same keys; ``source``: the file."""

    source: str
    defaults: Mapping[str, Any]
    specs: Mapping[str, ParamSpec]


_ENTRY_KEYS = {"default", "description", "lo", "hi", "read_only", "choices", "type"}


def _number(value: Any, what: str) -> Optional[float]:
    if value is None:
        return None
    if isinstance(value, bool) or not isinstance(value, (int, float)):
        raise ParameterSpecError(f"{what} must be a number, got {value!r} (YAML 1.1 reads 1e6 as a "
                                 "string: write 1.0e+6)")
    return value


def load_node_settings(package: str, node: str) -> NodeSettings:
    """The own parameters of ``node`` from ``<package>/config/<node>.yaml`` (package data).

    Each top-level key is a parameter: a mapping with ``default`` and ``description`` (unit in
    brackets), optional ``lo``/``hi`` (inclusive bounds), ``read_only`` (default true) and
    ``choices`` (allowed strings). The default must satisfy its own spec. Raises
    ParameterSpecError naming the file and the entry on anything else.
    """
    ref = resources.files(package).joinpath("config", f"{node}.yaml")
    source = f"{package}/config/{node}.yaml"
    try:
        data = yaml.safe_load(ref.read_text(encoding="utf-8"))
    except (OSError, yaml.YAMLError) as exc:
        raise ParameterSpecError(f"cannot read the settings of {node!r} ({source}): {exc}") from exc
    if not isinstance(data, dict) or not data:
        raise ParameterSpecError(f"{source}: expected a mapping of parameter entries, got {data!r}")
    defaults: Dict[str, Any] = {}
    specs: Dict[str, ParamSpec] = {}
    for name, entry in data.items():
        what = f"{source}: {name}"
        if not isinstance(entry, dict) or "default" not in entry or "description" not in entry:
            raise ParameterSpecError(f"{what}: needs a mapping with 'default' and 'description', got {entry!r}")
        unknown = sorted(set(entry) - _ENTRY_KEYS)
        if unknown:
            raise ParameterSpecError(f"{what}: unknown key(s) {unknown}; known: {sorted(_ENTRY_KEYS)}")
        choices = entry.get("choices") or ()
        if not isinstance(choices, (list, tuple)) or not all(isinstance(c, str) for c in choices):
            raise ParameterSpecError(f"{what}: choices must be a list of strings, got {choices!r}")
        read_only = entry.get("read_only", True)
        if not isinstance(read_only, bool):
            raise ParameterSpecError(f"{what}: read_only must be true or false, got {read_only!r}")
        value_type = entry.get("type", "")
        if value_type not in ("", *VALUE_TYPES):
            raise ParameterSpecError(f"{what}: type must be one of {list(VALUE_TYPES)}, got "
                                     f"{value_type!r}")
        spec = ParamSpec(str(entry["description"]), _number(entry.get("lo"), f"{what}: lo"),
                         _number(entry.get("hi"), f"{what}: hi"), read_only, tuple(choices),
                         value_type)
        default = entry["default"]
        try:
            if not value_type:
                _ros_type(default)
            elif not isinstance(default, list):
                raise ParameterSpecError(f"the default of a {value_type} must be a list, got "
                                         f"{default!r}")
        except ParameterSpecError as exc:
            raise ParameterSpecError(f"{what}: {exc}") from None
        why = ParameterValidator({name: spec}).reason(name, default)
        if why:
            raise ParameterSpecError(f"{source}: the default violates its own spec: {why}")
        defaults[name] = tuple(default) if isinstance(default, list) else default
        specs[name] = spec
    return NodeSettings(source, MappingProxyType(defaults), MappingProxyType(specs))


def refuse_undeclared(node) -> None:
    """Raise ParameterSpecError when ``node`` got an override (``-p name:=value``, a parameter file,
    ``parameter_overrides``) for a parameter it never declared: rclpy would silently ignore it,
    so ``-p Mode:=rac`` would run the default mode. Call it once every parameter is declared."""
    overrides = getattr(node, "_parameter_overrides", None) or {}  # rclpy keeps them there
    unknown = sorted(n for n in overrides if not node.has_parameter(n))
    if unknown:
        declared = sorted(node._parameters) if hasattr(node, "_parameters") else []
        raise ParameterSpecError(
            f"node {node.get_name()!r}: unknown parameter(s) {unknown} (not declared, would be ignored); "
            f"declared: {', '.join(declared)}")


def declare_settings(node, settings: NodeSettings, prefix: str = "") -> Dict[str, Any]:
    """Declare ``settings`` on ``node`` (descriptors), install their validator as the on-set
    callback, refuse undeclared overrides, and return the validated start-up values (keyed
    without ``prefix``). For nodes whose only parameters are their own settings (the batch
    executables); a node with more parameters declares them all, then calls ``refuse_undeclared``."""
    names = declare_parameters(node, settings.defaults, settings.specs, prefix)
    validator = ParameterValidator({prefix + k: v for k, v in settings.specs.items()})
    node.add_on_set_parameters_callback(validator)
    refuse_undeclared(node)
    return read_parameters(node, names, prefix, validator)
