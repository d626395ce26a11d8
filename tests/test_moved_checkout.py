"""A moved or copied checkout works on its own (tools/build.sh, tools/setup.sh).

* The checkout this suite runs in is copied (its sources, tools and its built ``ros2_ws/build``
  and ``install`` trees, made for this path; not ``.venv``, ``.git``, ``results`` or the logs) to
  a temporary folder, and ``tools/build.sh`` runs in the copy, with the shared venv
  (``RRR3_VENV``) and an environment that holds nothing of this checkout. The copy removes the
  foreign trees and builds its own: no file of its build/ or install/ names this checkout any
  more, its CMake cache and stamp name the copy, a second ``tools/build.sh --check`` there says
  "up to date", and in the copy's environment the packages, their ament prefixes and the message
  libraries a serialisation loads all come from the copy. This checkout's ros2_ws/build,
  ros2_ws/install and src/ (every file's size, modification time and content; the caches that the
  suite's own runs write, ``__pycache__``, left out) and its colcon logs are the same before and
  after.
* Each place build.sh reads a tree's home from is read: a real marker file of this checkout's
  trees, put into a scratch checkout, makes ``tools/build.sh --check`` name it; the same file
  rewritten for the scratch checkout does not.
* CMake errors that CMake itself exits 0 from (the stale cache case) fail the build: a one-package
  checkout whose CMake prints a ``CMake Error`` line and exits 0 makes tools/build.sh fail though
  colcon reports the package finished; without that line the same build passes.
* The venv side is tested on the detection, not by a reinstall (which downloads the pinned wheels
  for minutes): small real venvs (``python -m venv --without-pip``), one copied to another path
  with only one of its three markers (pyvenv.cfg, bin/activate, the set-up stamp) still naming the
  old path, make ``tools/setup.sh --check`` say it would recreate the venv and which file names
  which path; with no marker left naming it, it would only update. The set-up itself, run on such
  a moved venv, deletes it and makes it anew at its own path, and is then stopped at its registry
  check by an index on a closed local port. The shared venv is not taken for one made elsewhere.

Nothing here writes into this checkout: every build runs in a copy under pytest's tmp_path.
"""
from __future__ import annotations

import hashlib
import json
import marshal
import os
import re
import shutil
import subprocess
import sys
import types
from pathlib import Path

import pytest
from process_support import finish

REPO = Path(os.path.dirname(os.path.dirname(os.path.abspath(__file__))))
WS = REPO / "ros2_ws"
VENV = Path(os.environ.get("RRR3_VENV") or REPO / ".venv")
#: A full colcon build of the workspace on a loaded 2-core machine (about 30-60 s when idle).
BUILD_S = 900.0
#: A build of one plain CMake package, or a --check.
SMALL_S = 180.0

#: Left out of the copy: the venv (the copy uses the shared one), git, products and logs.
_TOP_LEFT_OUT = {".venv", ".git", "results"}
#: Runtime caches the suite's own runs write next to the installed modules (byte code, numba's
#: cache): never copied, never compared.
_CACHES = {"__pycache__", ".pytest_cache"}
#: The trees of this checkout compared before and after the copy's build.
_COMPARED = ("ros2_ws/build", "ros2_ws/install", "src")


def _bare_env(**extra: str) -> dict[str, str]:
    """An environment with nothing of this checkout or its venv: the PATH without their folders,
    HOME, locale, temp dir and compilers as given; plus ``extra``."""
    inside = (str(REPO), os.path.realpath(REPO), str(VENV), os.path.realpath(VENV))
    path = [p for p in os.environ.get("PATH", "/usr/bin:/bin").split(os.pathsep)
            if p and not any(p == d or p.startswith(d + os.sep) for d in inside)]
    env = {"PATH": os.pathsep.join(path), "HOME": os.environ.get("HOME", "/tmp")}
    for key in ("LANG", "LC_ALL", "TMPDIR", "CC", "CXX"):
        if key in os.environ:
            env[key] = os.environ[key]
    return {**env, **extra}


def _run(cmd: list[str], cwd: Path, env: dict[str, str], log: Path,
         bound_s: float) -> tuple[int, str]:
    """``cmd`` in ``cwd`` in a process group of its own, output into ``log``; (exit code, output)
    within ``bound_s`` [s] (the group is killed when it outlives it)."""
    with open(log, "w") as out:
        proc = subprocess.Popen(cmd, cwd=cwd, env=env, stdout=out, stderr=subprocess.STDOUT,
                                text=True, start_new_session=True)
        (rc,) = finish([proc], bound_s)
    return rc, log.read_text()


def _ignore_for_copy(folder: str, names: list[str]) -> set[str]:
    here = Path(folder)
    left = {n for n in names if n in _CACHES or n.endswith((".nbi", ".nbc"))}
    if here == REPO:
        left |= {n for n in names if n in _TOP_LEFT_OUT}
    if here == WS:
        left |= {"log"} & set(names)
    return left


def _tree_state(root: Path) -> dict[str, tuple]:
    """Every file and symlink under ``root`` but the caches: path -> (size, mtime_ns, sha256),
    or ('link', target)."""
    state: dict[str, tuple] = {}
    for folder, dirs, files in os.walk(root):
        dirs[:] = [d for d in dirs if d not in _CACHES]
        for name in files + [d for d in dirs if os.path.islink(os.path.join(folder, d))]:
            path = os.path.join(folder, name)
            rel = os.path.relpath(path, root)
            if os.path.islink(path):
                state[rel] = ("link", os.readlink(path))
            else:
                st = os.stat(path)
                with open(path, "rb") as f:
                    state[rel] = (st.st_size, st.st_mtime_ns, hashlib.sha256(f.read()).hexdigest())
    return state


def _colcon_logs(ws: Path) -> tuple:
    """The colcon runs logged in ``ws``/log (their folders) and where ``latest_build`` points."""
    log = ws / "log"
    if not log.is_dir():
        return ((), None)
    latest = log / "latest_build"
    return (tuple(sorted(n for n in os.listdir(log) if n.startswith("build_"))),
            os.readlink(latest) if latest.is_symlink() else None)


def _names_of_checkout() -> re.Pattern[bytes]:
    """A path inside this checkout (``<repo>/...``), the venv excepted when it lies inside it."""
    roots = sorted({str(REPO), os.path.realpath(REPO)})
    venv_rel = [os.path.relpath(v, r) for r in roots for v in (str(VENV), os.path.realpath(VENV))
                if (v + os.sep).startswith(r + os.sep)]
    # the venv's path ends where no path character follows (a quote, a slash, a line end;
    # bytecode is read as its strings, one a line: _readable)
    skip = "".join(f"(?!{re.escape(v)}(?![\\w.-]))" for v in sorted(set(venv_rel)))
    alts = "|".join(re.escape(r) for r in roots)
    return re.compile(f"(?:{alts})/{skip}".encode())


def _files_naming(trees: list[Path], pattern: re.Pattern[bytes]) -> list[str]:
    hits = []
    for tree in trees:
        for folder, _dirs, files in os.walk(tree):
            for name in files:
                path = os.path.join(folder, name)
                if os.path.islink(path):
                    continue
                if pattern.search(_readable(path)):
                    hits.append(os.path.relpath(path, tree.parent))
    return hits


def _readable(path: str) -> bytes:
    """A file's bytes; for a .pyc, the strings of its code objects, one a line (in the marshalled
    bytes a string runs into the next object's type byte, so where a path ends is not seen)."""
    with open(path, "rb") as f:
        data = f.read()
    if not path.endswith(".pyc"):
        return data
    strings: list[str] = []

    def walk(obj: object) -> None:
        if isinstance(obj, str):
            strings.append(obj)
        elif isinstance(obj, bytes):
            strings.append(obj.decode("latin-1"))
        elif isinstance(obj, tuple | frozenset):
            for item in obj:
                walk(item)
        elif isinstance(obj, types.CodeType):
            walk((obj.co_filename, obj.co_name, obj.co_consts, obj.co_names))

    walk(marshal.loads(data[16:]))   # after the 16-byte header (PEP 552)
    return "\n".join(strings).encode() + b"\n"


# ------------------------------------------------------------------------ the copied checkout

_IMPORT_PROBE = r"""
import json, os, sys
import rrr3_model, rrr3_sim, rrr3_control, rrr3_bringup, rrr3_common
from rrr3_msgs.msg import Disturbance
from rclpy.serialization import serialize_message, deserialize_message
from ament_index_python.packages import get_package_prefix
msg = Disturbance(effort=[1.0, 2.0, 3.0], model="harmonic")
back = deserialize_message(serialize_message(msg), Disturbance)
libs = sorted({line.split()[-1] for line in open("/proc/self/maps")
               if "rrr3_msgs" in line and line.split()[-1].startswith("/")})
mods = [rrr3_model, rrr3_sim, rrr3_control, rrr3_bringup, rrr3_common, sys.modules["rrr3_msgs"]]
print(json.dumps({
    "modules": {m.__name__: os.path.realpath(m.__file__) for m in mods},
    "prefixes": {p: os.path.realpath(get_package_prefix(p)) for p in
                 ("rrr3_msgs", "rrr3_model", "rrr3_sim", "rrr3_control", "rrr3_common",
                  "rrr3_bringup")},
    "libs": [os.path.realpath(p) for p in libs],
    "round_trip": list(back.effort) == [1.0, 2.0, 3.0] and back.model == "harmonic",
}))
"""


def test_a_copied_checkout_builds_its_own_trees_and_leaves_the_original_alone(tmp_path):
    """The copy, with this checkout's trees, builds its own; this checkout stays as it was."""
    assert (WS / "build").is_dir() and (WS / "install").is_dir(), \
        "the workspace of this checkout is not built (make test builds it first)"
    copy = tmp_path / "copy"
    assert not str(copy).startswith(str(REPO) + os.sep)
    before = {tree: _tree_state(REPO / tree) for tree in _COMPARED}
    logs_before = _colcon_logs(WS)
    shutil.copytree(REPO, copy, symlinks=True, ignore=_ignore_for_copy)
    cws = copy / "ros2_ws"
    # what the copy starts from: this checkout's trees, made for this path
    cache = "rrr3_msgs/CMakeCache.txt"
    cache_text = (cws / "build" / cache).read_text()
    assert f"CMAKE_CACHEFILE_DIR:INTERNAL={WS}/build/rrr3_msgs" in cache_text
    pkgs = sorted(p.name for p in (WS / "install").iterdir() if (p / "share" / p.name).is_dir())
    assert "rrr3_msgs" in pkgs and "rrr3_bringup" in pkgs

    env = _bare_env(RRR3_VENV=str(VENV))
    rc, out = _run(["bash", "tools/build.sh"], copy, env, tmp_path / "build.log", BUILD_S)
    assert rc == 0, out[-4000:]
    assert "were made for another path" in out and f"names {WS}" in out, out[:2000]
    assert "CMake Error" not in out, out[-4000:]

    # the copy's own trees
    assert sorted(p.name for p in (cws / "install").iterdir()
                  if (p / "share" / p.name).is_dir()) == pkgs
    assert (f"CMAKE_CACHEFILE_DIR:INTERNAL={cws}/build/rrr3_msgs"
            in (cws / "build" / cache).read_text())
    assert f"root={os.path.realpath(cws)}" in (cws / "install" / ".rrr3-build-stamp").read_text()
    naming = _files_naming([cws / "build", cws / "install"], _names_of_checkout())
    assert not naming, f"files of the copy's trees that still name {REPO}: {naming[:20]}"
    rc, out = _run(["bash", "tools/build.sh", "--check"], copy, env, tmp_path / "check.log",
                   SMALL_S)
    assert (rc, "build: up to date" in out) == (0, True), out

    # the copy's environment takes everything from the copy
    probe = tmp_path / "probe.py"
    probe.write_text(_IMPORT_PROBE)
    rc, out = _run(["bash", "-c", f". tools/env.sh && python {probe}"], copy, env,
                   tmp_path / "probe.log", SMALL_S)
    assert rc == 0, out
    seen = json.loads(out.strip().splitlines()[-1])
    own = os.path.realpath(cws / "install") + os.sep
    assert seen["round_trip"] is True
    assert seen["libs"], "no rrr3_msgs library was loaded by the serialisation"
    for what in ("modules", "prefixes"):
        assert all(p.startswith(own) for p in seen[what].values()), (what, seen[what])
    assert all(p.startswith(own) for p in seen["libs"]), seen["libs"]

    # this checkout is as it was
    for tree in _COMPARED:
        after = _tree_state(REPO / tree)
        changed = sorted(k for k in before[tree].keys() | after.keys()
                         if before[tree].get(k) != after.get(k))
        assert not changed, f"files of {REPO / tree} changed by the copy's build: {changed[:20]}"
    assert _colcon_logs(WS) == logs_before


# ------------------------------------------------------------------------ each marker read

#: The files build.sh reads a tree's home from, as this checkout's trees have them.
_BUILD_MARKERS = ("install/.rrr3-build-stamp", "build/rrr3_msgs/CMakeCache.txt",
                  "build/rrr3_model/prefix_override/sitecustomize.py", "install/setup.sh",
                  "install/local_setup.sh", "install/rrr3_model/share/rrr3_model/package.sh")


def _scratch_checkout(at: Path) -> Path:
    """A checkout with tools/build.sh and tools/env.sh of this one, an empty src/ and ros2_ws/."""
    (at / "tools").mkdir(parents=True)
    for name in ("build.sh", "env.sh"):
        shutil.copy2(REPO / "tools" / name, at / "tools" / name)
    (at / "src").mkdir()
    (at / "ros2_ws").mkdir()
    os.symlink("../src", at / "ros2_ws" / "src")
    return at


@pytest.mark.parametrize("marker", _BUILD_MARKERS)
def test_build_reads_where_each_tree_was_made(tmp_path, marker):
    """A real marker of this checkout's trees makes --check name it; rewritten for here, not."""
    text = (WS / marker).read_text()
    assert str(WS) in text, f"{marker} does not name this workspace: nothing to test"
    scratch = _scratch_checkout(tmp_path / "scratch")
    target = scratch / "ros2_ws" / marker
    target.parent.mkdir(parents=True)
    target.write_text(text)
    env = _bare_env(RRR3_VENV=str(VENV))
    rc, out = _run(["bash", "tools/build.sh", "--check"], scratch, env, tmp_path / "a.log", SMALL_S)
    assert rc == 1 and "made for another path" in out and f"{marker} names {WS}" in out, out
    target.write_text(text.replace(str(WS), str(scratch / "ros2_ws")))
    rc, out = _run(["bash", "tools/build.sh", "--check"], scratch, env, tmp_path / "b.log", SMALL_S)
    assert rc == 1 and "another path" not in out and "would build" in out, out
    assert target.exists()


# ------------------------------------------------------------------------ CMake errors, exit 0

_PROBE_CMAKE = """cmake_minimum_required(VERSION 3.16)
project(rrr3_probe NONE)
{line}
"""


@pytest.mark.parametrize("error", [True, False], ids=["cmake-error-exit-0", "clean"])
def test_a_cmake_error_fails_the_build_though_cmake_exits_0(tmp_path, error):
    """A "CMake Error" line fails tools/build.sh while colcon reports success; none: it passes."""
    scratch = _scratch_checkout(tmp_path / "scratch")
    (scratch / "src" / "rrr3_probe").mkdir()
    # message() without a mode writes its text to stderr and carries on: exit 0, as CMake does
    # with a CMakeCache.txt made in another directory
    line = 'message("CMake Error: a probe error, and CMake carries on")' if error else ""
    (scratch / "src" / "rrr3_probe" / "CMakeLists.txt").write_text(_PROBE_CMAKE.format(line=line))
    env = _bare_env(RRR3_VENV=str(VENV))
    rc, out = _run(["bash", "tools/build.sh"], scratch, env, tmp_path / "build.log", SMALL_S)
    assert "Summary: 1 package finished" in out, out  # colcon itself reports success
    if error:
        assert rc == 1 and "CMake reported errors" in out and "rrr3_probe/stderr.log" in out, out
        assert not (scratch / "ros2_ws" / "install" / ".rrr3-build-stamp").exists()
    else:
        assert rc == 0 and "build: done" in out, out
        assert (scratch / "ros2_ws" / "install" / ".rrr3-build-stamp").exists()


# ------------------------------------------------------------------------ the venv

_VENV_MARKERS = ("pyvenv.cfg", "bin/activate", ".rrr3-setup-stamp")


def _setup_check(venv: Path, log: Path, env: dict[str, str] | None = None) -> tuple[int, str]:
    env = env if env is not None else _bare_env(
        RRR3_VENV=str(venv), PYTHON=os.path.realpath(sys.executable))
    cmd = ["bash", str(REPO / "tools" / "setup.sh"), "--check"]
    return _run(cmd, log.parent, env, log, SMALL_S)


@pytest.fixture
def small_venv(tmp_path) -> Path:
    """A real venv (no pip) at tmp_path/a/venv as tools/setup.sh leaves one: mode file, stamp."""
    venv = tmp_path / "a" / "venv"
    rc, out = _run([os.path.realpath(sys.executable), "-m", "venv", "--without-pip", str(venv)],
                   tmp_path, _bare_env(), tmp_path / "venv.log", SMALL_S)
    assert rc == 0, out
    (venv / ".rrr3-mode").write_text("pip\n")
    (venv / ".rrr3-setup-stamp").write_text(f"0\nvenv={venv}\n")
    for marker in _VENV_MARKERS:
        assert str(venv) in (venv / marker).read_text(), marker
    return venv


@pytest.mark.parametrize("kept", [*_VENV_MARKERS, None], ids=[*_VENV_MARKERS, "none"])
def test_setup_recognises_a_venv_made_for_another_path(tmp_path, small_venv, kept):
    """A copied venv with one marker naming its old path would be recreated; with none, kept."""
    rc, out = _setup_check(small_venv, tmp_path / "a.log")
    assert rc == 1 and "would update the venv" in out and "another path" not in out, out
    moved = tmp_path / "b" / "venv"
    shutil.copytree(small_venv, moved, symlinks=True)
    for marker in _VENV_MARKERS:
        if marker != kept:
            f = moved / marker
            f.write_text(f.read_text().replace(str(small_venv), str(moved)))
    rc, out = _setup_check(moved, tmp_path / "b.log")
    assert rc == 1, out
    if kept is None:
        assert "would update the venv" in out and "another path" not in out, out
    else:
        assert (f"would recreate the venv at {moved}: it was made for another path "
                f"(its {kept} names {small_venv})") in out, out


def test_setup_recreates_a_moved_venv_before_it_installs(tmp_path, small_venv):
    """The set-up itself (not --check) on a moved venv deletes it and makes it anew at its own
    path; it is stopped at its registry check by an index on a closed local port, so nothing is
    downloaded and no stamp is written."""
    moved = tmp_path / "b" / "venv"
    shutil.copytree(small_venv, moved, symlinks=True)
    (moved / "old-file").write_text("left by the copy\n")
    env = _bare_env(RRR3_VENV=str(moved), PYTHON=os.path.realpath(sys.executable),
                    PIP_CONFIG_FILE=os.devnull, PIP_INDEX_URL="http://127.0.0.1:9/simple",
                    PIP_NO_INPUT="1")
    rc, out = _run(["bash", str(REPO / "tools" / "setup.sh")], tmp_path, env,
                   tmp_path / "setup.log", SMALL_S)
    assert rc == 1 and "cannot reach the Python package registry" in out, out
    assert (f"the venv at {moved}: it was made for another path (its pyvenv.cfg names "
            f"{small_venv}): recreating it") in out, out
    assert not (moved / "old-file").exists()
    assert f"-m venv {moved}" in (moved / "pyvenv.cfg").read_text()
    assert f'VIRTUAL_ENV="{moved}"' in (moved / "bin" / "activate").read_text()
    assert (moved / ".rrr3-mode").read_text() == "pip\n"
    assert not (moved / ".rrr3-setup-stamp").exists()
    assert str(small_venv) in (small_venv / "pyvenv.cfg").read_text()  # the original is kept


def test_the_shared_venv_is_at_home(tmp_path):
    """The venv this suite runs in is not taken for one made elsewhere (as `make setup` sees
    it here: a sourced ROS 2, if any, decides the mode)."""
    rc, out = _setup_check(VENV, tmp_path / "check.log", {**os.environ, "RRR3_VENV": str(VENV)})
    assert "another path" not in out and "would recreate" not in out, out
    assert (rc, "up to date" in out) in ((0, True), (1, False)), out
