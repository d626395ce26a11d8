"""rrr3_study.scenario: defaults from their owners' YAML, named disturbances, the start state,
the packaged scenario files."""

import dataclasses

import numpy as np
import pytest

from rrr3_control.controllers import load_controller_config
from rrr3_control.trajectory import load_trajectory_params
from rrr3_sim.disturbance import named_disturbance
from rrr3_sim.plant import load_plant_config
from rrr3_study.errors import ScenarioError
from rrr3_study.scenario import (
    Scenario,
    list_scenarios,
    load_scenario,
    make_scenario,
    resolve_scenario,
    scenario_trajectory,
    start_state,
)


def test_scenario_has_no_code_defaults():
    assert all(f.default is dataclasses.MISSING and f.default_factory is dataclasses.MISSING
               for f in dataclasses.fields(Scenario))
    with pytest.raises(TypeError):
        Scenario(mode="rac")  # type: ignore[call-arg]  # the error tested


def test_missing_keys_come_from_the_owners_yaml():
    sc = make_scenario()
    assert sc.mode == load_controller_config().mode
    assert sc.duration == load_trajectory_params().duration
    assert sc.disturbance == dict(load_plant_config().disturbance)
    assert sc.initial_state == "on_path" and sc.initial_offset == (0.0, 0.0, 0.0)
    assert sc.controller_overrides == {} and sc.plant_overrides == {} and sc.name == ""
    # the duration follows a trajectory override of the path's length
    assert make_scenario(trajectory_overrides={"duration": 2.0}).duration == 2.0


def test_a_disturbance_name_is_the_packaged_mapping():
    sc = make_scenario(mode="rac", disturbance="harmonic")
    assert sc.disturbance == named_disturbance("harmonic")
    assert (sc.disturbance == {"model": "harmonic", "joint": 1, "amplitude": 20.0, "omega": 50.0,
                               "phase": 0.0})
    with pytest.raises(ScenarioError, match="wind"):
        make_scenario(disturbance="wind")


@pytest.mark.parametrize("bad", [dict(mode="pid"), dict(duration=0.0), dict(duration="long"),
                                 dict(initial_state="flying"), dict(initial_offset=[1.0, 2.0]),
                                 dict(disturbance={"model": "harmonic", "joint": 7,
                                                   "amplitude": 1.0, "omega": 1.0}),
                                 dict(plant_overrides=[1, 2]), dict(durration=1.0)])
def test_bad_values_raise_scenario_error(bad):
    with pytest.raises(ScenarioError):
        make_scenario(**bad)


def test_start_state_is_the_trajectory_at_zero():
    sc = make_scenario(initial_offset=[0.01, -0.02, 0.03])
    traj = scenario_trajectory(sc)
    sp0 = traj.setpoint(0.0)
    pose, vel = start_state(sc)
    np.testing.assert_array_equal(pose, sp0.pose + [0.01, -0.02, 0.03])
    np.testing.assert_array_equal(vel, sp0.velocity)
    assert np.linalg.norm(vel) > 0  # the butterfly starts moving (y' = A omega_y)
    pose_r, vel_r = start_state(sc.replace(initial_state="rest"))
    np.testing.assert_array_equal(pose_r, pose)
    np.testing.assert_array_equal(vel_r, 0.0)
    # a trajectory override moves the start with it (no amplitude copied anywhere else)
    p2, _ = start_state(make_scenario(trajectory_overrides={"amplitude": 0.05}))
    np.testing.assert_allclose(p2 - sp0.pose, [-0.05, 0.0, 0.0], atol=1e-15)


def test_packaged_scenarios_resolve_with_their_names(tmp_path):
    assert {"demo", "undisturbed"} <= set(list_scenarios())
    demo = resolve_scenario("demo")
    assert demo.name == "demo" and demo.mode == "flrac_afc"
    assert demo.disturbance == named_disturbance("harmonic")
    assert demo.duration == load_trajectory_params().duration
    assert resolve_scenario("undisturbed").disturbance == {"model": "none"}
    p = tmp_path / "mine.yaml"
    p.write_text("mode: rac\nduration: 0.2\n")
    sc = resolve_scenario(p)
    assert sc.name == "mine" and sc.mode == "rac" and sc.duration == 0.2
    assert load_scenario(p).name == ""
    with pytest.raises(ScenarioError, match="packaged scenarios"):
        resolve_scenario("nonexistent")
    p.write_text("- not a mapping\n")
    with pytest.raises(ScenarioError, match="mapping"):
        load_scenario(p)
