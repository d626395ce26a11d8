"""Pure core, thin ROS shell: importing any core module must not import rclpy.

Core modules: every module of rrr3_model; in rrr3_common, rrr3_sim, rrr3_control and rrr3_bringup
every module whose name does not end in ``_node`` and is not in ``SHELL_MODULES`` (the documented
list of ROS shell modules, docs/architecture.md, "Executables contract"). rrr3_common is ROS-side,
but only its QoS module and ``entry_point`` (the executables' ``main``) need rclpy: the parameter
declaration (rcl_interfaces messages, duck-typed node) and the stamps stay importable without it.
Each is imported in a fresh interpreter (the installed package, as the nodes see it) and that
interpreter reports whether ``rclpy`` (or any ``rclpy.*``) ended up in ``sys.modules``. The
subprocesses run two at a time in one session fixture; each module still gets its own test and its
own verdict.
"""
from __future__ import annotations

import concurrent.futures
import importlib.util
import json
import os
import pkgutil
import subprocess
import sys

import pytest

#: ROS shell modules that are not named *_node (they may import rclpy). Keep in step with
#: docs/architecture.md, "Executables contract".
SHELL_MODULES = frozenset({"rrr3_common.qos", "rrr3_common.entry_point", "rrr3_common.own_loop",
                           "rrr3_bringup.cell", "rrr3_bringup.sweep",
                           "rrr3_bringup.cell_run", "rrr3_bringup.cell_processes",
                           "rrr3_recording.recorder"})
PACKAGES = ("rrr3_model", "rrr3_common", "rrr3_sim", "rrr3_control", "rrr3_study", "rrr3_recording",
            "rrr3_bringup")
IMPORT_TIMEOUT_S = 120.0

_PROBE = """
import importlib, json, sys
importlib.import_module(sys.argv[1])
print(json.dumps({"rclpy": sorted(m for m in sys.modules if m == 'rclpy' or m.startswith('rclpy.')),
                  "rrr3": sorted({m.split('.')[0] for m in sys.modules if m.startswith('rrr3_')}),
                  "scipy": sorted(m for m in sys.modules if m.count('.') == 1
                                  and m.startswith('scipy.') and not m.startswith('scipy._'))}))
"""

#: scipy's subpackages that only some classes and functions need (the band-limited noise, the
#: min_max fuzzy inference, the scan for assembly modes, the home-pose search) and import where
#: they are used: together ~1 s of every process's start-up (-X importtime, 2026-12-21), which
#: the executables do not pay (a sweep's pool workers are forked: they inherit the parent's).
LAZY_SCIPY = frozenset({"scipy.signal", "scipy.optimize", "scipy.integrate", "scipy.stats"})


def is_core(module: str) -> bool:
    leaf = module.rsplit(".", 1)[-1]
    return not leaf.endswith("_node") and module not in SHELL_MODULES


def all_modules(package: str) -> list[str]:
    """The package and every module/subpackage below it (installed copy), sorted."""
    spec = importlib.util.find_spec(package)
    if spec is None or not spec.submodule_search_locations:
        raise RuntimeError(f"package {package} is not importable: build the workspace (make build)")
    found = [package]
    for info in pkgutil.walk_packages(spec.submodule_search_locations, prefix=package + "."):
        found.append(info.name)
    return sorted(found)


ALL_MODULES = [m for p in PACKAGES for m in all_modules(p)]
CORE_MODULES = [m for m in ALL_MODULES if is_core(m)]


def _executable_modules() -> list[str]:
    """The modules of the packages' console scripts (what ``ros2 run`` starts), installed."""
    from importlib.metadata import entry_points

    return sorted({e.value.split(":")[0] for e in entry_points(group="console_scripts")
                   if e.value.split(".")[0] in PACKAGES})


STARTUP_MODULES = _executable_modules()


def _probe(module: str) -> tuple[int, str, str]:
    proc = subprocess.run([sys.executable, "-c", _PROBE, module], capture_output=True, text=True,
                          timeout=IMPORT_TIMEOUT_S,
                          env={**os.environ, "PYTHONDONTWRITEBYTECODE": "1"})
    return proc.returncode, proc.stdout, proc.stderr


@pytest.fixture(scope="module")
def probes() -> dict[str, tuple[int, str, str]]:
    with concurrent.futures.ThreadPoolExecutor(max_workers=max(1, min(2, os.cpu_count()
                                                                      or 1))) as pool:
        return dict(zip(ALL_MODULES, pool.map(_probe, ALL_MODULES), strict=True))


def test_rule_classifies_modules():
    assert is_core("rrr3_model.kinematics")
    assert is_core("rrr3_control.controllers")
    assert not is_core("rrr3_sim.simulator_node")
    assert not is_core("rrr3_bringup.cell")
    assert not is_core("rrr3_common.qos")
    assert is_core("rrr3_common.params")
    assert all(m.split(".")[0] in PACKAGES for m in SHELL_MODULES)


def test_every_package_has_core_modules():
    for package in PACKAGES:
        assert package in CORE_MODULES, f"{package}/__init__ is not checked"


@pytest.mark.parametrize("module", CORE_MODULES)
def test_core_module_does_not_import_rclpy(module, probes):
    rc, out, err = probes[module]
    assert rc == 0, f"import {module} failed:\n{err[-3000:]}"
    leaked = json.loads(out.strip().splitlines()[-1])["rclpy"]
    assert not leaked, f"importing {module} imports {leaked}: core modules must stay ROS-free"


@pytest.mark.parametrize("module", STARTUP_MODULES)
def test_starting_an_executable_does_not_import_the_heavy_scipy_subpackages(module, probes):
    rc, out, err = probes[module]
    assert rc == 0, f"import {module} failed:\n{err[-3000:]}"
    heavy = set(json.loads(out.strip().splitlines()[-1])["scipy"]) & LAZY_SCIPY
    assert not heavy, f"importing {module} imports {sorted(heavy)}: import them where used"


def test_the_executables_are_found():
    assert {"rrr3_sim.simulator_node", "rrr3_control.controller_node",
            "rrr3_control.trajectory_node", "rrr3_recording.recorder",
            "rrr3_bringup.sweep"} <= set(STARTUP_MODULES), STARTUP_MODULES


def test_probe_detects_a_scipy_subpackage():
    rc, out, err = _probe("scipy.signal")
    assert rc == 0, err
    assert "scipy.signal" in json.loads(out.strip().splitlines()[-1])["scipy"]


def test_probe_detects_rclpy():
    rc, out, err = _probe("rclpy.node")
    assert rc == 0, err
    assert "rclpy" in json.loads(out.strip().splitlines()[-1])["rclpy"]


# ---------------------------------------------------------------- package layering
def declared_rrr3_dependencies(package: str) -> set[str]:
    """The rrr3_* packages ``package`` declares in its installed package.xml (any *depend tag)."""
    import xml.etree.ElementTree as ET

    from ament_index_python.packages import get_package_share_directory

    root = ET.parse(os.path.join(get_package_share_directory(package), "package.xml")).getroot()
    return {e.text.strip() for e in root if e.tag.endswith("depend") and e.text
            and e.text.strip().startswith("rrr3_") and e.tag != "test_depend"}


def test_the_simulator_and_the_controller_do_not_need_each_other_nor_bringup():
    assert declared_rrr3_dependencies("rrr3_sim") == {"rrr3_common", "rrr3_model", "rrr3_msgs"}
    assert declared_rrr3_dependencies("rrr3_control") == {"rrr3_common", "rrr3_model", "rrr3_msgs"}
    # rrr3_common sits on the ROS-free rrr3_model only (its parameter schemas, rrr3_model.schema)
    assert declared_rrr3_dependencies("rrr3_common") == {"rrr3_model"}


@pytest.mark.parametrize("module", ALL_MODULES)
def test_module_imports_only_declared_packages(module, probes):
    """Every module (core and shell) imports only its own package and the rrr3_* packages its
    package.xml declares as run-time dependencies: no undeclared (cyclic) package dependency."""
    rc, out, err = probes[module]
    assert rc == 0, f"import {module} failed:\n{err[-3000:]}"
    package = module.split(".")[0]
    used = set(json.loads(out.strip().splitlines()[-1])["rrr3"]) - {package}
    undeclared = used - declared_rrr3_dependencies(package)
    assert not undeclared, (f"{module} imports {sorted(undeclared)}, not declared in "
                            f"{package}/package.xml")
