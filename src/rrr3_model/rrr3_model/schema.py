"""Parameter schemas: one packaged YAML per parameter set, each entry a default with its descriptor.

The style of generate_parameter_library, kept ROS-free so that the core dataclasses validate with
it (``RobotParams`` here, ``PlantConfig`` in rrr3_sim, ``ControllerConfig`` and ``ButterflyParams``
in rrr3_control) and rrr3_common declares the ROS parameters from it. Each top-level key of
``<package>/config/<name>.yaml`` is a parameter::

    l1:
      type: double            # optional: bool, int, double, string, *_array, mapping
      default: 0.4
      unit: m                 # optional; when given, the description names it as [unit]
      description: "active link length l1 [m] (Appendix A)"
      lo: 1.0e-3              # optional inclusive bounds (every element of an array)
      hi: 10.0
      size: 3                 # optional fixed length of an array
      choices: [a, b]         # optional allowed strings
      read_only: true         # optional, default true

``type`` is inferred from the default when left out (an empty list or a mapping then has no type).
A default must satisfy its own entry. The node's own settings files (``config/<node>.yaml``) use the
same format. Write floats with a dot and an explicit exponent sign (1.0e+6): YAML 1.1 reads 1e6 as a
string.
"""

from __future__ import annotations

import math
from collections.abc import Mapping, Sequence
from dataclasses import dataclass, fields
from importlib import resources
from types import MappingProxyType
from typing import Any

import yaml

from .errors import SchemaError
from .yaml_files import LOADER

__all__ = ["ParamSpec", "Schema", "TYPES", "ENTRY_KEYS", "infer_type", "parse_schema",
           "load_schema", "read_schema", "file_values", "check_fields", "check_value"]

#: Parameter types (generate_parameter_library names); ``mapping`` is no ROS parameter type.
TYPES = ("bool", "int", "double", "string", "bool_array", "int_array", "double_array",
         "string_array", "mapping")
#: Keys an entry may have.
ENTRY_KEYS = ("type", "default", "unit", "description", "lo", "hi", "size", "choices", "read_only")


@dataclass(frozen=True)
class ParamSpec:
    """How one parameter is shown and checked.

    description: what it is, with its unit in brackets; lo, hi: inclusive bounds (numbers, applied
    to every element of an array); read_only: may not change after the node started; choices: the
    allowed strings (empty: any); unit: the unit alone ('' = not given); type: one of TYPES ('' =
    inferred from the default); size: the fixed length of an array (None = any).
    """

    description: str
    lo: float | None = None
    hi: float | None = None
    read_only: bool = True
    choices: tuple[str, ...] = ()
    unit: str = ""
    type: str = ""
    size: int | None = None

    @property
    def value_type(self) -> str:
        """'string_array' for a list of strings whose default may be empty ([] has no ROS type of
        its own: the node declares it with dynamic typing, ``reason`` requires a list of strings,
        unset counts as empty); '' for every other type (the ROS type follows the default's)."""
        return "string_array" if self.type == "string_array" else ""

    def reason(self, name: str, value: Any) -> str | None:
        """Why ``value`` is not acceptable for ``name`` (None if it is): choices, the size, and
        the bounds and finiteness of every number (element-wise for arrays)."""
        if self.type == "string_array":
            if value is None or (isinstance(value, (list, tuple)) and
                                 all(isinstance(v, str) for v in value)):
                return None
            return f"{name}: {value!r} is not a list of strings"
        if self.choices and value not in self.choices:
            return f"{name}: {value!r} is not one of {', '.join(self.choices)}"
        if self.size is not None and isinstance(value, (list, tuple)) and len(value) != self.size:
            return f"{name}: {value!r} must have {self.size} entries, has {len(value)}"
        if self.lo is None and self.hi is None:
            return None
        values = value if isinstance(value, (list, tuple)) else [value]
        for v in values:
            if isinstance(v, (int, float)) and not isinstance(v, bool) and (
                    not math.isfinite(float(v)) or (self.lo is not None and v < self.lo)
                    or (self.hi is not None and v > self.hi)):
                return f"{name}: {value!r} is outside [{self.lo}, {self.hi}]"
        return None


@dataclass(frozen=True)
class Schema:
    """One parameter set as its packaged YAML gives it: ``defaults`` (name -> value, lists as
    tuples) and ``specs`` (name -> ParamSpec), read-only mappings with the same keys in file
    order; ``source``: '<package>/config/<name>.yaml'."""

    source: str
    defaults: Mapping[str, Any]
    specs: Mapping[str, ParamSpec]


def infer_type(value: Any) -> str | None:
    """The TYPES name of ``value`` (None for an empty or mixed list, a mapping, or None)."""
    if isinstance(value, bool):
        return "bool"
    if isinstance(value, int):
        return "int"
    if isinstance(value, float):
        return "double"
    if isinstance(value, str):
        return "string"
    if isinstance(value, (list, tuple)) and value:
        if all(isinstance(v, bool) for v in value):
            return "bool_array"
        if all(isinstance(v, int) and not isinstance(v, bool) for v in value):
            return "int_array"
        if all(isinstance(v, (int, float)) and not isinstance(v, bool) for v in value):
            return "double_array"
        if all(isinstance(v, str) for v in value):
            return "string_array"
    return None


def _fits(value: Any, ptype: str) -> bool:
    if ptype == "mapping":
        return isinstance(value, dict)
    if ptype.endswith("_array"):
        return isinstance(value, (list, tuple)) and (not value or _fits_all(value, ptype[:-6]))
    return _fits_all([value], ptype)


def _fits_all(values: Sequence[Any], ptype: str) -> bool:
    if ptype == "bool":
        return all(isinstance(v, bool) for v in values)
    if ptype == "int":
        return all(isinstance(v, int) and not isinstance(v, bool) for v in values)
    if ptype == "double":
        return all(isinstance(v, (int, float)) and not isinstance(v, bool) for v in values)
    return all(isinstance(v, str) for v in values)


def _number(value: Any, what: str) -> float | None:
    if value is None:
        return None
    if isinstance(value, bool) or not isinstance(value, (int, float)):
        raise SchemaError(f"{what} must be a number, got {value!r} (YAML 1.1 reads 1e6 as a "
                          "string: write 1.0e+6)")
    return value


def _entry(source: str, name: str, entry: Any) -> tuple[Any, ParamSpec]:
    what = f"{source}: {name}"
    if not isinstance(entry, dict) or "default" not in entry or "description" not in entry:
        raise SchemaError(
            f"{what}: needs a mapping with 'default' and 'description', got {entry!r}")
    unknown = sorted(set(entry) - set(ENTRY_KEYS))
    if unknown:
        raise SchemaError(f"{what}: unknown key(s) {unknown}; known: {sorted(ENTRY_KEYS)}")
    choices = entry.get("choices") or ()
    if not isinstance(choices, (list, tuple)) or not all(isinstance(c, str) for c in choices):
        raise SchemaError(f"{what}: choices must be a list of strings, got {choices!r}")
    read_only = entry.get("read_only", True)
    if not isinstance(read_only, bool):
        raise SchemaError(f"{what}: read_only must be true or false, got {read_only!r}")
    default = entry["default"]
    ptype = entry.get("type", "")
    if ptype:
        if ptype not in TYPES:
            raise SchemaError(f"{what}: type {ptype!r} is not one of {', '.join(TYPES)}")
        if not _fits(default, ptype):
            raise SchemaError(f"{what}: the default {default!r} is not of type {ptype}")
    elif infer_type(default) is None:
        raise SchemaError(
            f"{what}: cannot declare a ROS parameter for the value {default!r} "
            "(empty or mixed lists have no ROS type: give 'type')"
        )
    unit = entry.get("unit", "")
    if not isinstance(unit, str) or (unit and f"[{unit}]" not in str(entry["description"])):
        raise SchemaError(f"{what}: unit {unit!r} must be a string the description names as [unit]")
    size = entry.get("size")
    if size is not None and (isinstance(size, bool) or not isinstance(size, int) or size < 1):
        raise SchemaError(f"{what}: size must be a positive integer, got {size!r}")
    spec = ParamSpec(
        str(entry["description"]),
        _number(entry.get("lo"), f"{what}: lo"),
        _number(entry.get("hi"), f"{what}: hi"),
        read_only,
        tuple(choices),
        unit,
        ptype,
        size,
    )
    if ptype == "double" and isinstance(default, int):
        default = float(default)
    elif ptype == "double_array":
        default = [float(v) for v in default]
    why = spec.reason(name, default)
    if why:
        raise SchemaError(f"{source}: the default violates its own spec: {why}")
    return (tuple(default) if isinstance(default, list) else default), spec


def parse_schema(data: Any, source: str) -> Schema:
    """A Schema from parsed YAML ``data`` (see the module docstring); SchemaError naming
    ``source`` and the entry on anything else."""
    if not isinstance(data, dict) or not data:
        raise SchemaError(f"{source}: expected a mapping of parameter entries, got {data!r}")
    defaults: dict[str, Any] = {}
    specs: dict[str, ParamSpec] = {}
    for name, entry in data.items():
        defaults[name], specs[name] = _entry(source, str(name), entry)
    return Schema(source, MappingProxyType(defaults), MappingProxyType(specs))


def load_schema(package: str, name: str) -> Schema:
    """The Schema in ``<package>/config/<name>.yaml`` (package data); SchemaError on failure."""
    return read_schema(resources.files(package).joinpath("config", f"{name}.yaml"), name,
                       f"{package}/config/{name}.yaml")


def read_schema(ref: Any, name: str, source: str) -> Schema:
    """The Schema of the YAML file ``ref`` (a path or a package resource: anything with
    ``read_text``), named ``name`` and cited as ``source`` in errors; SchemaError on failure."""
    try:
        data = yaml.load(ref.read_text(encoding="utf-8"), Loader=LOADER)  # noqa: S506
    except (OSError, yaml.YAMLError) as exc:
        raise SchemaError(f"cannot read the settings of {name!r} ({source}): {exc}") from exc
    return parse_schema(data, source)


def file_values(data: Mapping[str, Any]) -> dict[str, Any]:
    """The values of a parsed parameter file: an entry (a mapping with ``default`` and
    ``description``) gives its default (lists as tuples, as in ``Schema.defaults``), any other
    value is taken as it is (a flat ``name: value`` file)."""
    out = {}
    for name, value in data.items():
        if isinstance(value, dict) and "default" in value and "description" in value:
            value = value["default"]
            value = tuple(value) if isinstance(value, list) else value
        out[name] = value
    return out


def check_fields(instance: Any, schema: Schema, error: type[Exception], what: str = "") -> None:
    """Validate every field of the dataclass ``instance`` that ``schema`` describes: its type
    (numbers finite, no bool for a number), its size, bounds and choices. Raises ``error`` with
    ``what`` + a reason naming the field. Fields without an entry are the dataclass's own."""
    for f in fields(instance):
        if f.name in schema.specs:
            check_value(f.name, getattr(instance, f.name), schema, error, what)


def check_value(name: str, value: Any, schema: Schema, error: type[Exception],
                what: str = "") -> None:
    """Validate ``value`` of the parameter ``name`` against its entry in ``schema``: its type
    (numbers finite, no bool for a number), its size, bounds and choices. Raises ``error`` with
    ``what`` + a reason naming the parameter (``check_fields`` for one value)."""
    spec = schema.specs[name]
    ptype = spec.type or infer_type(schema.defaults[name]) or ""
    if ptype and not _fits(value, ptype):
        raise error(f"{what}{name} must be of type {ptype}, got {value!r}")
    if ptype in ("double", "double_array"):
        values = value if isinstance(value, (list, tuple)) else [value]
        if not all(math.isfinite(float(v)) for v in values):
            raise error(f"{what}{name} must be finite, got {value!r}")
    why = spec.reason(name, value)
    if why:
        raise error(f"{what}{why}")
