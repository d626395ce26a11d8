"""The plant: its start state, energy balance, integration step, torque commands, sensors,
configuration errors and the stops at the workspace border and before singularities."""
import numpy as np
import pytest

from rrr3_model import Rrr3Model, load_robot_params
from rrr3_model import closed_form as cf
from rrr3_sim.errors import PlantConfigError, PlantStateError, TorqueCommandError
from rrr3_sim.plant import Plant, PlantConfig, load_plant_config, plant_rhs


def total_energy(plant):
    out = np.empty(2)
    assert cf.energy_terms(plant._s, plant._p, out) == cf.OK
    return out[0] + out[1]


V0 = np.array([0.01, 0.02, 0.05])       # a drift that stays well inside the workspace for 5 s


def test_defaults_start_at_rest_at_the_home_pose():
    """initial_pose [] is robot.yaml's home pose: the plant knows no path (the bringup passes
    it)."""
    pl = Plant()
    np.testing.assert_array_equal(pl.state.pose, pl.robot.home_pose)
    np.testing.assert_allclose(pl.state.pose_dot, 0.0)
    assert pl.config.dt == 1e-3 and pl.config.integrator == "rk4"
    # at rest with no torque and no gravity nothing moves
    for _ in range(10):
        pl.step(np.zeros(3))
    np.testing.assert_allclose(pl.state.pose, pl.robot.home_pose, atol=1e-15)
    moved = Plant(load_plant_config(initial_pose=[0.55, 0.3, -1.9],
                                    initial_velocity=[0.01, 0.0, 0.0]))
    np.testing.assert_array_equal(moved.state.pose, [0.55, 0.3, -1.9])
    np.testing.assert_array_equal(moved.state.pose_dot, [0.01, 0.0, 0.0])


def test_the_config_has_no_code_defaults_and_the_plant_imports_no_controller_package():
    """plant.yaml is the one source of the plant's settings; rrr3_sim never imports rrr3_control."""
    import ast
    import dataclasses
    from pathlib import Path

    import rrr3_sim

    assert all(f.default is dataclasses.MISSING and f.default_factory is dataclasses.MISSING
               for f in dataclasses.fields(PlantConfig))
    with pytest.raises(TypeError):
        PlantConfig(dt=1e-3)  # type: ignore[call-arg]  # the error tested
    for path in Path(rrr3_sim.__file__).parent.glob("*.py"):
        for node in ast.walk(ast.parse(path.read_text())):
            names = ([a.name for a in node.names] if isinstance(node, ast.Import)
                     else [node.module or ""] if isinstance(node, ast.ImportFrom) else [])
            assert not any(n.split(".")[0] == "rrr3_control" for n in names), (path.name, names)


def test_energy_is_conserved_without_torque():
    pl = Plant()
    pl.reset(pl.state.pose, V0)
    e0 = total_energy(pl)
    drift = 0.0
    for _ in range(5000):
        pl.step(np.zeros(3))
        drift = max(drift, abs(total_energy(pl) - e0))
    assert pl.t == pytest.approx(5.0)
    assert np.linalg.norm(pl.state.pose[:2] - np.asarray(pl.robot.home_pose)[:2]) > 0.05  # it moved
    assert drift / e0 < 1e-6


@pytest.mark.parametrize("gravity", [(0.0, 0.0), (0.0, -9.81)])
def test_energy_change_equals_actuator_work(gravity):
    robot = load_robot_params(gravity=list(gravity))
    pl = Plant(robot=robot)
    model = Rrr3Model(robot)
    pose0 = pl.state.pose
    pl.reset(pose0, V0)
    e0 = total_energy(pl)
    theta = model.inverse_kinematics(pl.state.pose)
    work, errs, scale = 0.0, [], []
    for k in range(3000):
        # torque schedule: hold the platform against gravity roughly plus a sinusoidal drive
        _, _, g = model.joint_space_dynamics(pl.state.pose, np.zeros(3))
        tau = g + 0.5 * np.sin(2 * np.pi * np.array([1.0, 1.3, 0.7]) * k * 1e-3)
        pl.step(tau)
        theta_new = model.inverse_kinematics(pl.state.pose)
        work += tau @ (theta_new - theta)        # zero-order hold: integral of tau . theta' dt
        theta = theta_new
        errs.append(total_energy(pl) - e0 - work)
        scale.append(abs(work))
    assert max(scale) > 1e-3
    assert np.max(np.abs(errs)) < 1e-6 * max(max(scale), abs(e0))


def _computed_torque_run(substeps, T=5.0):
    """5 s butterfly under a computed-torque law written here (Kp = 60, Kd = 40 as Eq. 17)."""
    robot = load_robot_params()
    model = Rrr3Model(robot)
    pl = Plant(config=load_plant_config(substeps=substeps), robot=robot)
    x0, y0, phi0 = robot.home_pose
    w1, w2 = 0.4 * np.pi, 0.8 * np.pi
    traj = []
    for _k in range(int(round(T / pl.config.dt))):
        t = pl.t
        xd = np.array([x0 + 0.1 * np.cos(w1 * t), y0 + 0.1 * np.sin(w2 * t), phi0])
        vd = np.array([-0.1 * w1 * np.sin(w1 * t), 0.1 * w2 * np.cos(w2 * t), 0.0])
        ad = np.array([-0.1 * w1 ** 2 * np.cos(w1 * t), -0.1 * w2 ** 2 * np.sin(w2 * t), 0.0])
        st = pl.state
        a_ref = ad + 60.0 * (xd - st.pose) + 40.0 * (vd - st.pose_dot)
        M, c, g = model.joint_space_dynamics(st.pose, st.pose_dot)
        thdd = (model.jacobian(st.pose) @ a_ref + model.jacobian_dot(st.pose, st.pose_dot)
                @ st.pose_dot)
        pl.step(M @ thdd + c + g)
        traj.append(pl.state.pose.copy())
    return np.array(traj)


def test_halving_the_integration_step_changes_a_butterfly_run_by_less_than_1e6_m():
    a = _computed_torque_run(1)
    b = _computed_torque_run(2)
    assert np.max(np.abs(a[:, :2] - b[:, :2])) < 1e-6
    # and the run did follow the path (the comparison is not between two resting robots)
    assert np.ptp(a[:, 1]) > 0.15


def test_saturation_and_command_validation():
    pl = Plant(config=load_plant_config(torque_limit=[5.0, 5.0, 5.0]))
    r = pl.step([10.0, -1.0, -7.0])
    assert r.saturated and list(r.saturated_joints) == [True, False, True]
    np.testing.assert_allclose(r.applied_torque, [5.0, -1.0, -5.0])
    np.testing.assert_allclose(pl.sensors().joint_effort, [5.0, -1.0, -5.0])
    assert pl.saturated_steps == 1
    for bad in ([1.0, 2.0], [np.nan, 0, 0], "abc", np.array([0.0, np.inf, 0.0]),
                np.zeros((3, 1)), np.array([1, -1, "x"], dtype=object), None):
        with pytest.raises(TorqueCommandError):
            pl.step(bad)


def test_every_form_of_a_torque_command_steps_the_same():
    """A float64 array goes to the kernel as it is; a list, an int or float32 array and a
    strided float64 view are converted first: all five give the same state, bit for bit."""
    cmd = [1.5, -2.0, 3.0]
    forms = [np.array(cmd), cmd, np.array([3, -4, 6])[::1] / 2, np.array(cmd, dtype=np.float32),
             np.array([1.5, 0.0, -2.0, 0.0, 3.0, 0.0])[::2]]
    states = []
    for form in forms:
        pl = Plant()
        r = pl.step(form)
        states.append((pl._s.copy(), r.applied_torque, pl.sensors().joint_acceleration))
    for st in states[1:]:
        for a, b in zip(states[0], st, strict=True):
            assert np.array_equal(a, b)


def test_sensors_match_the_model():
    robot = load_robot_params(gravity=[0.0, -9.81])
    model = Rrr3Model(robot)
    pl = Plant(robot=robot, disturbance={"model": "harmonic", "joint": 2, "amplitude": 3.0,
                                         "omega": 50.0})
    pl.reset(pl.state.pose, V0)
    tau = np.array([1.0, -2.0, 0.5])
    for _ in range(7):
        pl.step(tau)
    s = pl.sensors()
    np.testing.assert_allclose(s.joint_position, model.inverse_kinematics(s.pose), atol=1e-14)
    np.testing.assert_allclose(s.joint_velocity, model.jacobian(s.pose) @ s.pose_dot, atol=1e-13)
    np.testing.assert_allclose(s.joint_angles, model.joint_angles(s.pose), atol=1e-14)
    np.testing.assert_allclose(s.disturbance, [0.0, 3.0 * np.sin(50.0 * s.t), 0.0], atol=1e-14)
    thdd, xdd = model.forward_dynamics(s.pose, s.pose_dot, s.joint_effort + s.disturbance)
    np.testing.assert_allclose(s.joint_acceleration, thdd, rtol=1e-10, atol=1e-12)
    np.testing.assert_allclose(s.pose_ddot, xdd, rtol=1e-10, atol=1e-12)
    np.testing.assert_allclose(plant_rhs(s.t, np.r_[s.pose, s.pose_dot], s.joint_effort, pl._p,
                                         pl.disturbance)[3:], xdd, rtol=1e-10, atol=1e-12)
    assert s.step == 7 and s.t == pytest.approx(7e-3)


def test_bad_configuration_and_unreachable_start():
    with pytest.raises(PlantConfigError):
        load_plant_config(integrator="euler")
    with pytest.raises(PlantConfigError):
        load_plant_config(substeps=0)
    with pytest.raises(PlantConfigError):
        load_plant_config(disturbance={"model": "wind"})
    with pytest.raises(PlantConfigError):
        load_plant_config(bogus=1)
    with pytest.raises(PlantStateError):
        Plant().reset([3.0, 3.0, 0.0])


def test_leaving_the_workspace_raises_instead_of_nan():
    pl = Plant()
    # from here joint 1 alone drives it out of reach
    pl.reset(np.asarray(pl.robot.home_pose) + [0.1, 0.0, 0.0])
    with pytest.raises(PlantStateError, match="undefined"):
        for _ in range(20000):             # bounded: a constant torque drives it out in ~3 s
            pl.step([3.0, 0.0, 0.0])
    assert np.all(np.isfinite(pl.state.pose))


def _type1_pose(robot):
    """The home pose moved along leg 1 until |P_1 - O_1| = l1 + l2 (leg 1 stretched: type 1)."""
    from rrr3_model import kinematics as kin
    x = np.array(robot.home_pose)
    d = kin.platform_joints(robot, x)[0] - robot.base_positions[0]
    u = np.r_[d / np.linalg.norm(d), 0.0]
    return x + u * (robot.l1 + robot.l2 - np.linalg.norm(d)), u


def _type2_pose(robot):
    """A det A = 0 pose (type 2) at the home centre, by bisection over phi."""
    from scipy.optimize import brentq

    from rrr3_model import kinematics as kin
    x0, y0, _ = robot.home_pose
    def det(ph):
        return np.linalg.det(kin.constraint_matrices(robot, [x0, y0, ph])[0])
    return np.array([x0, y0, brentq(det, 2.7, 2.8, xtol=1e-15)])


def _margins(plant):
    m = np.empty(2)
    assert cf.margin_terms(*plant.state.pose, plant._p, m) == cf.OK
    return m


@pytest.mark.parametrize("kind", ["type1", "type2"])
def test_plant_stops_before_a_singularity(kind):
    pl = Plant()
    stop = pl.config.singularity_stop_margin
    assert stop == load_plant_config().singularity_stop_margin == 1e-3      # the packaged value
    if kind == "type1":                # drift slowly into the stretched leg 1
        xs, u = _type1_pose(pl.robot)
        pl.reset(xs - 2e-3 * u, 0.02 * u)
    else:                              # rotate slowly through det A = 0 (smooth in pose space)
        xs = _type2_pose(pl.robot)
        pl.reset(xs + [0.0, 0.0, 0.02], [0.0, 0.0, -0.05])
    with pytest.raises(PlantStateError, match=r"margins type 1 = .*type 2 = .*below "
                                              r"singularity_stop_margin = 1\.000e-03"):
        for _ in range(3000):          # bounded: reached after ~0.2 s (type 1), ~0.36 s (type 2)
            pl.step(np.zeros(3))
    assert 0.05 < pl.t < 1.0
    assert np.min(_margins(pl)) >= stop             # the state stays at the last accepted step
    with pytest.raises(PlantStateError, match="singularity_stop_margin"):
        pl.step(np.zeros(3))                        # and stays refused
    with pytest.raises(PlantStateError, match="cannot start"):
        pl.reset(xs + ([0.0, 0.0, 1e-5] if kind == "type2" else -1e-9 * u))


def test_singularity_stop_margin_zero_lets_the_plant_cross_a_type2_singularity():
    # what the stop hides: with 0 the Cartesian plant rotates through det A = 0 (no exact hit)
    pl = Plant(config=load_plant_config(singularity_stop_margin=0.0))
    xs = _type2_pose(pl.robot)
    pl.reset(xs + [0.0, 0.0, 0.02], [0.0, 0.0, -0.05])
    for _ in range(1000):
        pl.step(np.zeros(3))
    assert pl.state.pose[2] < xs[2] - 0.01 and _margins(pl)[1] > 0.01
    with pytest.raises(PlantConfigError):
        load_plant_config(singularity_stop_margin=-1e-3)
    with pytest.raises(PlantConfigError):
        load_plant_config(singularity_stop_margin=1.0)


def test_sensors_report_the_singularity_margins_of_the_current_pose():
    """Sensors.singularity_margins (the stop check's margin_terms, eigenvalues of Ah^T Ah) equals
    rrr3_model.kinematics.singularity_margins (an SVD of Ah) at the start and along a run."""
    from rrr3_model.kinematics import singularity_margins

    pl = Plant()
    pl.reset(pl.robot.home_pose, V0)
    for k in range(200):
        s = pl.sensors()
        if k % 50 == 0:
            np.testing.assert_allclose(s.singularity_margins, singularity_margins(pl.robot, s.pose),
                                       rtol=1e-9, atol=1e-12)
        pl.step(np.zeros(3))
    assert s.singularity_margins.shape == (2,) and not np.array_equal(
        s.singularity_margins, Plant().sensors().singularity_margins)  # it follows the pose
