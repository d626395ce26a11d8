"""rrr3_model.schema: the entry format, its errors, and the dataclass field checks derived from it
(RobotParams here; PlantConfig, ControllerConfig, ButterflyParams: tests/test_params_schema.py)."""
from __future__ import annotations

import dataclasses
import math

import pytest

from rrr3_model.errors import ParameterError, SchemaError
from rrr3_model.params import load_robot_params, robot_schema
from rrr3_model.schema import ParamSpec, check_fields, file_values, infer_type, parse_schema


def test_an_entry_with_every_key_parses():
    s = parse_schema({"gain": {"type": "double_array", "default": [1, 2, 3], "unit": "1/s",
                               "description": "a gain [1/s]", "lo": 0.0, "hi": 10.0, "size": 3,
                               "read_only": False}}, "probe.yaml")
    assert (s.defaults["gain"] == (1.0, 2.0, 3.0)
            and all(type(v) is float for v in s.defaults["gain"]))
    assert (s.specs["gain"] == ParamSpec("a gain [1/s]", 0.0, 10.0, False, (), "1/s",
                                         "double_array", 3))
    assert s.source == "probe.yaml"


@pytest.mark.parametrize("entry, match", [
    ({"type": "double", "default": "x", "description": "d [-]"}, "not of type double"),
    ({"type": "float", "default": 1.0, "description": "d [-]"}, "type 'float' is not one of"),
    ({"default": [], "description": "d [-]"}, "no ROS type: give 'type'"),
    ({"default": 1.0, "unit": "m", "description": "d [s]"}, r"names as \[unit\]"),
    ({"type": "double_array", "default": [1.0], "size": 3, "description": "d [-]"},
     "must have 3 entries"),
    ({"type": "double_array", "default": [1.0], "size": 0, "description": "d [-]"}, "size must be"),
    ({"default": 1.0, "description": "d [-]", "hi": 0.5}, "violates its own spec"),
])
def test_a_bad_entry_is_refused_naming_file_and_entry(entry, match):
    with pytest.raises(SchemaError, match=match) as info:
        parse_schema({"p": entry}, "probe.yaml")
    assert "probe.yaml" in str(info.value)


def test_an_empty_typed_array_and_a_mapping_need_their_type():
    s = parse_schema({"pose": {"type": "double_array", "default": [], "description": "p [m]"},
                      "cfg": {"type": "mapping", "default": {"model": "none"},
                              "description": "c [-]"}},
                     "probe.yaml")
    assert s.defaults["pose"] == () and s.defaults["cfg"] == {"model": "none"}
    assert (infer_type({"a": 1}) is None and infer_type(()) is None
            and infer_type((1, 2.5)) == "double_array")


def test_file_values_reads_entries_and_flat_values():
    assert file_values({"a": {"default": [1, 2], "description": "x"}, "b": 3,
                        "c": {"model": "none"}}) == \
        {"a": (1, 2), "b": 3, "c": {"model": "none"}}


def test_every_robot_field_has_an_entry_with_a_unit_and_the_defaults_pass():
    robot = load_robot_params()
    names = [f.name for f in dataclasses.fields(robot)]
    assert list(robot_schema().specs) == names
    assert all(s.type and "[" in s.description for s in robot_schema().specs.values())
    check_fields(robot, robot_schema(), ParameterError)


@pytest.mark.parametrize("override, match", [
    ({"l1": 20.0}, r"l1: 20.0 is outside \[0.001, 10.0\]"),
    ({"l2": math.nan}, "l2 must be finite"),
    ({"l3": True}, "l3 must be of type double"),
    ({"platform_mass": -1.0}, "platform_mass"),
    ({"base_x": (0.0, 1.0)}, "base_x must have 3 entries"),
    ({"gravity": (0.0, 0.0, 1.0)}, "gravity: .* must have 2 entries"),
    ({"inertia_reference_active": "distal"}, "inertia_reference_active: 'distal' is not one of"),
    ({"working_modes": (1, 0, 1)}, r"working_modes must be \+1 or -1"),
])
def test_robot_params_are_checked_by_the_schema_naming_the_field(override, match):
    with pytest.raises(ParameterError, match=match):
        load_robot_params(**override)
