"""The one parameter schema and what is derived from it (tools/params_schema.py): the docs/nodes.md
tables and the --params-file files do not drift, the files hold the schema's defaults, each graph
node starts with its file (and reads it), and the choices in the schema equal the core
registries."""
from __future__ import annotations

import importlib.util
import os
from typing import Any

import pytest
import yaml

REPO = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
_spec = importlib.util.spec_from_file_location("params_schema",
                                               os.path.join(REPO, "tools", "params_schema.py"))
assert _spec is not None and _spec.loader is not None
ps = importlib.util.module_from_spec(_spec)
_spec.loader.exec_module(ps)


def _installed_params_file(node: str) -> str:
    from ament_index_python.packages import get_package_share_directory

    return os.path.join(get_package_share_directory(ps.NODES[node][0]), "config", "params",
                        f"{node}.yaml")


def _flat(tree: dict, prefix: str = "") -> dict:
    out = {}
    for k, v in tree.items():
        if isinstance(v, dict):
            out.update(_flat(v, f"{prefix}{k}."))
        else:
            out[prefix + k] = v
    return out


def test_docs_tables_and_params_files_do_not_drift(capsys):
    rc = ps.main(["--check"])
    assert rc == 0, capsys.readouterr().err


def test_a_drifted_product_is_reported(tmp_path, monkeypatch, capsys):
    docs = tmp_path / "nodes.md"
    docs.write_text(ps.DOCS.read_text().replace("| `robot.l1` | double | 0.4 |",
                                                "| `robot.l1` | double | 0.5 |"))
    monkeypatch.setattr(ps, "DOCS", docs)
    monkeypatch.setattr(ps, "ROOT", tmp_path)
    monkeypatch.setattr(ps, "params_file_path", lambda node: tmp_path / f"{node}.yaml")
    assert ps.main(["--check"]) == 1
    err = capsys.readouterr().err
    assert "nodes.md" in err and "simulator.yaml" in err  # the table and the missing file


def test_the_products_follow_the_source_schemas_before_any_build(tmp_path, monkeypatch, capsys):
    """The tool reads the schemas of the source tree (SRC), not the installed copies: a
    description edited in a copy of the sources makes --check report docs/nodes.md at once."""
    import shutil

    src = tmp_path / "src"
    for config in sorted((ps.SRC).glob("*/*/config")):
        shutil.copytree(config, src / config.relative_to(ps.SRC))
    cell = src / "rrr3_bringup" / "rrr3_bringup" / "config" / "cell.yaml"
    text = cell.read_text()
    assert "or YAML path [-]" in text
    cell.write_text(text.replace("or YAML path [-]", "or YAML path, edited [-]", 1))
    monkeypatch.setattr(ps, "SRC", src)
    assert ps.main(["--check"]) == 1
    assert "nodes.md" in capsys.readouterr().err
    monkeypatch.setattr(ps, "SRC", ps.ROOT / "src")
    assert ps.main(["--check"]) == 0


@pytest.mark.parametrize("node", ps.PARAMS_FILE_NODES)
def test_the_installed_params_file_holds_the_schema_defaults(node):
    from rrr3_model.schema import load_schema

    with open(_installed_params_file(node), encoding="utf-8") as fh:
        data = yaml.safe_load(fh)
    assert list(data) == [node] and list(data[node]) == ["ros__parameters"]
    got = _flat(data[node]["ros__parameters"])
    robot = load_schema("rrr3_model", "robot").defaults
    want = {}
    for section in ps.NODES[node][1]:
        for name, value in load_schema(section.package, section.schema).defaults.items():
            want[section.prefix + name] = list(value) if isinstance(value, tuple) else value
    if node == "simulator":
        assert want.pop("disturbance") == {"model": "none"}  # declared flat as disturbance.*
        assert want["initial_pose"] == []
        want["initial_pose"] = list(robot["home_pose"])
    if node == "trajectory":
        assert want["home_pose"] == []
        want["home_pose"] = list(robot["home_pose"])
        assert (want["period"] == load_schema("rrr3_control",
                                              "controller").defaults["control_period"])
    assert got == want
    assert all(type(got[k]) is type(want[k]) for k in want)  # 0.0 stays a double


def _start(node: str, params_file: str):
    import rclpy

    cls: type
    if node == "simulator":
        from rrr3_sim.simulator_node import SimulatorNode
        cls = SimulatorNode
    elif node == "controller":
        from rrr3_control.controller_node import ControllerNode
        cls = ControllerNode
    else:
        from rrr3_control.trajectory_node import TrajectoryNode
        cls = TrajectoryNode
    from rclpy.node import Node

    ctx = rclpy.Context()
    rclpy.init(context=ctx)
    bare = Node("bare_probe", context=ctx, use_global_arguments=False)
    own = set(bare._parameters)  # rclpy's own (use_sim_time, start_type_description_service)
    bare.destroy_node()
    n: Any = cls(context=ctx, use_global_arguments=False,
            cli_args=["--ros-args", "--params-file", params_file])
    n.rclpy_own = own
    return ctx, n


@pytest.mark.parametrize("node", ps.PARAMS_FILE_NODES)
def test_each_graph_node_starts_with_its_params_file(node, tmp_path):
    import rclpy

    path = _installed_params_file(node)
    with open(path, encoding="utf-8") as fh:
        data = yaml.safe_load(fh)
    want = _flat(data[node]["ros__parameters"])
    ctx, n = _start(node, path)
    try:
        declared = {name: n.get_parameter(name).value for name in n._parameters
                    if name not in n.rclpy_own}
        assert set(declared) == set(want), "the file names exactly the node's parameters"
        # a string list given as [] stays unset in rclpy (None): the node reads it as empty
        assert {k: [] if v is None else list(v) if not isinstance(v, (str, bool, int, float)) else v
                for k, v in declared.items()} == want
    finally:
        n.destroy_node()
        rclpy.try_shutdown(context=ctx)
    # the file is read, not only matching the defaults: a changed value arrives
    data[node]["ros__parameters"]["smoke_test"] = True
    changed = tmp_path / f"{node}.yaml"
    changed.write_text(yaml.safe_dump(data, sort_keys=False))
    ctx, n = _start(node, str(changed))
    try:
        assert n.get_parameter("smoke_test").value is True
    finally:
        n.destroy_node()
        rclpy.try_shutdown(context=ctx)


def test_schema_choices_and_derived_defaults_equal_the_core():
    from rrr3_control.controllers import controller_schema, load_controller_config
    from rrr3_control.errors import UnknownModeError
    from rrr3_control.registry import mode_names
    from rrr3_model.schema import load_schema
    from rrr3_sim.disturbance import MODEL_NAMES
    from rrr3_sim.integrators import INTEGRATORS
    from rrr3_sim.plant import load_plant_config, plant_schema
    from rrr3_sim.simulator_node import disturbance_parameters

    # the mode names a registry that plug-ins extend: no choices written out, the registry checks
    assert controller_schema().specs["mode"].choices == ()
    assert controller_schema().defaults["mode"] in mode_names()
    with pytest.raises(UnknownModeError, match=f"valid modes: {', '.join(mode_names())}"):
        load_controller_config(overrides={"mode": "pid"})
    assert plant_schema().specs["integrator"].choices == tuple(sorted(INTEGRATORS))
    dist = load_schema("rrr3_sim", "disturbance_parameters")
    assert dist.specs["model"].choices == MODEL_NAMES
    assert dict(dist.defaults) == disturbance_parameters(load_plant_config().disturbance)
    assert load_schema("rrr3_control", "setpoint_grid").defaults["period"] == \
        load_controller_config().control_period


def test_the_other_dataclasses_use_the_schema_with_their_own_errors():
    from rrr3_control.controllers import load_controller_config
    from rrr3_control.errors import ControlConfigError
    from rrr3_control.trajectory import load_trajectory_params
    from rrr3_sim.errors import PlantConfigError
    from rrr3_sim.plant import load_plant_config

    with pytest.raises(PlantConfigError, match=r"dt: 0.0 is outside"):
        load_plant_config(dt=0.0)
    with pytest.raises(PlantConfigError, match="integrator: 'rk5' is not one of"):
        load_plant_config(integrator="rk5")
    with pytest.raises(ControlConfigError, match=r"controller: kp: .* is outside \[0.0, "):
        load_controller_config(overrides={"kp": -1.0})
    with pytest.raises(ControlConfigError,
                       match="controller: fuzzy_peaks_e: .* must have 2 entries"):
        load_controller_config(overrides={"fuzzy_peaks_e": (0.2, 0.5, 0.7)})
    with pytest.raises(ControlConfigError, match="trajectory: check_samples: 1 is outside"):
        load_trajectory_params(overrides={"check_samples": 1, "home_pose": (0.5, 0.3, -1.9)})
