"""Disturbance torques on the active joints, d(t) -> (3,) [N m], built from a config mapping.

Models (key ``model``; joints numbered 1..3 as in the paper):

* ``none``: zero.
* ``harmonic``: ``amplitude * sin(omega * t + phase)`` on ``joint`` (paper: 20 sin 50t N m on joint
1).
* ``harmonics``: the sum of ``components``, a list of harmonic mappings.
* ``step``: ``value`` (3,) [N m] from ``time`` [s] on (zero before).
* ``noise``: band-limited Gaussian noise, white noise at ``sample_rate_hz`` through a Butterworth
  low-pass (``order``, ``cutoff_hz``; scipy.signal), scaled to the standard deviation ``std`` (3,)
  [N m] of an ideal band-limited process, deterministic given ``seed``, linearly interpolated
  between its samples (generated in 1 s blocks as time advances, filter state carried over).

Every model is callable, ``d(t)`` -> (3,), has ``sample(times (n,)) -> (n, 3)`` and a ``name``.
Named disturbances (``named_disturbance``: ``none``, ``harmonic`` = the paper's) live once, in the
packaged ``config/disturbances.yaml``; the model classes hold no paper values.
"""

from __future__ import annotations

import functools
from collections.abc import Mapping
from importlib import resources
from pathlib import Path
from typing import Any, cast

import numpy as np
import yaml

from rrr3_model.yaml_files import read_yaml

from .errors import PlantConfigError

__all__ = ["Disturbance", "NoDisturbance", "Harmonic", "Harmonics", "Step", "BandLimitedNoise",
           "disturbance_from_config", "MODEL_NAMES", "named_disturbance", "disturbance_names",
           "HARMONIC_KEYS", "disturbance_parameters", "flat_disturbance_config"]

MODEL_NAMES = ("none", "harmonic", "harmonics", "step", "noise")


class Disturbance:
    """Base class: ``d(t)`` (3,) [N m]; ``sample(times)`` (n, 3)."""

    name = "none"

    def sample(self, times: Any) -> np.ndarray:
        times = np.asarray(times, dtype=float).ravel()
        return np.array([self(t) for t in times]).reshape(times.size, 3)

    def __call__(self, t: float) -> np.ndarray:
        return self.sample(np.array([t]))[0]


class NoDisturbance(Disturbance):
    """Zero torque on every joint."""

    name = "none"

    def sample(self, times: Any) -> np.ndarray:
        return np.zeros((np.asarray(times).size, 3))


def _joint_index(joint: Any) -> int:
    if isinstance(joint, bool) or not isinstance(joint, (int, np.integer)) or not 1 <= joint <= 3:
        raise PlantConfigError(
            f"disturbance joint must be 1, 2 or 3 (paper numbering), got {joint!r}"
        )
    return int(joint) - 1


class Harmonic(Disturbance):
    """amplitude [N m] * sin(omega [rad/s] * t + phase [rad]) on one joint (1..3)."""

    name = "harmonic"

    def __init__(self, joint: int, amplitude: float, omega: float, phase: float = 0.0):
        self.joint = _joint_index(joint)
        self.amplitude, self.omega, self.phase = float(amplitude), float(omega), float(phase)

    def sample(self, times: Any) -> np.ndarray:
        times = np.asarray(times, dtype=float).ravel()
        out = np.zeros((times.size, 3))
        out[:, self.joint] = self.amplitude * np.sin(self.omega * times + self.phase)
        return out


class Harmonics(Disturbance):
    """Sum of ``Harmonic`` components."""

    name = "harmonics"

    def __init__(self, components: Any) -> None:
        self.components = [
            c if isinstance(c, Harmonic) else Harmonic(**_kwargs(c, Harmonic)) for c in components
        ]
        if not self.components:
            raise PlantConfigError("harmonics disturbance needs at least one component")

    def sample(self, times: Any) -> np.ndarray:
        # an array: there is at least one component (__init__)
        return cast(np.ndarray, sum(c.sample(times) for c in self.components))


class Step(Disturbance):
    """value (3,) [N m] for t >= time [s], zero before."""

    name = "step"

    def __init__(self, time: float = 0.0, value: Any = (0.0, 0.0, 0.0)) -> None:
        self.time = float(time)
        self.value = np.asarray(value, dtype=float)
        if self.value.shape != (3,):
            raise PlantConfigError(f"step disturbance value must have 3 entries, got {value!r}")

    def sample(self, times: Any) -> np.ndarray:
        times = np.asarray(times, dtype=float).ravel()
        return np.where((times >= self.time)[:, None], self.value[None, :], 0.0)


class BandLimitedNoise(Disturbance):
    """Seeded band-limited Gaussian noise per joint (std (3,) [N m], cutoff [Hz])."""

    name = "noise"
    _BLOCK_S = 1.0

    def __init__(
        self,
        std: Any = (1.0, 0.0, 0.0),
        cutoff_hz: float = 20.0,
        seed: int = 0,
        sample_rate_hz: float = 2000.0,
        order: int = 4,
    ) -> None:
        self.std = np.asarray(std, dtype=float)
        if self.std.shape != (3,) or np.any(self.std < 0):
            raise PlantConfigError(f"noise std must be 3 non-negative numbers, got {std!r}")
        self.fs = float(sample_rate_hz)
        if not 0.0 < float(cutoff_hz) < 0.5 * self.fs:
            raise PlantConfigError(
                f"noise cutoff_hz must lie in (0, sample_rate_hz/2), got {cutoff_hz}"
            )
        self.cutoff_hz, self.seed, self.order = float(cutoff_hz), int(seed), int(order)
        from scipy import signal  # here, not at import: ~0.4 s that only this class needs

        self._sos = signal.butter(self.order, self.cutoff_hz, fs=self.fs, output="sos")
        self._zi = np.zeros((self._sos.shape[0], 2, 3))
        self._rng = np.random.default_rng(self.seed)
        # white noise of variance fs / (2 fc) has unit variance in the band [0, fc]
        self._gain = np.sqrt(self.fs / (2.0 * self.cutoff_hz))
        # sample k at t = k / fs; sample 0 = 0 (filter at rest)
        self._values = np.zeros((1, 3))

    def _extend(self, t_max: float) -> None:
        from scipy import signal

        n_block = int(round(self._BLOCK_S * self.fs))
        while (self._values.shape[0] - 1) / self.fs < t_max:
            w = self._rng.standard_normal((n_block, 3)) * self._gain
            y, self._zi = signal.sosfilt(self._sos, w, axis=0, zi=self._zi)
            self._values = np.vstack([self._values, y * self.std[None, :]])

    def sample(self, times: Any) -> np.ndarray:
        times = np.asarray(times, dtype=float).ravel()
        if times.size == 0:
            return np.zeros((0, 3))
        if np.min(times) < 0.0:
            raise PlantConfigError("noise disturbance is defined for t >= 0 only")
        self._extend(float(np.max(times)))
        k = times * self.fs
        i0 = np.minimum(np.floor(k).astype(int), self._values.shape[0] - 2)
        f = (k - i0)[:, None]
        return (1.0 - f) * self._values[i0] + f * self._values[i0 + 1]


_CLASSES = {
    "none": NoDisturbance,
    "harmonic": Harmonic,
    "harmonics": Harmonics,
    "step": Step,
    "noise": BandLimitedNoise,
}


@functools.cache
def _allowed_keys(cls: Any) -> frozenset:
    """The keyword names of ``cls.__init__`` (one signature per class: 0.25 ms each)."""
    import inspect

    return frozenset(inspect.signature(cls.__init__).parameters) - {"self"}


def _kwargs(cfg: Mapping, cls: Any) -> dict:
    allowed = _allowed_keys(cls)
    extra = sorted(set(cfg) - allowed - {"model"})
    if extra:
        raise PlantConfigError(
            f"unknown key(s) {extra} for disturbance '{cls.name}' (allowed: {sorted(allowed)})"
        )
    return {k: v for k, v in cfg.items() if k != "model"}


def disturbance_from_config(cfg: Any) -> Disturbance:
    """Build a disturbance from a mapping with key ``model`` (see module doc); None -> none."""
    if cfg is None:
        return NoDisturbance()
    if isinstance(cfg, Disturbance):
        return cfg
    if not isinstance(cfg, Mapping) or "model" not in cfg:
        raise PlantConfigError(
            f"disturbance config must be a mapping with a 'model' key, got {cfg!r}"
        )
    model = cfg["model"]
    if model not in _CLASSES:
        raise PlantConfigError(f"unknown disturbance model {model!r}; choose one of {MODEL_NAMES}")
    cls = _CLASSES[model]
    try:
        return cls(**_kwargs(cfg, cls))
    except (TypeError, ValueError) as exc:
        if isinstance(exc, PlantConfigError):
            raise
        raise PlantConfigError(f"bad parameters for disturbance {model!r}: {exc}") from exc


def _named_file() -> Path:
    return Path(str(resources.files("rrr3_sim").joinpath("config", "disturbances.yaml")))


def _named() -> dict[str, Any]:
    path = _named_file()
    try:
        data = read_yaml(path) or {}
    except (OSError, yaml.YAMLError) as exc:
        raise PlantConfigError(f"cannot read the named disturbances {path}: {exc}") from exc
    if not isinstance(data, Mapping):
        raise PlantConfigError(f"{path} must map names to disturbance configs")
    return dict(data)


def disturbance_names() -> list[str]:
    """Names of the packaged disturbances (``config/disturbances.yaml``), sorted."""
    return sorted(_named())


def named_disturbance(name: str) -> dict[str, Any]:
    """The config mapping of the packaged disturbance ``name`` (e.g. 'harmonic', the paper's
    20 sin 50t N m on joint 1), validated; a fresh dict on every call."""
    named = _named()
    if name not in named:
        raise PlantConfigError(
            f"no named disturbance {name!r}; have {sorted(named)} (in {_named_file()})"
        )
    cfg = dict(named[name])
    disturbance_from_config(cfg)
    return cfg


#: Keys of the flat harmonic disturbance parameters (the simulator's ``disturbance.<key>``,
#: config/disturbance_parameters.yaml).
HARMONIC_KEYS = ("joint", "amplitude", "omega", "phase")


def disturbance_parameters(cfg: Mapping[str, Any]) -> dict[str, Any]:
    """The simulator's flat ``disturbance.*`` parameter values (without prefix) for a disturbance
    config mapping: a harmonic one (or none) flat, any other as YAML text in ``spec``. The
    harmonic keys a mapping leaves out take the paper's values (config/disturbances.yaml
    ``harmonic``). The one encoding: the simulator node declares these, the ROS-free graph
    parameters (rrr3_bringup.graph_parameters) give them; ``flat_disturbance_config`` inverts."""
    paper = named_disturbance("harmonic")
    out: dict[str, Any] = {"model": "none", **{k: paper[k] for k in HARMONIC_KEYS}, "spec": ""}
    cfg = dict(cfg or {"model": "none"})
    if cfg.get("model") in ("none", "harmonic") and set(cfg) <= set(out):
        for k, v in cfg.items():
            out[k] = type(out[k])(v)
    else:
        out["model"] = str(cfg.get("model", "none"))
        out["spec"] = yaml.safe_dump(cfg, default_flow_style=True).strip()
    return out


def flat_disturbance_config(values: Mapping[str, Any]) -> dict[str, Any]:
    """The disturbance config mapping of the flat ``disturbance.*`` values (the inverse of
    ``disturbance_parameters``); PlantConfigError on a bad ``spec`` or a model without one."""
    if values["spec"]:
        try:
            cfg = yaml.safe_load(values["spec"])
        except yaml.YAMLError as exc:
            raise PlantConfigError(f"disturbance.spec is not YAML: {exc}") from exc
        if not isinstance(cfg, dict):
            raise PlantConfigError(f"disturbance.spec must be a mapping, got {values['spec']!r}")
        return cfg
    if values["model"] == "none":
        return {"model": "none"}
    if values["model"] != "harmonic":
        raise PlantConfigError(f"disturbance.model {values['model']!r} needs disturbance.spec")
    return {"model": "harmonic", **{k: values[k] for k in HARMONIC_KEYS}}
