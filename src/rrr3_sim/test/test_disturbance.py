"""Disturbance models (none, harmonic, harmonics, step, band-limited noise) and their
configuration."""
import numpy as np
import pytest
from scipy import signal

from rrr3_sim.disturbance import disturbance_from_config
from rrr3_sim.errors import PlantConfigError


def test_none_and_harmonic():
    t = np.linspace(0, 1, 101)
    assert np.all(disturbance_from_config(None).sample(t) == 0)
    d = disturbance_from_config({"model": "harmonic", "joint": 1, "amplitude": 20.0, "omega": 50.0})
    assert d.name == "harmonic"
    np.testing.assert_allclose(d.sample(t)[:, 0], 20 * np.sin(50 * t))
    np.testing.assert_allclose(d.sample(t)[:, 1:], 0.0)
    np.testing.assert_allclose(d(0.3), [20 * np.sin(15.0), 0, 0])


def test_harmonics_and_step():
    d = disturbance_from_config({"model": "harmonics", "components": [
        {"joint": 1, "amplitude": 2.0, "omega": 3.0}, {"joint": 3, "amplitude": 1.0, "omega": 5.0,
                                                       "phase": 0.5}]})
    t = np.array([0.0, 0.7])
    np.testing.assert_allclose(d.sample(t), np.column_stack(
        [2 * np.sin(3 * t), 0 * t, np.sin(5 * t + 0.5)]))
    s = disturbance_from_config({"model": "step", "time": 1.0, "value": [1.0, -2.0, 0.0]})
    np.testing.assert_allclose(s.sample([0.999, 1.0, 2.0]), [[0, 0, 0], [1, -2, 0], [1, -2, 0]])


def test_noise_is_seeded_band_limited_and_scaled():
    cfg = {"model": "noise", "std": [2.0, 0.0, 0.5], "cutoff_hz": 20.0, "seed": 7}
    a = disturbance_from_config(cfg)
    b = disturbance_from_config(cfg)
    t = np.arange(0, 20.0, 1e-3)
    xa = a.sample(t)
    # same seed -> same signal, also when evaluated piecewise in another order of calls
    xb = np.vstack([b.sample(t[:5000]), b.sample(t[5000:])])
    np.testing.assert_array_equal(xa, xb)
    other = disturbance_from_config(dict(cfg, seed=8)).sample(t)
    assert np.max(np.abs(other - xa)) > 0.5
    assert np.all(xa[:, 1] == 0.0)
    std = np.std(xa[2000:], axis=0)
    assert std[0] == pytest.approx(2.0, rel=0.15) and std[2] == pytest.approx(0.5, rel=0.15)
    f, pxx = signal.welch(xa[:, 0], fs=1000.0, nperseg=2048)
    assert np.sum(pxx[f > 60]) < 1e-3 * np.sum(pxx[f < 20])


@pytest.mark.parametrize("cfg", [{"model": "harmonic", "joint": 0},
                                 {"model": "harmonic", "joint": 4},
                                 {"model": "step", "value": [1, 2]},
                                 {"model": "harmonics", "components": []},
                                 {"model": "noise", "cutoff_hz": 5000.0}, {"joint": 1},
                                 {"model": "harmonic", "frequency": 3.0}])
def test_bad_configs_raise(cfg):
    with pytest.raises(PlantConfigError):
        disturbance_from_config(cfg)


def test_the_papers_disturbance_is_named_once_in_yaml():
    from rrr3_sim.disturbance import disturbance_names, named_disturbance

    assert {"none", "harmonic"} <= set(disturbance_names())
    cfg = named_disturbance("harmonic")
    t = np.linspace(0.0, 0.3, 31)
    d = disturbance_from_config(cfg).sample(t)
    # paper Sec. 4: 20 sin 50t N m, joint 1
    np.testing.assert_allclose(d[:, 0], 20.0 * np.sin(50.0 * t))
    np.testing.assert_allclose(d[:, 1:], 0.0)
    cfg["amplitude"] = 0.0                              # a fresh copy each call
    assert named_disturbance("harmonic")["amplitude"] == 20.0
    with pytest.raises(PlantConfigError, match="harmonic"):
        named_disturbance("wind")
    with pytest.raises(PlantConfigError):               # the class holds no paper values
        disturbance_from_config({"model": "harmonic"})
