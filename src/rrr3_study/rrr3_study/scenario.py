"""Scenarios: what one closed-loop run is (``Scenario``), where its values come from, the start
state it implies, and the named scenario files shipped as package data.

A scenario holds mode, disturbance, duration, initial_state, initial_offset, the controller /
controller-model / trajectory / plant overrides and a name. ``Scenario`` itself has no defaults;
``make_scenario``, ``load_scenario`` and ``resolve_scenario`` fill every key a scenario leaves out
from the package that owns the parameter (one source of truth each):

    mode         rrr3_control config/controller.yaml ``mode``
    duration     rrr3_control config/trajectory.yaml ``duration`` (the path's length)
    disturbance  rrr3_sim config/plant.yaml ``disturbance``
    the rest     rrr3_study config/scenario.yaml (start on the path, no offset, no overrides)

Two robots: ``plant_robot_overrides`` sets the plant's robot, and
``controller_model_overrides`` the controller's model, each on top of rrr3_model's robot.yaml (keys
of robot.yaml plus ``payload_mass`` [kg] and ``payload_inertia`` [kg m^2], a payload at the platform
centre added to the platform's mass and inertia). The home pose and the working modes are the plant
robot's: the trajectory is centred on its home pose (and checked on it), the start state is on it,
and the controller's model takes the plant's working modes and home pose. Moving the path with
``trajectory_overrides: {home_pose: ...}`` is refused (it would keep the other robot's working
modes), and so is a controller model with other working modes or home pose than the plant's.

A disturbance given as a string names a packaged disturbance of rrr3_sim
(``config/disturbances.yaml``: ``none``, ``harmonic`` = the paper's 20 sin 50t N m on joint 1).
One file runs ROS-free (``closed_loop``) or through the ROS graph (``cell``); the named files are
``rrr3_study/config/scenarios/<name>.yaml``.

A scenario resolves once: ``resolve`` turns a name, a path, a mapping of keys or a Scenario into a
``ResolvedScenario`` (the plant's robot, the controller's model and configuration, the trajectory,
the start state, the plant and sensor configurations, the disturbance, the divergence criterion),
each file read once and each check made once; the runners (``closed_loop.run_closed_loop``, the
compiled loop, ``rrr3_bringup``'s cell, cell_processes and launch file, the sweeps) take it, and
make only the per-run objects (plant, controller, monitor) from it. The robots and the sensor
configuration are built by the Scenario's own checks and kept with it.
"""

from __future__ import annotations

import dataclasses
from collections.abc import Mapping
from dataclasses import dataclass
from importlib import resources
from pathlib import Path
from typing import TYPE_CHECKING, Any, NamedTuple

import numpy as np
import yaml

from rrr3_control.controllers import (
    ControllerConfig,
    ModeSpec,
    load_controller_config,
)
from rrr3_control.errors import ControlError
from rrr3_control.registry import RegisteredLaw, check_mode, law_parameters, split_overrides
from rrr3_control.trajectory import ButterflyTrajectory, load_trajectory_params
from rrr3_model.errors import ModelError
from rrr3_model.params import RobotParams, load_robot_params
from rrr3_model.yaml_files import read_yaml
from rrr3_sim.disturbance import disturbance_from_config, named_disturbance
from rrr3_sim.errors import SimError
from rrr3_sim.sensor_models import SensorConfig, load_sensor_config

from .divergence import DivergenceCriterion, load_divergence_criterion
from .errors import ScenarioError

if TYPE_CHECKING:
    from rrr3_sim.plant import PlantConfig

__all__ = [
    "MAPPING_KEYS",
    "INITIAL_STATES",
    "Scenario",
    "make_scenario",
    "load_scenario",
    "scenario_trajectory",
    "start_state",
    "scenario_plant_config",
    "scenarios_dir",
    "list_scenarios",
    "scenario_path",
    "resolve_scenario",
    "ResolvedScenario",
    "ScenarioSource",
    "resolve",
    "ROBOT_EXTRA_KEYS",
    "robot_with_overrides",
    "plant_robot",
    "controller_robot",
    "sensor_config",
    "robot_yaml_overrides",
]

#: 'on_path': start at the path's pose and velocity at t = 0; 'rest': its pose, zero velocity.
INITIAL_STATES = ("on_path", "rest")

#: The scenario keys that hold a mapping of overrides.
MAPPING_KEYS = (
    "controller_overrides",
    "controller_model_overrides",
    "trajectory_overrides",
    "plant_overrides",
    "plant_robot_overrides",
    "sensor_overrides",
    "divergence_overrides",
)
#: Robot override keys beyond robot.yaml's: a payload at the platform centre [kg], [kg m^2].
ROBOT_EXTRA_KEYS = ("payload_mass", "payload_inertia")
#: What the controller's model must share with the plant's robot (the same robot, not a mismatch).
_SHARED_WITH_PLANT = ("working_modes", "home_pose")


def robot_with_overrides(
    base: RobotParams, overrides: Mapping[str, Any], what: str = "robot"
) -> RobotParams:
    """``base`` with robot.yaml keys replaced and a payload (ROBOT_EXTRA_KEYS, >= 0) added to the
    platform's mass and inertia. Raises ScenarioError on unknown keys or bad values."""
    over = dict(overrides)
    extra = {k: over.pop(k) for k in ROBOT_EXTRA_KEYS if k in over}
    known = sorted(f.name for f in dataclasses.fields(RobotParams))
    unknown = sorted(set(over) - set(known))
    if unknown:
        raise ScenarioError(
            f"{what}: unknown robot key(s) {unknown}; known: {known + list(ROBOT_EXTRA_KEYS)}"
        )
    for k, v in extra.items():
        try:
            ok = float(v) >= 0 and np.isfinite(float(v))
        except (TypeError, ValueError):
            ok = False
        if not ok or isinstance(v, bool):
            raise ScenarioError(f"{what}: {k} must be a number >= 0, got {v!r}")
    if extra:
        over["platform_mass"] = float(over.get("platform_mass", base.platform_mass)) + float(
            extra.get("payload_mass", 0.0)
        )
        over["platform_inertia"] = float(
            over.get("platform_inertia", base.platform_inertia)
        ) + float(extra.get("payload_inertia", 0.0))
    if not over:
        return base
    try:
        return base.replace(**over)
    except (ModelError, TypeError, ValueError) as exc:
        raise ScenarioError(f"{what}: {exc}") from None


class _Checked(NamedTuple):
    """What a Scenario's checks build (kept by the scenario, handed on by ``resolve``)."""

    law: RegisteredLaw
    law_params: Mapping[str, Any]
    plant_robot: RobotParams
    controller_robot: RobotParams
    sensor_config: SensorConfig


@dataclass(frozen=True)
class Scenario:
    """One closed-loop run (build it with ``make_scenario`` / ``load_scenario``: no defaults here).

    mode: controller mode (a mode of rrr3_control.registry: built-in or plug-in); disturbance:
    rrr3_sim disturbance config mapping, or the name of a packaged one (stored as its mapping);
    duration [s]; initial_state: one of INITIAL_STATES; initial_offset (3,) added to the start
    pose [m, m, rad];
    controller / trajectory / plant overrides: mappings passed to the respective loaders (the
    controller's: ControllerConfig fields, and a plug-in law's own parameters as
    ``<mode>.<name>``, those of the scenario's mode applied, rrr3_control.registry);
    controller_model_overrides: robot overrides for the controller's own model (robot.yaml plus
    these; working modes and home pose always the plant's); plant_robot_overrides: robot overrides
    for the plant's robot (robot.yaml plus these; see the module docstring); sensor_overrides:
    keys of rrr3_sim config/sensors.yaml (sensor models; {} = exact sensors);
    divergence_overrides: keys of
    rrr3_study config/divergence.yaml (the verdict's thresholds); name: a label ('' = none).
    Raises ScenarioError on a bad value.
    """

    mode: str
    disturbance: Mapping[str, Any]
    duration: float
    initial_state: str
    initial_offset: tuple[float, float, float]
    controller_overrides: Mapping[str, Any]
    controller_model_overrides: Mapping[str, Any]
    trajectory_overrides: Mapping[str, Any]
    plant_overrides: Mapping[str, Any]
    plant_robot_overrides: Mapping[str, Any]
    sensor_overrides: Mapping[str, Any]
    divergence_overrides: Mapping[str, Any]
    name: str

    def __post_init__(self) -> None:
        try:
            law = check_mode(self.mode)
            dist = (
                named_disturbance(self.disturbance)
                if isinstance(self.disturbance, str)
                else self.disturbance
            )
            disturbance_from_config(dist)
        except (ControlError, SimError) as exc:
            raise ScenarioError(f"scenario {self.name!r}: {exc}") from None
        object.__setattr__(self, "disturbance", dict(dist))
        if self.initial_state not in INITIAL_STATES:
            raise ScenarioError(
                f"scenario {self.name!r}: initial_state {self.initial_state!r} is not one of "
                f"{INITIAL_STATES}"
            )
        try:
            d = float(self.duration)
        except (TypeError, ValueError):
            d = float("nan")
        if not (np.isfinite(d) and d > 0):
            raise ScenarioError(
                f"scenario {self.name!r}: duration must be a positive number of seconds, got "
                f"{self.duration!r}"
            )
        object.__setattr__(self, "duration", d)
        try:
            off = np.asarray(self.initial_offset, dtype=float)
        except (TypeError, ValueError):
            off = np.full(1, np.nan)
        if off.shape != (3,) or not np.all(np.isfinite(off)):
            raise ScenarioError(
                f"scenario {self.name!r}: initial_offset must be three finite numbers, got "
                f"{self.initial_offset!r}"
            )
        object.__setattr__(self, "initial_offset", tuple(float(v) for v in off))
        for key in MAPPING_KEYS:
            value = getattr(self, key)
            if not isinstance(value, Mapping):
                raise ScenarioError(
                    f"scenario {self.name!r}: {key} must be a mapping, got {value!r}"
                )
            object.__setattr__(self, key, dict(value))
        if not isinstance(self.name, str):
            raise ScenarioError(f"scenario: name must be a string, got {self.name!r}")
        if "home_pose" in self.trajectory_overrides:
            raise ScenarioError(
                f"scenario {self.name!r}: trajectory_overrides.home_pose is refused: the home pose "
                f"belongs to the plant's robot (with its working modes); set "
                f"plant_robot_overrides: {{home_pose: "
                f"{list(self.trajectory_overrides['home_pose'])}, working_modes: [...]}}"
            )
        plant = _plant_robot(self)
        for key in _SHARED_WITH_PLANT:
            if key in self.controller_model_overrides:
                mine = robot_with_overrides(
                    load_robot_params(),
                    {key: self.controller_model_overrides[key]},
                    f"scenario {self.name!r}: controller_model_overrides",
                )
                if getattr(mine, key) != getattr(plant, key):
                    raise ScenarioError(
                        f"scenario {self.name!r}: controller_model_overrides.{key} = "
                        f"{list(getattr(mine, key))} differs from the plant's "
                        f"{list(getattr(plant, key))}: "
                        f"a model mismatch is masses, inertias or lengths, not another robot (the "
                        f"{key} follow plant_robot_overrides)"
                    )
        controller = _controller_robot(self, plant)
        try:
            sensors = load_sensor_config(**self.sensor_overrides)
        except SimError as exc:
            raise ScenarioError(f"scenario {self.name!r}: sensor_overrides: {exc}") from None
        try:
            law_params = law_parameters(self.mode, self.controller_overrides)
        except ControlError as exc:
            raise ScenarioError(f"scenario {self.name!r}: controller_overrides: {exc}") from None
        # what the checks built is the scenario's: resolve() takes it from here, nothing is built
        # twice (not a field: no key of the scenario, not compared, rebuilt by replace())
        object.__setattr__(self, "_checked",
                           _Checked(law, law_params, plant, controller, sensors))

    def replace(self, **overrides: Any) -> Scenario:
        """The one way to copy a scenario with some keys replaced (validated again); an unknown
        key raises ScenarioError listing the known ones."""
        known = [f.name for f in dataclasses.fields(self)]
        unknown = sorted(set(overrides) - set(known))
        if unknown:
            raise ScenarioError(f"scenario: unknown key(s) {unknown}; known: {sorted(known)}")
        return dataclasses.replace(self, **overrides)

    @classmethod
    def from_dict(cls, data: Mapping[str, Any]) -> Scenario:
        """A Scenario from a mapping (e.g. parsed YAML): unknown keys are refused, missing keys
        take their owners' packaged values (module docstring)."""
        return make_scenario(**dict(data))


def _base_file() -> Path:
    return Path(str(resources.files("rrr3_study").joinpath("config", "scenario.yaml")))


def _read_yaml(path: Path, what: str) -> dict[str, Any]:
    try:
        data = read_yaml(path) or {}
    except (OSError, yaml.YAMLError) as exc:
        raise ScenarioError(f"{what}: cannot read {path}: {exc}") from exc
    if not isinstance(data, Mapping):
        raise ScenarioError(
            f"{what}: {path} must hold a mapping of scenario keys, got {type(data).__name__}"
        )
    return dict(data)


def make_scenario(**fields: Any) -> Scenario:
    """A Scenario from the given keys; the others from their owners' packaged YAML (see the module
    docstring). Unknown keys raise ScenarioError listing the known ones."""
    known = [f.name for f in dataclasses.fields(Scenario)]
    unknown = sorted(set(fields) - set(known))
    if unknown:
        raise ScenarioError(f"scenario: unknown key(s) {unknown}; known: {sorted(known)}")
    data = {**_read_yaml(_base_file(), "scenario defaults"), **fields}
    try:
        if "mode" not in data:
            data["mode"] = load_controller_config().mode
        if "duration" not in data:
            data["duration"] = load_trajectory_params(
                overrides=data.get("trajectory_overrides") or {}
            ).duration
        if "disturbance" not in data:
            from rrr3_sim.plant import load_plant_config

            data["disturbance"] = dict(load_plant_config().disturbance)
    except (ControlError, SimError) as exc:
        raise ScenarioError(f"scenario: {exc}") from exc
    missing = sorted(set(known) - set(data))
    if missing:
        raise ScenarioError(f"scenario: {_base_file()} lacks key(s) {missing}")
    return Scenario(**{k: data[k] for k in known})


def load_scenario(path: str | Path) -> Scenario:
    """A Scenario from a YAML file of scenario keys (missing keys: see ``make_scenario``)."""
    return make_scenario(**_read_yaml(Path(path), "scenario"))


def _parts(scenario: Scenario) -> _Checked:
    """What the scenario's checks built (Scenario.__post_init__)."""
    parts: _Checked = scenario.__dict__["_checked"]
    return parts


def _plant_robot(scenario: Scenario) -> RobotParams:
    return robot_with_overrides(
        load_robot_params(),
        scenario.plant_robot_overrides,
        f"scenario {scenario.name!r}: plant_robot_overrides",
    )


def _controller_robot(scenario: Scenario, plant: RobotParams) -> RobotParams:
    base = load_robot_params()
    shared = {
        k: getattr(plant, k) for k in _SHARED_WITH_PLANT if getattr(plant, k) != getattr(base, k)
    }
    if shared:
        base = base.replace(**shared)
    return robot_with_overrides(
        base,
        scenario.controller_model_overrides,
        f"scenario {scenario.name!r}: controller_model_overrides",
    )


def plant_robot(scenario: Scenario) -> RobotParams:
    """The plant's robot: robot.yaml plus the scenario's plant_robot_overrides (module doc);
    built once, when the scenario was made."""
    return _parts(scenario).plant_robot


def controller_robot(scenario: Scenario) -> RobotParams:
    """The controller's model: robot.yaml plus controller_model_overrides, with the plant robot's
    working modes and home pose (module docstring); built once, when the scenario was made."""
    return _parts(scenario).controller_robot


def sensor_config(scenario: Scenario) -> SensorConfig:
    """The sensor models: rrr3_sim config/sensors.yaml plus sensor_overrides; built once, when
    the scenario was made."""
    return _parts(scenario).sensor_config


def robot_yaml_overrides(robot: RobotParams) -> dict[str, Any]:
    """The robot.yaml keys (RobotParams.to_dict form: lists for triples) in which ``robot`` differs
    from the packaged robot.yaml: what a node's ``robot.*`` parameters must be set to, e.g.
    ``robot_yaml_overrides(plant_robot(sc))`` for the simulator and
    ``robot_yaml_overrides(controller_robot(sc))`` for the controller (a payload appears as the
    platform's mass and inertia)."""
    base = load_robot_params().to_dict()
    return {k: v for k, v in robot.to_dict().items() if v != base[k]}


def scenario_trajectory(
    scenario: Scenario, robot: RobotParams | None = None
) -> ButterflyTrajectory:
    """The scenario's desired path: trajectory.yaml plus its trajectory_overrides on ``robot``'s
    home pose (default: the plant's robot, ``plant_robot``)."""
    robot = plant_robot(scenario) if robot is None else robot
    try:
        return ButterflyTrajectory(
            load_trajectory_params(robot_params=robot, overrides=scenario.trajectory_overrides)
        )
    except ControlError as exc:
        raise ScenarioError(f"scenario {scenario.name!r}: {exc}") from exc


def start_state(
    scenario: Scenario, robot: RobotParams | None = None
) -> tuple[np.ndarray, np.ndarray]:
    """The plant's start (pose (3,) [m, m, rad], pose_dot (3,) [m/s, m/s, rad/s]) from the
    scenario's trajectory at t = 0: its pose plus initial_offset, and its velocity ('on_path') or
    zero ('rest'). The one place the start is computed: the plant knows no path. robot: default
    the plant's (``plant_robot``)."""
    return _start(scenario, scenario_trajectory(scenario, robot))


def _start(scenario: Scenario, trajectory: ButterflyTrajectory) -> tuple[np.ndarray, np.ndarray]:
    sp0 = trajectory.setpoint(0.0)
    pose = sp0.pose + np.asarray(scenario.initial_offset, dtype=float)
    vel = sp0.velocity.copy() if scenario.initial_state == "on_path" else np.zeros(3)
    return pose, vel


def scenario_plant_config(
    scenario: Scenario, dt: float, pose: np.ndarray, velocity: np.ndarray
) -> PlantConfig:
    """rrr3_sim's PlantConfig of the scenario: plant.yaml plus plant_overrides, the scenario's
    disturbance, step ``dt`` [s] (the control period), started at ``pose`` (3,) [m, m, rad] and
    ``velocity`` (3,) [m/s, m/s, rad/s] (``start_state``). Raises rrr3_sim's PlantConfigError."""
    from rrr3_sim.plant import load_plant_config

    return load_plant_config(
        **{
            **dict(scenario.plant_overrides),
            "disturbance": dict(scenario.disturbance),
            "dt": dt,
            "initial_pose": tuple(pose),
            "initial_velocity": tuple(velocity),
        }
    )


def scenarios_dir() -> Path:
    """The packaged scenarios folder."""
    return Path(str(resources.files("rrr3_study").joinpath("config", "scenarios")))


def list_scenarios() -> list[str]:
    """Names of the packaged scenarios (sorted)."""
    return sorted(p.stem for p in scenarios_dir().glob("*.yaml"))


def scenario_path(name_or_path: str | Path) -> Path:
    """The YAML file of a packaged scenario name, or the given path if it is a file."""
    p = Path(name_or_path)
    if p.suffix in (".yaml", ".yml") and p.is_file():
        return p
    candidate = scenarios_dir() / f"{name_or_path}.yaml"
    if candidate.is_file():
        return candidate
    raise ScenarioError(
        f"no scenario {str(name_or_path)!r}: not a YAML file and not one of the "
        f"packaged scenarios {list_scenarios()} (in {scenarios_dir()})"
    )


def resolve_scenario(name_or_path: str | Path) -> Scenario:
    """The Scenario of a packaged name or a YAML path; its ``name`` defaults to the file's stem."""
    return _file_scenario(name_or_path, {})


def _file_scenario(name_or_path: str | Path, changes: Mapping[str, Any]) -> Scenario:
    """The Scenario of a packaged name or a YAML path (read once) with ``changes`` (scenario
    keys) in place of the file's; ``name`` (when neither gives one) the file's stem."""
    path = scenario_path(name_or_path)
    try:
        fields = {**_read_yaml(path, "scenario"), **changes}
        if fields.get("name", "") == "":
            fields["name"] = path.stem
        return make_scenario(**fields)
    except ScenarioError as exc:
        raise ScenarioError(f"scenario {path}: {exc}") from exc


@dataclass(frozen=True, eq=False)
class ResolvedScenario:
    """A scenario and every part a run is made of, each built once (``resolve``): what the
    runners take (the ROS-free and the compiled loop, the cell, its separate processes and the
    launch file through rrr3_bringup.graph_parameters, the sweeps). The stateful objects (plant,
    controller, divergence monitor) are made per run from these parts.

    scenario: the Scenario (its keys); law: the registry's entry of its mode (rrr3_control.registry;
    ``mode_spec``: its compiled ModeSpec, None for a plug-in); law_params: the law's own
    parameters (a plug-in's ``<mode>.<name>`` controller_overrides on its schema; {} for a
    built-in mode);
    plant_robot, controller_robot: the plant's robot and the controller's model (module
    docstring); controller_config: controller.yaml plus controller_overrides (or the one given to
    ``resolve``); trajectory: the desired path on the plant robot's home pose; start_pose (3,)
    [m, m, rad], start_velocity (3,) [m/s, m/s, rad/s]: the plant's start (read-only);
    plant_config: rrr3_sim's PlantConfig (plant.yaml plus plant_overrides, the disturbance, dt =
    the control period, the start state); sensor_config: sensor_overrides on sensors.yaml;
    divergence: the DivergenceCriterion (divergence_overrides); steps: control steps of the run.
    Compared by identity.
    """

    scenario: Scenario
    law: RegisteredLaw
    law_params: Mapping[str, Any]
    plant_robot: RobotParams
    controller_robot: RobotParams
    controller_config: ControllerConfig
    trajectory: ButterflyTrajectory
    start_pose: np.ndarray
    start_velocity: np.ndarray
    plant_config: PlantConfig
    sensor_config: SensorConfig
    divergence: DivergenceCriterion
    steps: int

    @property
    def name(self) -> str:
        return self.scenario.name

    @property
    def mode(self) -> str:
        return self.scenario.mode

    @property
    def mode_spec(self) -> ModeSpec | None:
        """The compiled step's ModeSpec of the mode (a built-in one), None for a plug-in."""
        return self.law.compiled

    @property
    def duration(self) -> float:
        """[s]"""
        return self.scenario.duration

    @property
    def disturbance(self) -> Mapping[str, Any]:
        """The disturbance's config mapping (rrr3_sim.disturbance; each run makes its own)."""
        return self.scenario.disturbance

    @property
    def dt(self) -> float:
        """The control period = the plant's step [s]."""
        return self.controller_config.control_period


#: What ``resolve`` takes: a resolved scenario, a Scenario, a mapping of scenario keys, or a
#: packaged scenario name or YAML path.
ScenarioSource = ResolvedScenario | Scenario | Mapping[str, Any] | str | Path


def resolve(
    source: ScenarioSource,
    controller_config: ControllerConfig | None = None,
    **changes: Any,
) -> ResolvedScenario:
    """The one resolution of a scenario into its parts (ResolvedScenario), each file read once
    and each check made once.

    source: a ResolvedScenario (returned as it is, unless changes or another controller_config
    are given: then its scenario is resolved again), a Scenario, a mapping of scenario keys
    (``make_scenario``) or a packaged name or YAML path (``resolve_scenario``). changes:
    scenario keys replacing the source's before the scenario is validated (e.g. the mode,
    disturbance and duration the executables take). controller_config: instead of
    controller.yaml plus the scenario's controller_overrides (the ROS-free loop only: the graph's
    controller takes controller_overrides). Raises ScenarioError on a bad scenario, and the
    owners' errors on a bad override (ControlError, SimError, MetricsError), as their loaders do.
    """
    if isinstance(source, ResolvedScenario):
        if not changes and controller_config in (None, source.controller_config):
            return source
        source = source.scenario
    if isinstance(source, Scenario):
        sc = source.replace(**changes) if changes else source
    elif isinstance(source, Mapping):
        sc = make_scenario(**{**source, **changes})
    else:
        sc = _file_scenario(source, changes)
    return _resolve(sc, controller_config)


def _resolve(scenario: Scenario, cfg: ControllerConfig | None) -> ResolvedScenario:
    checked = _parts(scenario)
    if cfg is None:
        cfg = load_controller_config(overrides=split_overrides(scenario.controller_overrides)[0])
    trajectory = scenario_trajectory(scenario, checked.plant_robot)
    pose, vel = _start(scenario, trajectory)
    dt = cfg.control_period
    plant_config = scenario_plant_config(scenario, dt, pose, vel)
    divergence = load_divergence_criterion(scenario.divergence_overrides)
    pose.setflags(write=False)
    vel.setflags(write=False)
    return ResolvedScenario(
        scenario,
        checked.law,
        checked.law_params,
        checked.plant_robot,
        checked.controller_robot,
        cfg,
        trajectory,
        pose,
        vel,
        plant_config,
        checked.sensor_config,
        divergence,
        int(round(scenario.duration / dt)),
    )
