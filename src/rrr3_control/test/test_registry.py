"""The controller registry (rrr3_control.registry): the built-in modes come through the
entry-point group as any plug-in does, a broken entry point is reported by name and spares the
others, and the registry itself loads no compiled kernel."""

from __future__ import annotations

import subprocess
import sys
from collections.abc import Callable, Iterator
from importlib import metadata

import pytest

from rrr3_control import registry
from rrr3_control.controllers import CONTROLLERS, make_controller
from rrr3_control.errors import PluginError, UnknownModeError
from rrr3_control.registry import GROUP, ModeSpec, check_mode, is_afc_mode, mode_names

BUILTIN = {"rac": ModeSpec("pd", False), "flrac": ModeSpec("fuzzy", False),
           "flrac_afc": ModeSpec("fuzzy", True), "rac_afc": ModeSpec("pd", True),
           "flrac_aafc": ModeSpec("fuzzy", True, True), "rac_aafc": ModeSpec("pd", True, True)}


@pytest.fixture
def extra_entry_points(monkeypatch: pytest.MonkeyPatch) -> Iterator[Callable[..., None]]:
    """add(name=value, ...): entry points of GROUP added to the installed ones (the registry
    reads them again); the registry forgets them afterwards."""
    real = metadata.entry_points

    def add(**eps: str) -> None:
        extra = [metadata.EntryPoint(name, value, GROUP) for name, value in eps.items()]

        def patched(**kw: str) -> object:
            found = real(**kw)
            return list(found) + extra if kw.get("group") == GROUP else found

        monkeypatch.setattr(registry.metadata, "entry_points", patched)
        registry.refresh()

    yield add
    registry.refresh()


def test_the_builtin_modes_are_entry_points_of_rrr3_control():
    for name, spec in BUILTIN.items():
        law = check_mode(name)
        assert law.distribution.replace("-", "_") == "rrr3_control", law
        assert law.entry_point.startswith(f"{name} = rrr3_control.builtin_modes:"), law
        assert law.builtin and law.compiled == spec and law.afc == spec.afc
        assert law.schema() is None and law.parameters() == {}
        assert is_afc_mode(name) == spec.afc
    assert dict(CONTROLLERS) == {k: BUILTIN[k] for k in sorted(BUILTIN)}
    assert set(BUILTIN) <= set(mode_names()) and list(mode_names()) == sorted(mode_names())
    assert not is_afc_mode("pid") and not is_afc_mode(None)  # type: ignore[arg-type]


def test_the_registry_loads_no_compiled_kernel():
    """A light process (recorder, report) asks the registry about a mode without importing
    numba or the model (a fresh interpreter)."""
    code = ("import sys; from rrr3_control import registry as r; "
            "assert r.is_afc_mode('flrac_afc') and not r.is_afc_mode('rac'); "
            "r.mode_names(); "
            "bad = sorted(m for m in sys.modules if m == 'numba' or m.startswith('rrr3_model')); "
            "assert not bad, bad")
    res = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True,
                         timeout=120, check=False)
    assert res.returncode == 0, res.stderr


def test_a_broken_entry_point_is_named_and_spares_the_others(extra_entry_points):
    extra_entry_points(no_module="rrr3_no_such_module_xyz:LAW",
                       not_a_law="rrr3_control.builtin_modes:_FACTORY",
                       no_attr="rrr3_control.builtin_modes:NO_SUCH_LAW")
    names = mode_names()
    assert {"no_module", "not_a_law", "no_attr"} <= set(names)
    with pytest.raises(PluginError, match=r"'no_module = rrr3_no_such_module_xyz:LAW'.*"
                                          r"does not load: ModuleNotFoundError"):
        check_mode("no_module")
    with pytest.raises(PluginError, match=r"names str .* not a rrr3_control.registry"):
        check_mode("not_a_law")
    with pytest.raises(PluginError, match="does not load: AttributeError"):
        check_mode("no_attr")
    with pytest.raises(PluginError, match="no_module"):  # loaded once, the failure kept
        check_mode("no_module")
    assert not is_afc_mode("no_module")
    # the others are unaffected, and the valid modes listed include the broken ones' names
    assert check_mode("flrac_afc").afc and set(CONTROLLERS) == set(BUILTIN)
    with pytest.raises(UnknownModeError, match=f"valid modes: {', '.join(names)}$"):
        check_mode("pid")


def test_a_mode_registered_twice_is_refused(extra_entry_points):
    extra_entry_points(rac="rrr3_control.builtin_modes:RAC_AFC")
    with pytest.raises(PluginError, match="'rac' is registered more than once"):
        check_mode("rac")
    assert check_mode("flrac").builtin


def test_make_controller_refuses_a_broken_plugin_by_name(extra_entry_points):
    from rrr3_model.model import Rrr3Model

    extra_entry_points(no_module="rrr3_no_such_module_xyz:LAW")
    with pytest.raises(PluginError, match="no_module"):
        make_controller("no_module", Rrr3Model())
