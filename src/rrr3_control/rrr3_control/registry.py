"""The controller registry: every control law the cell can run, by mode name.

A law registers through the entry-point group ``rrr3_control.controllers`` of any installed
distribution; the entry point's name is the mode, its object a ``ControllerLaw``::

    # setup.py of a package of one's own
    entry_points={"rrr3_control.controllers": ["my_law = my_pkg.my_law:LAW"]}

    # my_pkg/my_law.py
    LAW = ControllerLaw(factory=MyLaw, schema=("my_pkg", "my_law"))

The six built-in modes register the same way (rrr3_control's setup.py, objects in
``builtin_modes``). ``ControllerLaw.factory`` builds the law from a ``LawContext`` (the mode, the
controller's own model, the ControllerConfig and the law's own parameters); the object it returns
has the controller contract: ``reset()`` and ``update(t, sample, ref, setpoint_stale=False) ->
ControlOutput`` (rrr3_control.controllers; ``make_controller`` builds any registered mode and puts
a plug-in behind the fault boundary of ``plugin_boundary``). ``schema`` names the law's own
parameter schema, ``config/<name>.yaml`` of a package in the format of rrr3_model.schema; the
controller node declares those parameters as ``<mode>.<name>``, a scenario sets them with
``controller_overrides: {<mode>.<name>: value}``. ``compiled`` is the mode of the compiled
controller step (``ModeSpec``): the built-in modes only; every other law runs on the reference
engine of the ROS-free loop.

The entry points are read once, when the registry is first asked (``mode_names``,
``check_mode``...); each one is loaded (its module imported) the first time its mode is asked
for, once. A broken plug-in (its module does not import, its object is no ControllerLaw, its
schema does not read) raises ``PluginError`` naming the entry point when its mode is asked for;
the other modes are not affected.

This module imports no compiled kernel and no ROS (only the standard library and rrr3_control's
errors; a schema is read through rrr3_model.schema when asked for): asking it about a built-in
mode (``is_afc_mode`` in the recorder's and the reports' RunData) adds neither numba nor the
model to a process's imports.
"""

from __future__ import annotations

import importlib
from collections.abc import Callable, Mapping
from dataclasses import dataclass
from importlib import metadata
from types import MappingProxyType
from typing import TYPE_CHECKING, Any, NamedTuple

from .errors import ControlConfigError, ControlError, PluginError, UnknownModeError

if TYPE_CHECKING:
    from rrr3_model.schema import Schema

__all__ = [
    "GROUP",
    "ModeSpec",
    "LawContext",
    "ControllerLaw",
    "RegisteredLaw",
    "mode_names",
    "check_mode",
    "is_afc_mode",
    "builtin_modes",
    "split_overrides",
    "law_parameters",
    "refresh",
]

#: The entry-point group a controller law registers in.
GROUP = "rrr3_control.controllers"


class ModeSpec(NamedTuple):
    """What a built-in mode is made of (the compiled step's mode): the outer loop ('pd' or
    'fuzzy'), whether AFC closes the inner loop, and whether the AFC's IN is the online estimate
    (inertia_estimation) rather than the fixed afc_inertia."""

    outer: str
    afc: bool
    adaptive: bool = False


@dataclass(frozen=True)
class LawContext:
    """What a law's factory gets: ``mode`` (the registered name), ``model`` (the controller's own
    model, rrr3_model.model.Rrr3Model: kinematics, direct kinematics, M, C, G, J; its parameters
    may differ from the plant's), ``config`` (the ControllerConfig: control_period,
    torque_limit, singularity_threshold and the built-in laws' gains) and ``params`` (the law's
    own parameters: its schema's defaults with the overrides given, checked; empty without a
    schema)."""

    mode: str
    model: Any
    config: Any
    params: Mapping[str, Any]


@dataclass(frozen=True)
class ControllerLaw:
    """What an entry point of ``GROUP`` names.

    factory: ``factory(LawContext) -> law`` (a class or a function), or its import path
    'module:attribute' (resolved when the law is first built, so that the registry can list and
    describe the law without importing it); schema: (package, name) of the law's own parameter
    schema ``<package>/config/<name>.yaml`` (None: no parameters of its own); afc: the law has an
    AFC loop whose ``disturbance_estimate`` estimates the applied disturbance (the metrics then
    rate it); compiled: the compiled controller step's mode (the built-in modes; None: the law
    runs on the reference engine); description: one line for listings."""

    factory: Callable[[LawContext], Any] | str
    schema: tuple[str, str] | None = None
    afc: bool = False
    compiled: ModeSpec | None = None
    description: str = ""


class RegisteredLaw:
    """A loaded entry of the registry: ``name`` (the mode), ``entry_point`` ('name = value', as
    the distribution declares it), ``distribution`` and its ``law`` (ControllerLaw)."""

    def __init__(self, name: str, entry_point: str, distribution: str, law: ControllerLaw):
        self.name, self.entry_point, self.distribution, self.law = (
            name, entry_point, distribution, law)
        self._schema: list[Schema | None] = []
        self._factory: list[Callable[[LawContext], Any]] = []

    def __repr__(self) -> str:
        return f"RegisteredLaw({self.entry_point!r} from {self.distribution!r})"

    @property
    def afc(self) -> bool:
        """The law has an AFC loop (its disturbance estimate is rated)."""
        return bool(self.law.afc)

    @property
    def compiled(self) -> ModeSpec | None:
        """The compiled step's mode, None when the law runs on the reference engine only."""
        return self.law.compiled

    @property
    def builtin(self) -> bool:
        """The compiled controller step serves this mode (the built-in modes)."""
        return self.law.compiled is not None

    def _error(self, what: str, exc: BaseException | None = None) -> PluginError:
        cause = f": {type(exc).__name__}: {exc}" if exc is not None else ""
        return PluginError(f"controller plug-in {self.name!r} (entry point '{self.entry_point}' "
                           f"of {self.distribution}, group {GROUP}): {what}{cause}")

    def schema(self) -> Schema | None:
        """The law's own parameter schema (read once), None without one; PluginError when it
        does not read."""
        if not self._schema:
            ref = self.law.schema
            if ref is None:
                self._schema.append(None)
            else:
                from rrr3_model.errors import SchemaError
                from rrr3_model.schema import load_schema

                try:
                    package, name = ref
                    self._schema.append(load_schema(package, name))
                except (SchemaError, ImportError, TypeError, ValueError) as exc:
                    raise self._error(f"its parameter schema {ref!r} does not read", exc) from exc
        return self._schema[0]

    def parameters(self, overrides: Mapping[str, Any] | None = None) -> dict[str, Any]:
        """The law's own parameters: its schema's defaults with ``overrides`` (names without the
        '<mode>.' prefix), each checked against its entry (type, finiteness, size, bounds,
        choices). ControlConfigError naming the parameter, or listing the known ones."""
        schema = self.schema()
        over = dict(overrides or {})
        if schema is None:
            if over:
                raise ControlConfigError(
                    f"controller mode {self.name!r} has no parameters of its own; got "
                    f"{sorted(over)}")
            return {}
        unknown = sorted(set(over) - set(schema.defaults))
        if unknown:
            raise ControlConfigError(
                f"controller mode {self.name!r}: unknown parameter(s) {unknown}; known: "
                f"{sorted(schema.defaults)} ({schema.source})")
        from rrr3_model.schema import check_value

        values = dict(schema.defaults)
        for name, value in over.items():
            value = _as_declared(value, schema.defaults[name])
            check_value(name, value, schema, ControlConfigError,
                        f"controller mode {self.name!r}: ")
            values[name] = value
        return values

    def factory(self) -> Callable[[LawContext], Any]:
        """The law's factory (an import path resolved once); PluginError when it does not
        import."""
        if not self._factory:
            fac = self.law.factory
            if isinstance(fac, str):
                module, _, attr = fac.partition(":")
                try:
                    obj: Any = importlib.import_module(module)
                    for part in attr.split(".") if attr else ():
                        obj = getattr(obj, part)
                except Exception as exc:  # noqa: BLE001 - a plug-in's import may raise anything
                    raise self._error(f"its factory {fac!r} does not import", exc) from exc
                fac = obj
            if not callable(fac):
                raise self._error(f"its factory {fac!r} is not callable")
            self._factory.append(fac)
        return self._factory[0]

    def build(self, model: Any, config: Any, params: Mapping[str, Any] | None = None) -> Any:
        """The law object for the controller's ``model`` and ``config`` with its own parameters
        ``params`` (the result of ``parameters``; None: the defaults). A ControlError of the
        factory passes as it is; any other exception becomes a PluginError naming the entry
        point."""
        values = self.parameters() if params is None else dict(params)
        ctx = LawContext(self.name, model, config, MappingProxyType(values))
        factory = self.factory()
        try:
            return factory(ctx)
        except ControlError:
            raise
        except Exception as exc:  # noqa: BLE001 - a plug-in's constructor may raise anything
            raise self._error("building the law failed", exc) from exc


def _as_declared(value: Any, default: Any) -> Any:
    """value in the type of its schema default where that is a plain conversion: an int for a
    double (ROS parameters and YAML give 60 for 60.0), a sequence (a list, a ROS parameter's
    array) as a tuple for a tuple default."""
    if isinstance(default, tuple) and not isinstance(value, (str, bytes, Mapping)):
        try:
            value = tuple(value)
        except TypeError:
            return value
        if default and isinstance(default[0], float):
            value = tuple(float(v) if isinstance(v, int) and not isinstance(v, bool) else v
                          for v in value)
        return value
    if isinstance(default, float) and isinstance(value, int) and not isinstance(value, bool):
        return float(value)
    return value


# -- the registry's state: the entry points read once, each loaded once ------------------------
_ENTRY_POINTS: dict[str, list[metadata.EntryPoint]] = {}
_READ: list[bool] = []
_LOADED: dict[str, RegisteredLaw | PluginError] = {}


def refresh() -> None:
    """Forget what was read: the next question reads the entry points again (a package installed
    into a running process; tests that register a law of their own)."""
    _ENTRY_POINTS.clear()
    _READ.clear()
    _LOADED.clear()


def _entry_points() -> dict[str, list[metadata.EntryPoint]]:
    if not _READ:
        found: dict[str, list[metadata.EntryPoint]] = {}
        for ep in metadata.entry_points(group=GROUP):
            same = found.setdefault(ep.name, [])
            if all(e.value != ep.value for e in same):  # one distribution seen twice: once
                same.append(ep)
        _ENTRY_POINTS.update(found)
        _READ.append(True)
    return _ENTRY_POINTS


def _distribution(ep: metadata.EntryPoint) -> str:
    dist = getattr(ep, "dist", None)
    return getattr(dist, "name", None) or "an unknown distribution"


def mode_names() -> tuple[str, ...]:
    """Every registered mode, sorted (the entry points' names; none of them is loaded)."""
    return tuple(sorted(_entry_points()))


def _load(name: str, eps: list[metadata.EntryPoint]) -> RegisteredLaw:
    ep = eps[0]
    probe = RegisteredLaw(name, f"{ep.name} = {ep.value}", _distribution(ep),
                          ControllerLaw(factory=""))
    if len(eps) > 1:
        raise PluginError(
            f"controller mode {name!r} is registered more than once in group {GROUP}: "
            + "; ".join(f"'{e.name} = {e.value}' of {_distribution(e)}" for e in eps))
    try:
        obj = ep.load()
    except Exception as exc:  # noqa: BLE001 - a plug-in's import may raise anything
        raise probe._error("it does not load", exc) from exc
    if not isinstance(obj, ControllerLaw):
        raise probe._error(f"it names {type(obj).__name__} {obj!r}, not a "
                           "rrr3_control.registry.ControllerLaw")
    return RegisteredLaw(name, probe.entry_point, probe.distribution, obj)


def check_mode(mode: str) -> RegisteredLaw:
    """The registered law of ``mode``: UnknownModeError (the one wording, listing the valid
    modes) when no entry point has that name, PluginError (naming the entry point) when it does
    not load. Each entry point is loaded once; its failure is kept and raised again."""
    eps = _entry_points()
    if not isinstance(mode, str) or mode not in eps:
        hint = "" if eps else (f" (no entry point in group {GROUP}: is rrr3_control installed? "
                               "tools/build.sh)")
        raise UnknownModeError(
            f"unknown controller mode {mode!r}; valid modes: {', '.join(sorted(eps))}{hint}")
    if mode not in _LOADED:
        try:
            _LOADED[mode] = _load(mode, eps[mode])
        except PluginError as exc:
            _LOADED[mode] = exc
    got = _LOADED[mode]
    if isinstance(got, PluginError):
        raise PluginError(str(got))
    return got


def is_afc_mode(mode: str) -> bool:
    """True when ``mode`` is a registered law with an AFC loop (the built-in *_afc and *_aafc
    modes, or a plug-in that says so); False for any other string, a plug-in that does not load
    included (a bag may name modes this registry does not know)."""
    try:
        return check_mode(mode).afc
    except ControlError:
        return False


def builtin_modes() -> dict[str, ModeSpec]:
    """The modes the compiled controller step serves, in sorted order, with their ModeSpec (every
    entry point is loaded; one that does not load is no built-in mode and is left out)."""
    out = {}
    for name in mode_names():
        try:
            spec = check_mode(name).compiled
        except ControlError:
            continue
        if spec is not None:
            out[name] = spec
    return out



def split_overrides(
    overrides: Mapping[str, Any],
) -> tuple[dict[str, Any], dict[str, dict[str, Any]]]:
    """Controller parameter overrides (a scenario's ``controller_overrides``, the node's
    parameters) split into the ControllerConfig's (plain names) and the laws' own
    (``<mode>.<name>``): (config overrides, {mode: {name: value}}). A prefix that names no
    registered mode raises UnknownModeError (listing the valid modes)."""
    config: dict[str, Any] = {}
    laws: dict[str, dict[str, Any]] = {}
    for key, value in overrides.items():
        mode, dot, name = str(key).partition(".")
        if not dot:
            config[key] = value
            continue
        if mode not in _entry_points():
            check_mode(mode)
        laws.setdefault(mode, {})[name] = value
    return config, laws


def law_parameters(mode: str, overrides: Mapping[str, Any]) -> dict[str, Any]:
    """The own parameters of ``mode``'s law for the controller parameter ``overrides`` (as
    ``split_overrides`` takes them): its schema's defaults with its ``<mode>.<name>`` keys,
    checked; the keys of other registered modes are checked against their laws and left out (they
    apply when that mode runs)."""
    _, laws = split_overrides(overrides)
    for other, values in laws.items():
        if other != mode:
            check_mode(other).parameters(values)
    return check_mode(mode).parameters(laws.get(mode))
