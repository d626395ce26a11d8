"""Set-up of the rrr3_examples tests: their in-process nodes run on a DDS domain of their own
(unless the caller, tools/run_tests.sh, chose one: rrr3_bringup.isolation; the cell runs of the
fixture ``rrr3_cell``, from the rrr3_testing pytest plugin, take one of their own), and the
fixture ``register_plugin`` adds a controller plug-in at run time."""

from __future__ import annotations

import os
from collections.abc import Callable, Iterator
from importlib import metadata

import pytest

from rrr3_control import registry

if not os.environ.get("ROS_DOMAIN_ID", "").strip():
    from rrr3_bringup.isolation import isolate

    isolate()
os.environ.setdefault("ROS_AUTOMATIC_DISCOVERY_RANGE", "LOCALHOST")


@pytest.fixture
def register_plugin(monkeypatch: pytest.MonkeyPatch) -> Iterator[Callable[[str, str], None]]:
    """register(name, 'module:attribute'): an entry point of the group rrr3_control.controllers
    added to the installed ones, as an installed package would add it (the registry reads the
    entry points again); forgotten afterwards."""
    real = metadata.entry_points
    extra: list[metadata.EntryPoint] = []

    def patched(**kw: str) -> object:
        found = real(**kw)
        return list(found) + extra if kw.get("group") == registry.GROUP else found

    def register(name: str, value: str) -> None:
        extra.append(metadata.EntryPoint(name, value, registry.GROUP))
        monkeypatch.setattr(registry.metadata, "entry_points", patched)
        registry.refresh()

    yield register
    registry.refresh()
