"""rrr3_common.params on a real rclpy node (private Context): declaration from a frozen dataclass,
descriptors (type, description, bounds, read-only), start-up and on-set validation."""
from __future__ import annotations

import dataclasses
import math
import sys
from dataclasses import dataclass
from typing import Any

import pytest
import rclpy
from rcl_interfaces.msg import ParameterType
from rclpy.node import Node
from rclpy.parameter import Parameter

from rrr3_common.errors import CommonError, ParameterSpecError
from rrr3_common.params import (
    ROBOT_SPECS,
    ParameterValidator,
    ParamSpec,
    declare_dataclass,
    declare_parameters,
    load_node_settings,
    read_parameters,
    refuse_undeclared,
)


@dataclass(frozen=True)
class Example:
    """A settings dataclass of every supported field type."""

    gain: float = 2.5
    count: int = 4
    enabled: bool = True
    law: str = "rac"
    limits: tuple[float, ...] = (1.0, 2.0, 3.0)
    modes: tuple[int, ...] = (1, -1, 1)


SPECS = {
    "gain": ParamSpec("a gain [1/s]", 0.0, 10.0, read_only=False),
    "count": ParamSpec("a count [-]", 1, 100),
    "enabled": ParamSpec("a switch [-]"),
    "law": ParamSpec("a law [-]", choices=("rac", "flrac"), read_only=False),
    "limits": ParamSpec("limits [N m]", 0.0, 5.0, read_only=False),
    "modes": ParamSpec("signs [-]", -1, 1),
}


@pytest.fixture
def make_node():
    ctx = rclpy.Context()
    rclpy.init(context=ctx)
    nodes = []

    def make(name="params_probe", overrides=()):
        n = Node(name, context=ctx, use_global_arguments=False,
                 parameter_overrides=[Parameter(k, value=v) for k, v in overrides])
        nodes.append(n)
        return n

    yield make
    for n in nodes:
        n.destroy_node()
    rclpy.try_shutdown(context=ctx)


def test_dataclass_fields_become_typed_parameters_with_descriptors(make_node):
    node = make_node()
    names = declare_dataclass(node, Example(), SPECS, prefix="ex.")
    assert names == [f"ex.{f}" for f in ("gain", "count", "enabled", "law", "limits", "modes")]
    d = {n: node.describe_parameter(n) for n in names}
    assert [d[n].type for n in names] == [
        ParameterType.PARAMETER_DOUBLE, ParameterType.PARAMETER_INTEGER,
        ParameterType.PARAMETER_BOOL,
        ParameterType.PARAMETER_STRING, ParameterType.PARAMETER_DOUBLE_ARRAY,
        ParameterType.PARAMETER_INTEGER_ARRAY]
    r = d["ex.gain"].floating_point_range[0]
    assert (r.from_value, r.to_value) == (0.0, 10.0) and not d["ex.gain"].read_only
    r = d["ex.count"].integer_range[0]
    assert (r.from_value, r.to_value) == (1, 100) and d["ex.count"].read_only
    assert "one of: rac, flrac" in d["ex.law"].description
    assert d["ex.limits"].additional_constraints == "every element in [0.0, 5.0]"
    values = read_parameters(node, names, "ex.")
    fields: dict[str, Any] = {k: tuple(v) if isinstance(v, list) else v for k, v in values.items()}
    assert Example(**fields) == Example()


def test_read_only_and_bounds_are_enforced_on_set(make_node):
    node = make_node()
    names = declare_dataclass(node, Example(), SPECS)
    validator = ParameterValidator(SPECS)
    node.add_on_set_parameters_callback(validator)
    assert not node.set_parameters([Parameter("count", value=5)])[0].successful  # read-only
    # FloatingPointRange
    assert not node.set_parameters([Parameter("gain", value=11.0)])[0].successful
    res = node.set_parameters([Parameter("limits", value=[1.0, 6.0, 1.0])])[0]  # element-wise: ours
    assert not res.successful and "limits" in res.reason and "outside [0.0, 5.0]" in res.reason
    res = node.set_parameters([Parameter("law", value="pid")])[0]
    assert not res.successful and "not one of rac, flrac" in res.reason
    assert node.set_parameters([Parameter("gain", value=7.0)])[0].successful
    assert node.set_parameters([Parameter("limits", value=[0.0, 5.0, 2.0])])[0].successful
    assert read_parameters(node, names, "", validator)["limits"] == [0.0, 5.0, 2.0]


def test_extra_checks_run_after_the_generic_ones(make_node):
    node = make_node()
    declare_dataclass(node, Example(), SPECS)
    seen = []

    def no_flrac_with_low_gain(params):
        seen.append([p.name for p in params])
        if any(p.name == "law" and p.value == "flrac" for p in params):
            return "flrac refused by the extra check"
        return None

    node.add_on_set_parameters_callback(ParameterValidator(SPECS, extra=[no_flrac_with_low_gain]))
    res = node.set_parameters([Parameter("law", value="flrac")])[0]
    assert not res.successful and res.reason == "flrac refused by the extra check"
    assert not node.set_parameters([Parameter("gain", value=-1.0)])[0].successful
    assert seen == [["law"]]  # the generic bound check refused the gain before the extra check ran


def test_start_up_overrides_outside_the_bounds_raise_naming_the_parameter(make_node):
    node = make_node(overrides=[("limits", [1.0, 2.0, math.inf])])
    names = declare_dataclass(node, Example(), SPECS)
    with pytest.raises(ParameterSpecError, match=r"limits: .* is outside \[0.0, 5.0\]"):
        read_parameters(node, names, "", ParameterValidator(SPECS))
    assert (issubclass(ParameterSpecError, CommonError)
            and issubclass(ParameterSpecError, ValueError))


def test_a_field_without_spec_or_without_a_ros_type_is_refused(make_node):
    node = make_node()
    with pytest.raises(ParameterSpecError, match=r"no ParamSpec for parameter\(s\) \['modes'\]"):
        declare_dataclass(node, Example(), {k: v for k, v in SPECS.items() if k != "modes"})
    with pytest.raises(ParameterSpecError, match="no ROS type"):
        declare_parameters(node, {"mixed": (1.0, "a")}, {"mixed": ParamSpec("mixed [-]")})
    with pytest.raises(ParameterSpecError, match="no ROS type"):
        declare_parameters(node, {"empty": ()}, {"empty": ParamSpec("empty [-]")})


def test_robot_specs_cover_every_robot_field_with_a_unit():
    from rrr3_model.params import load_robot_params

    robot = load_robot_params()
    defaults = {f.name: getattr(robot, f.name) for f in dataclasses.fields(robot)}
    assert set(defaults) == set(ROBOT_SPECS)
    assert all("[" in s.description and s.read_only for s in ROBOT_SPECS.values())
    for name, value in defaults.items():  # the paper's values satisfy their own bounds
        assert ParameterValidator(ROBOT_SPECS).reason(name, value) is None, name


# ----------------------------------------------------------------- node settings from packaged YAML
#: Every node settings file of the workspace: (package, node).
NODE_SETTINGS = [("rrr3_sim", "simulator_node"), ("rrr3_control", "controller_node"),
                 ("rrr3_control", "trajectory_node"), ("rrr3_bringup", "cell"),
                 ("rrr3_recording", "recorder"), ("rrr3_bringup", "report"),
                 ("rrr3_bringup", "reproduce")]


@pytest.mark.parametrize("package, node", NODE_SETTINGS)
def test_each_packaged_node_settings_file_loads_with_units_and_smoke_test(package, node):
    s = load_node_settings(package, node)
    assert set(s.defaults) == set(s.specs) and s.source == f"{package}/config/{node}.yaml"
    assert all("[" in spec.description
               for spec in s.specs.values()), "every description names a unit"
    assert s.defaults["smoke_test"] is False  # the executables contract's parameter, declared
    with pytest.raises(TypeError):
        s.defaults["smoke_test"] = True  # type: ignore[index]  # read-only views


def _settings_package(tmp_path, monkeypatch, text: str) -> str:
    pkg = tmp_path / "probe_settings_pkg"
    (pkg / "config").mkdir(parents=True)
    (pkg / "__init__.py").write_text("")
    (pkg / "config" / "probe.yaml").write_text(text)
    monkeypatch.syspath_prepend(str(tmp_path))
    sys.modules.pop("probe_settings_pkg", None)
    return "probe_settings_pkg"


def test_node_settings_become_declared_parameters_with_their_descriptors(tmp_path, monkeypatch,
                                                                         make_node):
    pkg = _settings_package(tmp_path, monkeypatch, """
rate:
  default: 2.5
  description: "a rate [1/s]"
  lo: 0.0
  hi: 1.0e+3
  read_only: false
law:
  default: rac
  description: "a law [-]"
  choices: [rac, flrac]
""")
    s = load_node_settings(pkg, "probe")
    assert dict(s.defaults) == {"rate": 2.5, "law": "rac"}
    assert s.specs["rate"] == ParamSpec("a rate [1/s]", 0.0, 1e3, False, ())
    assert s.specs["law"].read_only and s.specs["law"].choices == ("rac", "flrac")
    node = make_node()
    names = declare_parameters(node, s.defaults, s.specs)
    d = node.describe_parameter("rate")
    assert d.floating_point_range[0].to_value == 1e3 and not d.read_only
    assert read_parameters(node, names) == {"rate": 2.5, "law": "rac"}


@pytest.mark.parametrize("text, match", [
    ("rate: 2.0\n", "needs a mapping with 'default' and 'description'"),
    ("rate: {default: 2.0}\n", "needs a mapping"),
    ("rate: {default: 2.0, description: 'r [1/s]', low: 0.0}\n", r"unknown key\(s\) \['low'\]"),
    ("rate: {default: 2.0, description: 'r [1/s]', hi: 1e6}\n", "must be a number.*1e6"),
    ("rate: {default: 2.0, description: 'r [1/s]', hi: 1.0}\n", "violates its own spec.*outside"),
    ("law: {default: pid, description: 'l [-]', choices: [rac]}\n",
     "violates its own spec.*not one of"),
    ("law: {default: [], description: 'l [-]'}\n", "no ROS type"),
    ("law: {default: rac, description: 'l [-]', read_only: 1}\n", "read_only must be"),
    ("[1, 2]\n", "expected a mapping"),
])
def test_a_malformed_settings_file_is_refused_naming_file_and_entry(tmp_path, monkeypatch, text,
                                                                    match):
    pkg = _settings_package(tmp_path, monkeypatch, text)
    with pytest.raises(ParameterSpecError, match=match) as info:
        load_node_settings(pkg, "probe")
    assert "probe_settings_pkg/config/probe.yaml" in str(info.value)
    with pytest.raises(ParameterSpecError, match="cannot read the settings"):
        load_node_settings(pkg, "no_such_node")


def test_an_override_of_an_undeclared_parameter_is_refused(make_node):
    node = make_node(overrides=[("Gain", 3.0), ("gain", 3.0)])
    declare_dataclass(node, Example(), SPECS)
    with pytest.raises(ParameterSpecError,
                       match=r"unknown parameter\(s\) \['Gain'\].*declared: .*gain"):
        refuse_undeclared(node)
    ok = make_node("params_probe_ok", overrides=[("gain", 3.0)])
    declare_dataclass(ok, Example(), SPECS)
    refuse_undeclared(ok)  # every override declared (and use_sim_time, rclpy's own): no error
    assert ok.get_parameter("gain").value == 3.0


# ------------------------------------------------------------------ NodeParameters: the one path
def test_node_parameters_declare_validate_refuse_and_read_in_groups(make_node):
    from rrr3_common.params import NodeParameters

    node = make_node(overrides=[("ex.gain", 3.0), ("rate", 4.0)])
    params = NodeParameters(node)
    names = params.declare_dataclass("example", Example(), SPECS, prefix="ex.")
    assert names == [f"ex.{f}" for f in ("gain", "count", "enabled", "law", "limits", "modes")]
    assert node.describe_parameter("ex.gain").floating_point_range[0].to_value == 10.0
    assert params.read("example")["gain"] == 3.0  # a group can be read before start()
    rate = ParamSpec("a rate [1/s]", 0.0, 5.0, read_only=False)
    params.declare("own", {"rate": 2.0}, {"rate": rate})
    params.start()
    assert params.read("own") == {"rate": 4.0}
    assert set(params.validator.specs) == {*names, "rate"}
    res = node.set_parameters([Parameter("rate", value=6.0)])[0]   # the one validator is installed
    assert not res.successful and "rate" in res.reason
    res = node.set_parameters([Parameter("ex.limits", value=[1.0, 6.0, 1.0])])[0]
    assert not res.successful and "outside [0.0, 5.0]" in res.reason
    assert node.set_parameters([Parameter("rate", value=1.0)])[0].successful
    with pytest.raises(ParameterSpecError, match="declared already"):
        params.declare("own", {}, {})
    with pytest.raises(ParameterSpecError, match="after start"):
        params.declare("late", {"late": 1.0}, {"late": ParamSpec("late [-]")})
    with pytest.raises(ParameterSpecError,
                       match=r"no parameter group 'nope' declared \(declared: example, own\)"):
        params.read("nope")


def test_node_parameters_refuse_an_undeclared_override_and_a_bad_start_up_value(make_node):
    from rrr3_common.params import NodeParameters

    params = NodeParameters(make_node(overrides=[("Gain", 3.0)]))
    params.declare_dataclass("example", Example(), SPECS)
    with pytest.raises(ParameterSpecError, match=r"unknown parameter\(s\) \['Gain'\]"):
        params.start()
    params = NodeParameters(make_node("params_probe_bad", overrides=[("limits", [1.0, 9.0, 1.0])]))
    params.declare_dataclass("example", Example(), SPECS)
    params.start()
    with pytest.raises(ParameterSpecError,
                       match=r"bad parameter limits: .* is outside \[0.0, 5.0\]"):
        params.read("example")


class _LawError(CommonError, KeyError):
    def __str__(self) -> str:
        return str(self.args[0])


def _check_law(value):
    if value not in ("rac", "flrac"):
        raise _LawError(f"unknown law {value!r}; valid laws: flrac, rac")


def test_a_core_check_runs_before_the_spec_with_its_own_error_and_wording(make_node):
    from rrr3_common.params import NodeParameters

    params = NodeParameters(make_node(overrides=[("law", "pid")]))
    params.declare_dataclass("example", Example(), SPECS)
    params.add_check("law", _check_law, (_LawError,))
    params.start()
    with pytest.raises(_LawError, match="valid laws: flrac, rac"):  # the core's error, as it is
        params.read("example")
    node = make_node("params_probe_law")
    params = NodeParameters(node)
    params.declare_dataclass("example", Example(), SPECS)
    params.add_check("law", _check_law, (_LawError,))
    params.start()
    assert params.read("example")["law"] == "rac"
    res = node.set_parameters([Parameter("law", value="pid")])[0]
    assert not res.successful and res.reason == "unknown law 'pid'; valid laws: flrac, rac"
    res = node.set_parameters([Parameter("gain", value=-1.0)])[0]
    assert not res.successful  # the spec still checks every other parameter
    assert node.set_parameters([Parameter("law", value="flrac")])[0].successful


def test_declare_settings_is_the_node_parameters_path(tmp_path, monkeypatch, make_node):
    from rrr3_common.params import declare_settings

    pkg = _settings_package(tmp_path, monkeypatch, """
rate:
  default: 2.5
  description: "a rate [1/s]"
  lo: 0.0
  hi: 1.0e+3
  read_only: false
""")
    node = make_node(overrides=[("rate", 7.0)])
    assert declare_settings(node, load_node_settings(pkg, "probe")) == {"rate": 7.0}
    assert not node.set_parameters([Parameter("rate", value=2e3)])[0].successful
    with pytest.raises(ParameterSpecError, match=r"unknown parameter\(s\) \['Rate'\]"):
        declare_settings(make_node("params_probe_typo", overrides=[("Rate", 1.0)]),
                         load_node_settings(pkg, "probe"))
