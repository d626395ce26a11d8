"""The graph's parameter values come from the scenario's one resolution
(rrr3_study.scenario.resolve): the launch arguments resolve the scenario once, and a resolved
scenario is not resolved again."""

import collections
import sys

import rrr3_model.yaml_files
from rrr3_bringup.graph_parameters import (
    graph_parameter_values,
    launch_parameter_values,
    process_parameter_values,
)
from rrr3_model.params import RobotParams, load_robot_params
from rrr3_study import scenario
from rrr3_study.scenario import Scenario, resolve

HEAVY = """\
mode: flrac_afc
disturbance: harmonic
plant_robot_overrides: {payload_mass: 2.0}
controller_model_overrides: {payload_mass: 1.0}
"""


def _counted(monkeypatch):
    """Counters of read_yaml per file, RobotParams and Scenario constructions and controller
    configuration loads, from now on."""
    counts: collections.Counter[str] = collections.Counter()
    read_yaml = rrr3_model.yaml_files.read_yaml

    def counting_read(path):
        counts[str(path).rsplit("/", 1)[-1]] += 1
        return read_yaml(path)

    for mod in list(sys.modules.values()):
        if getattr(mod, "read_yaml", None) is read_yaml:
            monkeypatch.setattr(mod, "read_yaml", counting_read)
    for cls in (RobotParams, Scenario):
        original = cls.__post_init__

        def counting_init(self, _original=original, _name=cls.__name__):
            counts[_name] += 1
            _original(self)

        monkeypatch.setattr(cls, "__post_init__", counting_init)
    load = scenario.load_controller_config

    def counting_load(*args, **kwargs):
        counts["load_controller_config"] += 1
        return load(*args, **kwargs)

    monkeypatch.setattr(scenario, "load_controller_config", counting_load)
    return counts


def test_the_launch_arguments_resolve_the_scenario_once(monkeypatch, tmp_path):
    """A scenario file with the launch file's mode and duration: one read, one Scenario, two
    robots (the plant's and the controller's), one controller configuration."""
    path = tmp_path / "heavy.yaml"
    path.write_text(HEAVY)
    load_robot_params()  # the packaged robot: built once per process and shared
    counts = _counted(monkeypatch)
    values = launch_parameter_values(scenario=str(path), mode="rac", duration="0.5")
    assert values["controller"]["mode"] == "rac" and values["simulator"]["duration"] == 0.5
    assert values["simulator"]["robot.platform_mass"] != values["controller"]["robot.platform_mass"]
    assert counts["heavy.yaml"] == counts["scenario.yaml"] == 1
    assert counts["Scenario"] == 1 and counts["RobotParams"] == 2
    assert counts["load_controller_config"] == 1


def test_a_resolved_scenario_is_not_resolved_again(monkeypatch):
    """The parameter values of a ResolvedScenario build nothing of the scenario again, and equal
    those of its Scenario."""
    rs = resolve("demo")
    expected = graph_parameter_values(rs.scenario, "realtime")
    counts = _counted(monkeypatch)
    assert graph_parameter_values(rs, "realtime") == expected
    assert process_parameter_values(rs, "realtime")["controller"]["mode"] == rs.mode
    assert counts["Scenario"] == counts["RobotParams"] == counts["load_controller_config"] == 0
