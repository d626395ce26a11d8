"""Sensor models of the active joints: what the simulator reports as measured
joint angle, velocity, acceleration and torque, from the plant's exact values. Pure numpy.

Parameters (``SensorConfig``, packaged ``config/sensors.yaml``; defaults = exact sensors, which
return the plant's arrays unchanged, so every earlier result is bit-identical):

    encoder_counts_per_rev  N > 0: theta_m = round(theta / q) q with q = 2 pi / N; 0: exact
    velocity                exact | difference: v_k = (theta_m,k - theta_m,k-1) / dt
    acceleration            exact | finite_difference: a_k = (v_k - v_(k-1)) / dt (measured v)
                            | accelerometer: a_k = theta''_k + bias + n_k,
                              n_k ~ N(0, density^2 / dt)
    torque                  exact | noisy: Q_k = Q + e_k, e_k ~ N(0, torque_noise_std^2)
    seed                    numpy default_rng seed; per step: accelerometer (3), then torque (3)

At the first sample (k = 0) a difference has no predecessor: the exact value is reported (the start
state is known). ``SensorModel.measure(k, ...)`` is called once per step index; calling it again for
the same k returns the same values (the simulator reads its sensors more than once per step).
"""

from __future__ import annotations

import dataclasses
import math
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np
import yaml

from rrr3_model.jit import interpreted, njit
from rrr3_model.schema import Schema, file_values, load_schema
from rrr3_model.yaml_files import read_yaml

from .errors import PlantConfigError

__all__ = [
    "VELOCITY_MODELS",
    "ACCELERATION_MODELS",
    "TORQUE_MODELS",
    "SensorConfig",
    "sensor_schema",
    "load_sensor_config",
    "SensorModel",
    "measure_kernel",
    "ACCELERATION_CODES",
]

VELOCITY_MODELS = ("exact", "difference")
ACCELERATION_MODELS = ("exact", "finite_difference", "accelerometer")
TORQUE_MODELS = ("exact", "noisy")
#: the acceleration model's code in ``measure_kernel``
ACCELERATION_CODES = {name: i for i, name in enumerate(ACCELERATION_MODELS)}


@njit
def measure_kernel(first: bool, position: np.ndarray, velocity: np.ndarray,
                   acceleration: np.ndarray, effort: np.ndarray, prev_pos: np.ndarray,
                   prev_vel: np.ndarray, quantum: float, velocity_difference: bool, acc_code: int,
                   dt: float, bias: np.ndarray, acc_noise: np.ndarray, torque_noisy: bool,
                   eff_noise: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    """The measured (position, velocity, acceleration, effort) (3,) each of ``SensorModel`` from
    the exact values (float arrays (3,)), the previous measured position and velocity (ignored
    when ``first``), the encoder quantum [rad] (0: exact), velocity by difference or exact, the
    acceleration model (ACCELERATION_CODES), dt [s], the accelerometer bias (3,) and noise (3,)
    (already scaled), and the torque noise (3,) [N m] (used if torque_noisy). Run interpreted by
    ``SensorModel`` and compiled by the fast closed loop: one source."""
    pos = position
    if quantum != 0.0:
        pos = np.round(pos / quantum) * quantum
    vel = (pos - prev_pos) / dt if velocity_difference and not first else velocity
    if acc_code == 1 and not first:
        acc = (vel - prev_vel) / dt
    elif acc_code == 2:
        acc = acceleration + bias + acc_noise
    else:
        acc = acceleration
    eff = effort + eff_noise if torque_noisy else effort
    return pos, vel, acc, eff


@dataclass(frozen=True)
class SensorConfig:
    """The parameters of the module docstring (no defaults: ``load_sensor_config``).

    encoder_counts_per_rev [counts/rev] (0 = exact); velocity, acceleration, torque: model names;
    accelerometer_noise_density [rad/s^2/sqrt(Hz)]; accelerometer_bias (3,) [rad/s^2];
    torque_noise_std [N m]; seed (int >= 0).
    """

    encoder_counts_per_rev: int
    velocity: str
    acceleration: str
    accelerometer_noise_density: float
    accelerometer_bias: tuple[float, float, float]
    torque: str
    torque_noise_std: float
    seed: int

    def __post_init__(self) -> None:
        n = self.encoder_counts_per_rev
        if isinstance(n, bool) or not isinstance(n, (int, float)) or n != int(n) or n < 0:
            raise PlantConfigError(
                f"sensors: encoder_counts_per_rev must be an integer >= 0, got {n!r}"
            )
        object.__setattr__(self, "encoder_counts_per_rev", int(n))
        for name, choices in (
            ("velocity", VELOCITY_MODELS),
            ("acceleration", ACCELERATION_MODELS),
            ("torque", TORQUE_MODELS),
        ):
            if getattr(self, name) not in choices:
                raise PlantConfigError(
                    f"sensors: {name} {getattr(self, name)!r} is not one of {choices}"
                )
        for name in ("accelerometer_noise_density", "torque_noise_std"):
            v = getattr(self, name)
            if (
                isinstance(v, bool)
                or not isinstance(v, (int, float))
                or not math.isfinite(v)
                or v < 0
            ):
                raise PlantConfigError(f"sensors: {name} must be a number >= 0, got {v!r}")
            object.__setattr__(self, name, float(v))
        try:
            bias = tuple(float(b) for b in self.accelerometer_bias)
        except (TypeError, ValueError):
            bias = ()
        if len(bias) != 3 or not all(math.isfinite(b) for b in bias):
            raise PlantConfigError(
                f"sensors: accelerometer_bias must be 3 numbers, got {self.accelerometer_bias!r}"
            )
        object.__setattr__(self, "accelerometer_bias", bias)
        s = self.seed
        if isinstance(s, bool) or not isinstance(s, (int, float)) or s != int(s) or s < 0:
            raise PlantConfigError(f"sensors: seed must be an integer >= 0, got {s!r}")
        object.__setattr__(self, "seed", int(s))

    @property
    def exact(self) -> bool:
        """True when every sensor is exact (the model returns the plant's values unchanged)."""
        return (
            self.encoder_counts_per_rev == 0
            and self.velocity == "exact"
            and self.acceleration == "exact"
            and self.torque == "exact"
        )


def sensor_schema() -> Schema:
    """The schema of SensorConfig (config/sensors.yaml: the simulator's ``sensors.*``), read
    once."""
    if not _SCHEMA:
        _SCHEMA.append(load_schema("rrr3_sim", "sensors"))
    return _SCHEMA[0]


_SCHEMA: list = []


def load_sensor_config(path: str | Path | None = None, **overrides: Any) -> SensorConfig:
    """SensorConfig from YAML (default: the packaged config/sensors.yaml, schema entries; a file
    of entries or of plain ``name: value`` lines) plus overrides; unknown names raise
    PlantConfigError."""
    if path is None:
        data = dict(sensor_schema().defaults)
    else:
        try:
            data = file_values(read_yaml(path) or {})
        except (OSError, yaml.YAMLError) as exc:
            raise PlantConfigError(f"cannot read sensor config {path}: {exc}") from exc
    data.update(overrides)
    names = {f.name for f in dataclasses.fields(SensorConfig)}
    unknown = sorted(set(data) - names)
    if unknown:
        raise PlantConfigError(f"unknown sensor parameter(s) {unknown}; known: {sorted(names)}")
    missing = sorted(names - set(data))
    if missing:
        raise PlantConfigError(f"sensor config {path} lacks {missing}")
    return SensorConfig(**data)


_ZERO3 = np.zeros(3)  # read only


class SensorModel:
    """The measured joint values of the module docstring; ``dt`` the sample period [s]."""

    def __init__(self, config: SensorConfig, dt: float):
        if not (math.isfinite(dt) and dt > 0):
            raise PlantConfigError(f"sensors: dt must be positive, got {dt!r}")
        self.config = config
        self.dt = float(dt)
        c = config
        self._quantum = (
            2.0 * math.pi / c.encoder_counts_per_rev if c.encoder_counts_per_rev else 0.0
        )
        self._acc_std = c.accelerometer_noise_density / math.sqrt(self.dt)
        self._bias = np.asarray(c.accelerometer_bias, dtype=float)
        self.reset()

    def reset(self) -> None:
        """Forget the previous sample and restart the noise generator from the seed."""
        self._rng = np.random.default_rng(self.config.seed)
        self._prev: tuple[np.ndarray, np.ndarray] | None = None
        self._last: tuple[int, tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]] | None = (
            None
        )

    def measure(
        self,
        k: int,
        position: np.ndarray,
        velocity: np.ndarray,
        acceleration: np.ndarray,
        effort: np.ndarray,
    ) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
        """(position, velocity, acceleration, effort) measured at step k from the exact values, each
        (3,) [rad, rad/s, rad/s^2, N m]. Exact sensors return the given arrays themselves."""
        if self._last is not None and self._last[0] == k:
            return self._last[1]
        c = self.config
        if c.exact:
            out = (position, velocity, acceleration, effort)
            self._last = (k, out)
            return out
        prev = self._prev
        first = prev is None or k == 0
        acc_code = ACCELERATION_CODES[c.acceleration]
        # the draws: accelerometer (3), then torque (3), per step
        acc_noise = self._acc_std * self._rng.standard_normal(3) if acc_code == 2 else _ZERO3
        noisy = c.torque == "noisy"
        eff_noise = c.torque_noise_std * self._rng.standard_normal(3) if noisy else _ZERO3
        pos, vel, acc, eff = interpreted(measure_kernel)(
            first,
            np.asarray(position, dtype=float),
            np.asarray(velocity, dtype=float),
            np.asarray(acceleration, dtype=float),
            np.asarray(effort, dtype=float),
            _ZERO3 if prev is None else prev[0],
            _ZERO3 if prev is None else prev[1],
            self._quantum,
            c.velocity == "difference",
            acc_code,
            self.dt,
            self._bias,
            acc_noise,
            noisy,
            eff_noise,
        )
        self._prev = (pos, vel)
        out = (pos, vel, acc, eff)
        self._last = (k, out)
        return out
