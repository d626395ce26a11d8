"""The model's numbers are pinned: every public function of ``kinematics``, ``dynamics``,
``Rrr3Model`` and the ``closed_form`` kernels, at a fixed set of poses, velocities and torques,
equals the values stored in ``data/pinned_values.npz`` to 1e-12 (absolute, or relative for values
above 1) at the 16 states well inside the workspace (both singularity margins > 0.05). At the 6
states nearer a singularity (margin 0.009 to 0.02) the problems are ill-conditioned (cond Mx ~ 1e4,
|J| ~ 250, J_dot ~ 1e6): another order of the same operations moves the last digits of the inputs
and the results by up to ~2e-8 relative (forward dynamics' theta''), so they are pinned to 1e-7
relative, which still catches any change of a formula. A second test shows where those
differences come from: each is at most 16 times what a change of one ulp in one pose coordinate
makes of the same value, and there such a change alone moves some values by more than 1e-9
relative. Agreement to 1e-12 at those states is below the problem's conditioning for any two
orders of the operations.

The stored values were computed by the model before its numpy functions became a layer over the
compiled kernels (one source per formula), so this test shows that the change kept the numbers.
Regenerate them only for an intended change of the model's results:

    python src/rrr3_model/test/test_pinned_values.py --write
"""

from __future__ import annotations

import sys
from pathlib import Path

import numpy as np
import pytest

from rrr3_model import Rrr3Model, load_robot_params
from rrr3_model import closed_form as cf
from rrr3_model import dynamics as dyn
from rrr3_model import kinematics as kin
from rrr3_model.errors import UnreachablePoseError

DATA = Path(__file__).resolve().parent / "data" / "pinned_values.npz"
TOL = 1e-12
#: the tolerance (relative above 1) at the states near a singularity (module docstring)
NEAR_TOL = 1e-7
#: at the states near a singularity: a difference at most this many times the change of one ulp in
#: one pose coordinate (test_near_a_singularity_...)
ULP_FACTOR = 16.0
#: the number of states well inside the workspace (the first ones; the rest are near ones)
N_FAR = 16
#: the values computed once, not per state
ONCE = ("kin.wrap_angle", "dyn.body_mass_matrix", "dyn.gravity_wrench", "model.assembly_modes")


def _states(model: Rrr3Model):
    """Poses (n, 3): N_FAR = 16 well inside the workspace (both margins > 0.05) and 6 nearer a
    singularity (smaller margin in [0.003, 0.02]); velocities, joint rates and torques (n, 3)."""
    rng = np.random.default_rng(20)
    home = np.asarray(model.params.home_pose)
    far: list[np.ndarray] = []
    near: list[np.ndarray] = []
    for _ in range(200000):
        x = home + rng.uniform([-0.25, -0.25, -0.8], [0.25, 0.25, 0.8])
        try:
            m = float(np.min(kin.singularity_margins(model.params, x)))
        except UnreachablePoseError:
            continue
        if m > 0.05 and len(far) < N_FAR:
            far.append(x)
        elif 0.003 <= m <= 0.02 and len(near) < 6:
            near.append(x)
        if len(far) == N_FAR and len(near) == 6:
            break
    poses = np.array(far + near)
    n = len(poses)
    vel = rng.normal(size=(n, 3)) * [0.3, 0.3, 1.0]
    rates = rng.normal(size=(n, 3))
    tau = rng.normal(size=(n, 3)) * 5.0
    return poses, vel, rates, tau


def _model() -> Rrr3Model:
    return Rrr3Model(load_robot_params(gravity=[0.0, -9.81]))


def compute(states: tuple[np.ndarray, ...] | None = None) -> dict[str, np.ndarray]:
    """Every pinned quantity, by name (arrays stacked over the states); ``states``: (poses, vel,
    rates, tau) instead of ``_states``."""
    model = _model()
    p = model.params
    poses, vel, rates, tau = _states(model) if states is None else states
    out: dict[str, list] = {}

    def put(name, value):
        out.setdefault(name, []).append(np.array(value, dtype=float))

    for x, xd, thd, t in zip(poses, vel, rates, tau, strict=True):
        theta = kin.inverse_kinematics(p, x)
        put("kin.platform_joints", kin.platform_joints(p, x))
        put("kin.elbows", kin.elbows(p, theta))
        put("kin.inverse_kinematics", theta)
        put("kin.loop_closure_residual", kin.loop_closure_residual(p, x, theta + 0.01))
        A, b = kin.constraint_matrices(p, x)
        put("kin.constraint_matrices.A", A)
        put("kin.constraint_matrices.b", b)
        A_dot, b_dot = kin.constraint_matrices_dot(p, x, xd)
        put("kin.constraint_matrices_dot.A", A_dot)
        put("kin.constraint_matrices_dot.b", b_dot)
        put("kin.jacobian", kin.jacobian(p, x))
        put("kin.jacobian_dot", kin.jacobian_dot(p, x, xd))
        put("kin.joint_angles", kin.joint_angles(p, x))
        put("kin.joint_rates", kin.joint_rates(p, x, xd))
        put("kin.joint_rates.measured", kin.joint_rates(p, x, xd, theta_dot=thd))
        put("kin.singularity_margins", kin.singularity_margins(p, x))
        put("dyn.twist_map", dyn.twist_map(p, x))
        put("dyn.twist_bias", dyn.twist_bias(p, x, xd))
        for name, v in zip("Mcg", dyn.cartesian_dynamics_noc(p, x, xd), strict=True):
            put(f"dyn.cartesian_dynamics_noc.{name}", v)
        for name, v in zip("Mcg", dyn.joint_space_dynamics_noc(p, x, xd), strict=True):
            put(f"dyn.joint_space_dynamics_noc.{name}", v)
        for name, v in zip("Mcg", model.cartesian_dynamics(x, xd), strict=True):
            put(f"model.cartesian_dynamics.{name}", v)
        for name, v in zip("Mcg", model.joint_space_dynamics(x, xd, min_margin=0.0), strict=True):
            put(f"model.joint_space_dynamics.{name}", v)
        thdd, xdd = model.forward_dynamics(x, xd, t)
        put("model.forward_dynamics.theta_ddot", thdd)
        put("model.forward_dynamics.pose_ddot", xdd)
        put("model.kinetic_energy", model.kinetic_energy(x, xd))
        put("model.potential_energy", model.potential_energy(x))
        put("model.inverse_kinematics", model.inverse_kinematics(x))
        put("model.jacobian", model.jacobian(x))
        put("model.jacobian_dot", model.jacobian_dot(x, xd))
        put("model.joint_angles", model.joint_angles(x))
        put("model.singularity_margins", model.singularity_margins(x))
        seed = x + 0.004 * np.array([1.0, -1.0, 2.0])
        put("model.direct_kinematics", model.direct_kinematics(theta, seed))
        put("model.direct_kinematics_fast", model.direct_kinematics_fast(theta, seed))
        for tag, terms in (("pose_dot", model.control_terms(x, xd)),
                           ("theta_dot", model.control_terms(x, theta_dot=thd))):
            for name, v in zip(terms._fields, terms, strict=True):
                put(f"model.control_terms.{tag}.{name}", v)
        # the kernels themselves
        s = np.concatenate([x, xd])
        J, Mx = np.empty((3, 3)), np.empty((3, 3))
        jdxd, cx, gx, th, thv = (np.empty(3) for _ in range(5))
        assert cf.dynamics_terms(s, model.packed, J, jdxd, Mx, cx, gx, th, thv) == cf.OK
        for name, v in (("J", J), ("jdxd", jdxd), ("Mx", Mx), ("cx", cx), ("gx", gx),
                        ("theta", th), ("thetad", thv)):
            put(f"cf.dynamics_terms.{name}", v)
        ds, thdd_k = np.empty(6), np.empty(3)
        assert cf.state_derivative(s, t, model.packed, ds, thdd_k) == cf.OK
        put("cf.state_derivative.ds", ds)
        put("cf.state_derivative.thetadd", thdd_k)
        energy = np.empty(2)
        assert cf.energy_terms(s, model.packed, energy) == cf.OK
        put("cf.energy_terms", energy)
        margins = np.empty(2)
        assert cf.margin_terms(x[0], x[1], x[2], model.packed, margins) == cf.OK
        put("cf.margin_terms", margins)
        q9, thd9 = np.empty(9), np.empty(3)
        assert cf.joint_angle_terms(s, model.packed, q9, thd9) == cf.OK
        put("cf.joint_angle_terms.q9", q9)
        put("cf.joint_angle_terms.thetad", thd9)
        Jd = np.empty((3, 3))
        assert cf.jacobian_dot_terms(x[0], x[1], x[2], xd[0], xd[1], xd[2], model.packed,
                                     Jd) == cf.OK
        put("cf.jacobian_dot_terms", Jd)
    put("kin.wrap_angle", kin.wrap_angle(np.linspace(-20.0, 20.0, 101)))
    put("dyn.body_mass_matrix", dyn.body_mass_matrix(p))
    put("dyn.gravity_wrench", dyn.gravity_wrench(p))
    home = np.asarray(p.home_pose)
    put("model.assembly_modes", model.assembly_modes(model.inverse_kinematics(home)))
    return {k: np.stack(v) for k, v in out.items()}


@pytest.fixture(scope="module")
def pinned():
    if not DATA.exists():
        pytest.fail(f"{DATA} is missing: the pinned values are part of the test")
    with np.load(DATA) as data:
        return dict(data)


@pytest.fixture(scope="module")
def states():
    return _states(_model())


@pytest.fixture(scope="module")
def now(states):
    return compute(states)


def test_every_pinned_value_is_unchanged(pinned, now):
    assert sorted(now) == sorted(pinned)
    for name, ref in pinned.items():
        assert now[name].shape == ref.shape, name
        per_state = name not in ONCE
        far = slice(0, N_FAR) if per_state else slice(None)
        np.testing.assert_allclose(now[name][far], ref[far], rtol=TOL, atol=TOL, err_msg=name)
        if per_state:
            np.testing.assert_allclose(now[name][N_FAR:], ref[N_FAR:], rtol=NEAR_TOL,
                                       atol=NEAR_TOL, err_msg=name)
    assert len(pinned) > 60 and pinned["kin.jacobian"].shape == (22, 3, 3)


def test_near_a_singularity_each_value_moves_only_as_far_as_a_few_ulp_of_the_pose_move_it(
        pinned, states, now):
    """At the states near a singularity, a value that differs from its pinned one by more than
    1e-12 (relative above 1) differs by at most ULP_FACTOR times what a change of one ulp in one
    pose coordinate changes it by: the difference is the problem's conditioning acting on
    rounding, not a changed formula. And the conditioning is real: there a one-ulp change of the
    pose alone moves some value by more than 1e-9 relative, far above the 1e-12 that the states
    inside the workspace meet."""
    near = tuple(a[N_FAR:] for a in states)
    base = {name: v[N_FAR:] for name, v in now.items() if name not in ONCE}
    spread = {name: np.zeros_like(v) for name, v in base.items()}
    for k in range(3):
        for direction in (np.inf, -np.inf):
            poses = near[0].copy()
            poses[:, k] = np.nextafter(poses[:, k], direction)
            moved = compute((poses, *near[1:]))
            for name in base:  # each state's values depend on that state only
                spread[name] = np.maximum(spread[name], np.abs(moved[name] - base[name]))
    worst_spread = 0.0
    for name, ref in pinned.items():
        if name in ONCE:
            continue
        scale = np.maximum(1.0, np.abs(ref[N_FAR:]))
        diff = np.abs(base[name] - ref[N_FAR:]) / scale
        moved_by = spread[name] / scale
        worst_spread = max(worst_spread, float(moved_by.max()))
        off = diff > TOL
        assert np.all(diff[off] <= ULP_FACTOR * moved_by[off]), (
            name, float(diff.max()), float(moved_by[off].min()) if off.any() else 0.0)
    assert worst_spread > 1e-9


if __name__ == "__main__":
    if sys.argv[1:] != ["--write"]:
        sys.exit(f"usage: python {Path(__file__).name} --write  (stores today's values in {DATA})")
    DATA.parent.mkdir(exist_ok=True)
    values = compute()
    # numpy's stub types **kwds as if a key could be its allow_pickle flag; these are array names
    np.savez_compressed(DATA, **values)  # type: ignore[arg-type]
    print(f"wrote {len(values)} arrays to {DATA}")
