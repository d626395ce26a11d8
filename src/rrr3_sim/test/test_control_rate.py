"""ControlRate: the samples of a sampled-data run (plant steps per control period, the period,
which steps are samples) and its refusals (pure core, no ROS)."""

import pytest

from rrr3_sim.control_rate import ControlRate
from rrr3_sim.errors import ControlRateError, SimError


def test_zero_is_the_plant_rate_every_step_a_sample():
    r = ControlRate(1e-3, 0.0)
    assert r.every == 1 and r.period == 1e-3 and r.rate_hz == pytest.approx(1000.0)
    assert all(r.is_sample(k) and r.sample_index(k) == k for k in range(10))
    assert ControlRate(1e-3, 1000.0).every == 1


@pytest.mark.parametrize(("rate", "every"), [(500.0, 2), (250.0, 4), (200.0, 5), (100.0, 10),
                                             (1.0, 1000)])
def test_a_divisor_of_the_plant_rate_gives_that_many_plant_steps_a_sample(rate, every):
    r = ControlRate(1e-3, rate)
    assert r.every == every
    assert r.period == pytest.approx(1.0 / rate, rel=1e-12)
    samples = [k for k in range(3 * every + 1) if r.is_sample(k)]
    assert samples == [0, every, 2 * every, 3 * every]
    assert [r.sample_index(k) for k in (0, every - 1, every, 2 * every + 1)] == [0, 0, 1, 2]


@pytest.mark.parametrize("rate", [300.0, 2000.0, 999.0, -250.0, float("nan")])
def test_a_rate_that_does_not_divide_the_plant_rate_is_refused_with_the_numbers(rate):
    with pytest.raises(ControlRateError) as err:
        ControlRate(1e-3, rate)
    assert isinstance(err.value, SimError) and "control_rate_hz" in str(err.value)


def test_the_message_names_the_ratio_and_rates_that_work():
    with pytest.raises(ControlRateError, match=r"3\.33333.*not a whole number.*500, 250"):
        ControlRate(1e-3, 300.0)


def test_a_bad_plant_step_is_refused():
    with pytest.raises(ControlRateError, match="dt"):
        ControlRate(0.0, 100.0)


def test_the_watchdog_must_allow_more_than_a_control_period():
    r = ControlRate(1e-3, 10.0)  # 100 ms periods
    with pytest.raises(ControlRateError, match="watchdog_timeout"):
        r.check_watchdog(0.05)
    r.check_watchdog(0.2)
    ControlRate(1e-3, 0.0).check_watchdog(0.05)
