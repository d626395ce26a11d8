"""Pure core, thin ROS shell: importing any core module must not import rclpy.

Core modules: every module of rrr3_model; in rrr3_common, rrr3_sim, rrr3_control and rrr3_bringup
every module whose name does not end in ``_node`` and is not in ``SHELL_MODULES`` (the documented
list of ROS shell modules, docs/architecture.md, "Executables contract"). rrr3_common is ROS-side,
but only its QoS module and ``entry_point`` (the executables' ``main``) need rclpy: the parameter
declaration (rcl_interfaces messages, duck-typed node) and the stamps stay importable without it.
Each is imported in a process of its own (the
installed package, as the nodes see it) and that process reports whether ``rclpy`` (or any
``rclpy.*``) ended up in ``sys.modules``. The process is forked from a probe server, an
interpreter that has imported only ``SHARED_IMPORTS`` (numpy, numba, yaml: most of a fresh
interpreter's import time, paid once per server instead of once per module), none of them a
watched module (rclpy, rrr3_*, the scipy subpackages of ``LAZY_SCIPY``; the server checks that
and refuses otherwise), so what a probe reports is what its module's import brought in. Two
servers, each probing half of the modules one after another, in one module fixture; each module
still gets its own test and its own verdict.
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

# one xdist worker runs this module: its tests share the module fixture ``probes`` (one import
# probe per module, computed once)
pytestmark = pytest.mark.xdist_group("core_purity")

#: ROS shell modules that are not named *_node (they may import rclpy). Keep in step with
#: docs/architecture.md, "Executables contract".
SHELL_MODULES = frozenset({"rrr3_common.qos", "rrr3_common.entry_point", "rrr3_common.own_loop",
                           "rrr3_control.trajectory_main",
                           "rrr3_bringup.cell", "rrr3_bringup.sweep",
                           "rrr3_bringup.cell_run", "rrr3_bringup.cell_processes",
                           "rrr3_recording.recorder", "rrr3_bringup.play",
                           "rrr3_testing.in_process"})
PACKAGES = ("rrr3_model", "rrr3_common", "rrr3_sim", "rrr3_control", "rrr3_study", "rrr3_recording",
            "rrr3_bringup", "rrr3_examples", "rrr3_testing")
IMPORT_TIMEOUT_S = 120.0

#: What the probe server imports before it forks the probes: third-party packages that the
#: probed modules import and that import no watched module (the server refuses otherwise).
SHARED_IMPORTS = ("numpy", "numba", "yaml")

#: The probe server: ``python -c _SERVER SHARED LAZY MODULE...`` (SHARED and LAZY comma-separated).
#: It imports SHARED, refuses (exit 3) when that brought in a watched module, then forks one child
#: per MODULE, one at a time: the child imports MODULE (stdout and stderr into files, killed by
#: SIGALRM after IMPORT_TIMEOUT_S) and prints what it found; the server prints one JSON line per
#: module: {"module", "rc", "out", "err"}.
_SERVER = """
import importlib, json, os, shutil, signal, sys, tempfile, traceback
shared, lazy, modules = sys.argv[1].split(","), set(sys.argv[2].split(",")), sys.argv[4:]
timeout = int(float(sys.argv[3]))
for name in shared:
    importlib.import_module(name)
watched = sorted(m for m in sys.modules if m == "rclpy" or m.startswith(("rclpy.", "rrr3_"))
                 or m in lazy)
if watched:
    print(f"probe server: importing {shared} imported watched modules {watched}", file=sys.stderr)
    sys.exit(3)
folder = tempfile.mkdtemp(prefix="core_purity_")
try:
    for module in modules:
        out, err = os.path.join(folder, "out"), os.path.join(folder, "err")
        sys.stdout.flush()
        sys.stderr.flush()
        pid = os.fork()
        if pid == 0:  # the probe: only what the import of module adds to sys.modules is new
            code = 1
            try:
                signal.alarm(timeout)
                os.dup2(os.open(out, os.O_WRONLY | os.O_CREAT | os.O_TRUNC), 1)
                os.dup2(os.open(err, os.O_WRONLY | os.O_CREAT | os.O_TRUNC), 2)
                importlib.import_module(module)
                print(json.dumps({
                    "rclpy": sorted(m for m in sys.modules
                                    if m == "rclpy" or m.startswith("rclpy.")),
                    "rrr3": sorted({m.split(".")[0] for m in sys.modules
                                    if m.startswith("rrr3_")}),
                    "scipy": sorted(m for m in sys.modules if m.count(".") == 1
                                    and m.startswith("scipy.") and not m.startswith("scipy._"))}))
                code = 0
            except BaseException:
                traceback.print_exc()
            finally:
                sys.stdout.flush()
                sys.stderr.flush()
                os._exit(code)
        _, status = os.waitpid(pid, 0)
        rc = os.waitstatus_to_exitcode(status)
        with open(out) as fo, open(err) as fe:
            print(json.dumps({"module": module, "rc": rc, "out": fo.read(), "err": fe.read()}),
                  flush=True)
finally:
    shutil.rmtree(folder, ignore_errors=True)
"""

#: scipy's subpackages that only some classes and functions need (the band-limited noise, the
#: min_max fuzzy inference, the scan for assembly modes, the home-pose search) and import where
#: they are used: together ~1 s of every process's start-up (measured with -X importtime), which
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


def _probe_all(modules: list[str]) -> dict[str, tuple[int, str, str]]:
    """module -> (exit code, stdout, stderr) of its probe, from one probe server."""
    cmd = [sys.executable, "-c", _SERVER, ",".join(SHARED_IMPORTS), ",".join(sorted(LAZY_SCIPY)),
           str(IMPORT_TIMEOUT_S), *modules]
    proc = subprocess.run(cmd, capture_output=True, text=True,
                          timeout=IMPORT_TIMEOUT_S * (len(modules) + 1),
                          env={**os.environ, "PYTHONDONTWRITEBYTECODE": "1"})
    assert proc.returncode == 0, f"probe server: exit {proc.returncode}\n{proc.stderr[-3000:]}"
    found = {r["module"]: (r["rc"], r["out"], r["err"])
             for r in map(json.loads, proc.stdout.splitlines())}
    assert list(found) == list(modules), (modules, proc.stdout[-3000:], proc.stderr[-3000:])
    return found


def _probe(module: str) -> tuple[int, str, str]:
    return _probe_all([module])[module]


@pytest.fixture(scope="module")
def probes() -> dict[str, tuple[int, str, str]]:
    halves = [ALL_MODULES[0::2], ALL_MODULES[1::2]]
    with concurrent.futures.ThreadPoolExecutor(max_workers=len(halves)) as pool:
        return {m: r for found in pool.map(_probe_all, halves) for m, r in found.items()}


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
            "rrr3_control.trajectory_main", "rrr3_recording.recorder",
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
