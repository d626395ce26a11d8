"""rrr3_study.scenario.resolve: a scenario resolves once into its parts (ResolvedScenario), each
file read once and each part built once, and the runners take the resolved object as it is."""

import collections
import dataclasses
import sys

import numpy as np
import pytest

import rrr3_model.yaml_files
from rrr3_control.controllers import load_controller_config
from rrr3_model.params import RobotParams, load_robot_params
from rrr3_study import closed_loop, scenario
from rrr3_study.errors import SweepError
from rrr3_study.scenario import (
    ResolvedScenario,
    Scenario,
    controller_robot,
    make_scenario,
    plant_robot,
    resolve,
    resolve_scenario,
    scenario_plant_config,
    scenario_trajectory,
    start_state,
)
from rrr3_study.sweep import SweepSpec, run_sweep_row, sweep_runs

HEAVY = """\
mode: flrac_afc
disturbance: harmonic
duration: 0.05
plant_robot_overrides: {payload_mass: 2.0, payload_inertia: 0.02}
controller_model_overrides: {payload_mass: 1.0}
"""


def _count_everywhere(monkeypatch, module, name, counter, key=None):
    """Replace the function ``module.name`` in every loaded module that bound it (``from module
    import name`` included) by a wrapper counting its calls into ``counter`` (by ``key(args)``,
    default its name)."""
    original = getattr(module, name)

    def counting(*args, **kwargs):
        counter[key(args) if key else name] += 1
        return original(*args, **kwargs)

    for mod in list(sys.modules.values()):
        if getattr(mod, name, None) is original:
            monkeypatch.setattr(mod, name, counting)


@pytest.fixture
def heavy(tmp_path):
    """A scenario file with a payload on the plant and another in the controller's model."""
    path = tmp_path / "heavy.yaml"
    path.write_text(HEAVY)
    return path


@pytest.mark.parametrize("engine", ["reference", "fast"])
def test_one_resolve_and_one_run_read_each_file_once_and_build_each_part_once(
    monkeypatch, heavy, engine
):
    """Counted over resolve(path) + run_closed_loop: read_yaml per file, RobotParams built,
    Scenario checks and each configuration loader."""
    import rrr3_sim.plant

    load_robot_params()  # the packaged robot: built once per process and shared
    reads: collections.Counter[str] = collections.Counter()
    robots: collections.Counter[str] = collections.Counter()
    loads: collections.Counter[str] = collections.Counter()
    _count_everywhere(monkeypatch, rrr3_model.yaml_files, "read_yaml", reads,
                      key=lambda args: str(args[0]).rsplit("/", 1)[-1])
    post_init = RobotParams.__post_init__

    def counting_robot(self):
        robots["RobotParams"] += 1
        post_init(self)

    monkeypatch.setattr(RobotParams, "__post_init__", counting_robot)
    checks = Scenario.__post_init__

    def counting_scenario(self):
        loads["Scenario"] += 1
        checks(self)

    monkeypatch.setattr(Scenario, "__post_init__", counting_scenario)
    for module, name in ((scenario, "load_controller_config"),
                         (scenario, "load_trajectory_params"),
                         (scenario, "load_sensor_config"),
                         (scenario, "load_divergence_criterion"),
                         (rrr3_sim.plant, "load_plant_config")):
        _count_everywhere(monkeypatch, module, name, loads)

    rs = resolve(heavy)
    trace, metrics = closed_loop.run_closed_loop(rs, engine=engine)

    assert len(trace.t) == 50 and trace.engine == engine and not metrics["diverged"]
    # each file once: the scenario, the defaults it leaves out, the named disturbance
    assert reads == {"heavy.yaml": 1, "scenario.yaml": 1, "disturbances.yaml": 1}
    # two robots: the plant's (with its payload) and the controller's model (with its own)
    assert robots == {"RobotParams": 2}
    assert rs.plant_robot.platform_mass == pytest.approx(load_robot_params().platform_mass + 2.0)
    assert rs.controller_robot.platform_mass == pytest.approx(
        load_robot_params().platform_mass + 1.0)
    # one scenario, and each configuration loaded (so checked) once
    assert loads == {"Scenario": 1, "load_controller_config": 1, "load_trajectory_params": 1,
                     "load_sensor_config": 1, "load_divergence_criterion": 1,
                     "load_plant_config": 1}


def test_the_run_is_made_of_the_resolved_parts(heavy):
    """The per-run objects are built on the resolved parts (the same objects, not copies)."""
    rs = resolve(heavy)
    parts = closed_loop._loop_parts(rs)
    assert parts.scenario is rs.scenario and parts.traj is rs.trajectory
    assert parts.plant.robot is rs.plant_robot and parts.plant.config is rs.plant_config
    assert parts.ctl_model.params is rs.controller_robot
    assert parts.ctl.config is rs.controller_config and parts.criterion is rs.divergence
    assert parts.n == rs.steps == 50
    # fresh per-run objects: a second run gets its own plant and controller, the same parts
    again = closed_loop._loop_parts(rs)
    assert again.plant is not parts.plant and again.ctl is not parts.ctl
    assert again.plant.robot is rs.plant_robot


def test_the_resolved_parts_are_the_scenarios(heavy):
    """Each part equals what the scenario helpers give; the resolved object is immutable."""
    rs = resolve(heavy)
    sc = rs.scenario
    assert isinstance(rs, ResolvedScenario) and isinstance(sc, Scenario)
    assert (rs.name, rs.mode, rs.duration, rs.disturbance) == (
        "heavy", "flrac_afc", 0.05, sc.disturbance)
    assert rs.plant_robot is plant_robot(sc) and rs.controller_robot is controller_robot(sc)
    assert rs.mode_spec is not None and rs.mode_spec.afc and not rs.mode_spec.adaptive
    assert rs.law.name == "flrac_afc" and rs.law.builtin and rs.law_params == {}
    assert rs.controller_config == load_controller_config(overrides=sc.controller_overrides)
    assert rs.dt == rs.controller_config.control_period
    assert rs.trajectory.params == scenario_trajectory(sc).params
    pose, vel = start_state(sc)
    np.testing.assert_array_equal(rs.start_pose, pose)
    np.testing.assert_array_equal(rs.start_velocity, vel)
    assert rs.plant_config == scenario_plant_config(sc, rs.dt, pose, vel)
    assert rs.plant_config.disturbance == sc.disturbance
    with pytest.raises(ValueError):
        rs.start_pose[0] = 1.0  # read-only
    with pytest.raises(dataclasses.FrozenInstanceError):
        rs.steps = 1  # type: ignore[misc]  # the assignment a frozen dataclass refuses


def test_resolve_takes_a_name_a_path_keys_a_scenario_or_a_resolved_one(heavy):
    """Every source resolves to the same scenario; changes and a controller config re-resolve."""
    demo = resolve("demo")
    assert demo.scenario == resolve_scenario("demo")
    assert resolve(demo) is demo  # a resolved scenario is taken as it is
    assert resolve(demo, demo.controller_config) is demo
    assert resolve(demo.scenario).scenario == demo.scenario
    keys = {f.name: getattr(demo.scenario, f.name) for f in dataclasses.fields(Scenario)}
    assert resolve(keys).scenario == demo.scenario
    assert resolve(heavy).scenario == resolve_scenario(heavy)
    # changes replace the file's keys before the one validation; the name stays the file's
    short = resolve("demo", mode="rac", disturbance="none", duration=0.5)
    assert (short.name, short.mode, short.disturbance, short.duration, short.steps) == (
        "demo", "rac", {"model": "none"}, 0.5, 500)
    assert resolve(heavy, duration=0.1).name == "heavy"
    assert resolve(demo, duration=0.5).duration == 0.5
    # another controller configuration: the plant's step follows it
    cfg = dataclasses.replace(demo.controller_config, control_period=0.002)
    slow = resolve(demo, cfg)
    assert slow is not demo and slow.controller_config is cfg
    assert slow.plant_config.dt == 0.002 and slow.steps == demo.steps // 2


def test_changes_are_validated_once_with_the_file(monkeypatch):
    """A name with the executables' changes (mode, duration) is one Scenario, checked once."""
    calls: list[int] = []
    original = Scenario.__post_init__

    def counting(self):
        calls.append(1)
        original(self)

    monkeypatch.setattr(Scenario, "__post_init__", counting)
    resolve("demo", mode="rac", duration=0.5)
    assert len(calls) == 1


def test_a_resolved_run_equals_the_scenarios_run():
    """Running a Scenario and running its resolution give the same trace and metrics."""
    sc = make_scenario(mode="rac_afc", disturbance="harmonic", duration=0.2)
    trace_sc, m_sc = closed_loop.run_closed_loop(sc)
    trace_rs, m_rs = closed_loop.run_closed_loop(resolve(sc))
    np.testing.assert_array_equal(trace_sc.actual_pose, trace_rs.actual_pose)
    np.testing.assert_array_equal(trace_sc.torque, trace_rs.torque)
    assert m_sc == m_rs


def test_a_sweep_resolves_each_run_before_any_runs():
    """sweep_runs resolves every run; the row runs that resolved scenario."""
    spec = SweepSpec(name="r", base={"mode": "rac", "duration": 0.02},
                     grid={"plant_robot_overrides.payload_mass": [0.0, 1.0]})
    runs = sweep_runs(spec)
    assert all(isinstance(r["resolved"], ResolvedScenario) for r in runs)
    assert [r["resolved"].plant_robot.platform_mass for r in runs] == pytest.approx(
        [load_robot_params().platform_mass, load_robot_params().platform_mass + 1.0])
    row = run_sweep_row(runs[1])
    again = run_sweep_row({k: v for k, v in runs[1].items() if k != "resolved"})
    assert row["rms_pos_err_m"] == again["rms_pos_err_m"] and row["steps"] == 20
    # a bad override (here the controller's) is refused before any run, naming the run
    bad = SweepSpec(name="bad", base={"mode": "rac", "duration": 0.02},
                    grid={"controller_overrides.control_period": [0.001, -1.0]})
    with pytest.raises(SweepError, match="run 1"):
        sweep_runs(bad)
