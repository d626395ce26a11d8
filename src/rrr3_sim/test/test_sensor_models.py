"""Sensor models: defaults exact and bit-identical, each model against its
formula,
seeded noise reproducible."""

import math
from typing import Any

import numpy as np
import pytest

from rrr3_sim.errors import PlantConfigError
from rrr3_sim.plant import Plant, load_plant_config
from rrr3_sim.sensor_models import SensorModel, load_sensor_config

DT = 1e-3


def _stream(n=400, seed=1):
    rng = np.random.default_rng(seed)
    t = np.arange(n) * DT
    pos = np.stack([0.3 * np.sin(2 * t), 0.2 * np.cos(3 * t), 0.1 * t], axis=1)
    vel = np.stack([0.6 * np.cos(2 * t), -0.6 * np.sin(3 * t), 0.1 + 0 * t], axis=1)
    acc = np.stack([-1.2 * np.sin(2 * t), -1.8 * np.cos(3 * t), 0 * t], axis=1)
    eff = rng.normal(size=(n, 3))
    return pos, vel, acc, eff


def _run(model, stream):
    return [
        tuple(np.array(a) for a in model.measure(k, *(s[k] for s in stream)))
        for k in range(len(stream[0]))
    ]


def test_defaults_are_exact_and_return_the_plants_arrays():
    cfg = load_sensor_config()
    assert cfg.exact
    m = SensorModel(cfg, DT)
    arrays = tuple(np.arange(3.0) + i for i in range(4))
    out = m.measure(0, *arrays)
    assert all(o is a for o, a in zip(out, arrays, strict=True))
    plain = Plant(load_plant_config())
    modelled = Plant(load_plant_config(), sensor_model=SensorModel(cfg, DT))
    for _ in range(20):
        a, b = plain.sensors(), modelled.sensors()
        for name in ("joint_position", "joint_velocity", "joint_acceleration", "joint_effort"):
            np.testing.assert_array_equal(getattr(a, name), getattr(b, name))
        plain.step([1.0, -0.5, 0.2])
        modelled.step([1.0, -0.5, 0.2])


def test_encoder_velocity_and_acceleration_differences():
    stream = _stream()
    counts = 4096
    q = 2 * math.pi / counts
    m = SensorModel(
        load_sensor_config(
            encoder_counts_per_rev=counts, velocity="difference", acceleration="finite_difference"
        ),
        DT,
    )
    out = _run(m, stream)
    pos = np.array([o[0] for o in out])
    vel = np.array([o[1] for o in out])
    acc = np.array([o[2] for o in out])
    np.testing.assert_allclose(pos, np.round(stream[0] / q) * q, rtol=0, atol=1e-15)
    assert np.max(np.abs(pos - stream[0])) <= q / 2 + 1e-15
    np.testing.assert_array_equal(vel[0], stream[1][0])  # no predecessor: exact
    np.testing.assert_allclose(vel[1:], np.diff(pos, axis=0) / DT, rtol=1e-12)
    np.testing.assert_array_equal(acc[0], stream[2][0])
    np.testing.assert_allclose(acc[1:], np.diff(vel, axis=0) / DT, rtol=1e-12)
    np.testing.assert_array_equal(np.array([o[3] for o in out]), stream[3])  # torque exact
    # the same step asked twice: the same values, no state advanced
    again = m.measure(len(stream[0]) - 1, *(s[-1] for s in stream))
    np.testing.assert_array_equal(again[2], acc[-1])


def test_accelerometer_and_torque_noise_statistics_and_seed():
    n = 20000
    stream = _stream(n)
    kw: dict[str, Any] = dict(
        acceleration="accelerometer",
        accelerometer_noise_density=0.02,
        accelerometer_bias=[0.5, 0.0, -0.1],
        torque="noisy",
        torque_noise_std=0.3,
        seed=7,
    )
    out = _run(SensorModel(load_sensor_config(**kw), DT), stream)
    acc_err = np.array([o[2] for o in out]) - stream[2]
    eff_err = np.array([o[3] for o in out]) - stream[3]
    np.testing.assert_allclose(acc_err.mean(axis=0), [0.5, 0.0, -0.1], atol=0.03)
    np.testing.assert_allclose(
        acc_err.std(axis=0), 0.02 / math.sqrt(DT), rtol=0.03
    )  # 0.632 rad/s^2
    np.testing.assert_allclose(eff_err.std(axis=0), 0.3, rtol=0.03)
    np.testing.assert_array_equal(np.array([o[0] for o in out]), stream[0])
    same = _run(SensorModel(load_sensor_config(**kw), DT), stream)
    np.testing.assert_array_equal(np.array([o[2] for o in same]), np.array([o[2] for o in out]))
    other = _run(SensorModel(load_sensor_config(**{**kw, "seed": 8}), DT), stream)
    assert not np.array_equal(np.array([o[2] for o in other]), np.array([o[2] for o in out]))


@pytest.mark.parametrize(
    "kw",
    [
        dict(velocity="kalman"),
        dict(acceleration="exactly"),
        dict(torque="x"),
        dict(encoder_counts_per_rev=-1),
        dict(encoder_counts_per_rev=1.5),
        dict(torque_noise_std=-0.1),
        dict(accelerometer_bias=[0.0, 1.0]),
        dict(seed=-1),
        dict(accelerometer_noise_density=float("nan")),
        dict(nope=1),
    ],
)
def test_bad_sensor_config_is_refused(kw):
    with pytest.raises(PlantConfigError):
        load_sensor_config(**kw)
