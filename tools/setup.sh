#!/usr/bin/env bash
# Set up the project's Python environment (.venv/ at the repository root), idempotently.
#
#   tools/setup.sh            (what `make setup` runs)
#   tools/setup.sh --check    (say what it would do, change nothing; exit 0 when up to date, else 1)
#
# Two ways:
#  * A ROS 2 is already sourced (ROS_DISTRO set and `python3 -c "import rclpy"` works): the venv is
#    created with --system-site-packages and only the non-ROS Python requirements that the system
#    lacks are installed into it (requirements/python.txt, no dependency resolution, so the system's
#    numpy, the one its rclpy was built against, is never shadowed).
#  * Otherwise (a bare machine): Python 3.10-3.13, CMake and a C/C++ compiler are checked first, then
#    the pinned ROS 2 Jazzy wheels (requirements/ros-jazzy.txt) and the Python requirements are
#    installed from the package registry, and the build host's paths baked into the wheels' CMake
#    files are rewritten (tools/fix_cmake_paths.py).
#
# A stamp file (.venv/.rrr3-setup-stamp) holds the hash of the requirement files, this script, the
# path fixer, the mode, the interpreter and the venv's own path (also written out, `venv=<path>`):
# when it matches, the script is a no-op (~1 s). The stamp is written last, so a set-up interrupted
# half-way is simply redone by running the script again. A venv is deleted and recreated when its
# interpreter no longer runs, when it runs another Python or mode, and when it was made for another
# path. A venv moved or copied with its checkout keeps its old place in its scripts' #! lines and in
# the CMake files the path fixer wrote, so its commands would run, and its builds use, the original
# venv: it is recognised by the `command` line of pyvenv.cfg, the VIRTUAL_ENV of bin/activate or the
# stamp's venv= line naming another path than the venv's own (compared after resolving symlinks).
#
# Environment: PYTHON (interpreter to build the venv from; default python3), RRR3_VENV (default
# <repo>/.venv), RRR3_SETUP_FORCE=1 (ignore the stamp).
set -euo pipefail

CHECK=0
case "${1:-}" in
    "") ;;
    --check) CHECK=1 ;;
    *) printf 'usage: tools/setup.sh [--check]\n' >&2; exit 2 ;;
esac

ROOT="$(cd "$(dirname "${BASH_SOURCE[0]}")/.." && pwd)"
VENV="${RRR3_VENV:-$ROOT/.venv}"
VENV_REAL="$(realpath -m "$VENV")"
STAMP="$VENV/.rrr3-setup-stamp"
MODEFILE="$VENV/.rrr3-mode"
REQ="$ROOT/requirements"

say() { printf 'setup: %s\n' "$*"; }
die() { printf '\nsetup: ERROR: %s\n\n' "$*" >&2; exit 1; }

# ---------------------------------------------------------------- which way
MODE=pip
if [[ -n "${ROS_DISTRO:-}" ]] && python3 -c "import rclpy" >/dev/null 2>&1; then
    MODE=system-ros
    PY="$(command -v python3)"
else
    PY="${PYTHON:-python3}"
    command -v "$PY" >/dev/null 2>&1 || die "no Python interpreter '$PY' found. Install Python 3.10-3.13
  (Debian/Ubuntu: apt-get install python3 python3-venv python3-dev) or point PYTHON=/path/to/python3.X at one."
    PY="$(command -v "$PY")"
fi

PY="$("$PY" -c "import sys; print(sys.executable)")"
PYVER="$("$PY" -c 'import sys; print("%d.%d" % sys.version_info[:2])')"

# Requirement files for this interpreter (a -cp3XX variant wins when it exists).
PYTAG="cp${PYVER/./}"
PYREQ="$REQ/python.txt"
[[ -f "$REQ/python-$PYTAG.txt" ]] && PYREQ="$REQ/python-$PYTAG.txt"
ROSREQ="$REQ/ros-jazzy.txt"
[[ -f "$REQ/ros-jazzy-$PYTAG.txt" ]] && ROSREQ="$REQ/ros-jazzy-$PYTAG.txt"

hash_inputs() {
    {
        echo "mode=$MODE py=$PY ver=$PYVER ros=${ROS_DISTRO:-} venv=$VENV_REAL"
        cat "$PYREQ" "$ROSREQ" "$REQ/installer.txt" "$ROOT/tools/setup.sh" "$ROOT/tools/fix_cmake_paths.py"
    } | sha256sum | cut -d' ' -f1
}
WANT="$(hash_inputs)"
STAMP_TEXT="$WANT"$'\n'"venv=$VENV_REAL"

venv_ok() { [[ -x "$VENV/bin/python" ]] && "$VENV/bin/python" -c "import sys" >/dev/null 2>&1; }

# The paths the venv names as its own place, one "<where> <path>" a line (a marker absent or in
# another form gives no line): pyvenv.cfg's `command = <python> -m venv [--options] <path>` (written
# by Python >= 3.11), the VIRTUAL_ENV="<path>" of bin/activate, and the stamp's venv=<path>.
venv_named_paths() {
    local line
    if [[ -f "$VENV/pyvenv.cfg" ]]; then
        line="$(sed -n 's/^command = .* -m venv \(.*\)$/\1/p' "$VENV/pyvenv.cfg" | tail -n1)"
        while [[ "$line" == -*" "* ]]; do line="${line#* }"; done
        [[ "$line" == /* ]] && echo "pyvenv.cfg $line"
    fi
    if [[ -f "$VENV/bin/activate" ]]; then
        line="$(sed -n "s/^[[:space:]]*\(export \)\{0,1\}VIRTUAL_ENV=[\"']\(\/[^\"']*\)[\"'].*$/\2/p" \
            "$VENV/bin/activate" | tail -n1)"
        [[ -n "$line" ]] && echo "bin/activate $line"
    fi
    if [[ -f "$STAMP" ]]; then
        line="$(sed -n 's/^venv=//p' "$STAMP" | tail -n1)"
        [[ -n "$line" ]] && echo "$(basename "$STAMP") $line"
    fi
    return 0
}

# Why the venv at $VENV must be deleted and made again (one line), or nothing when it can be kept.
recreate_reason() {
    local where path
    [[ -d "$VENV" ]] || return 0
    if ! venv_ok; then
        echo "it is broken (its interpreter does not run)"; return 0
    fi
    if [[ "$("$VENV/bin/python" -c 'import sys; print("%d.%d" % sys.version_info[:2])')" != "$PYVER" ]]; then
        echo "it uses another Python than $PYVER"; return 0
    fi
    while read -r where path; do
        if [[ "$(realpath -m "$path")" != "$VENV_REAL" ]]; then
            echo "it was made for another path (its $where names $path)"; return 0
        fi
    done < <(venv_named_paths)
    if [[ "$(cat "$MODEFILE" 2>/dev/null || true)" != "$MODE" ]]; then
        echo "it was made for another mode"; return 0
    fi
}

if [[ "${RRR3_SETUP_FORCE:-0}" != 1 && -f "$STAMP" && "$(cat "$STAMP")" == "$STAMP_TEXT" ]] && venv_ok \
        && [[ -z "$(recreate_reason)" ]]; then
    say "up to date ($MODE, Python $PYVER, $VENV)"
    exit 0
fi

if [[ "$CHECK" == 1 ]]; then
    why="$(recreate_reason)"
    if [[ ! -d "$VENV" ]]; then
        say "would create the venv at $VENV ($MODE, Python $PYVER)"
    elif [[ -n "$why" ]]; then
        say "would recreate the venv at $VENV: $why"
    else
        say "would update the venv at $VENV: its stamp does not match (requirements, set-up" \
            "files, interpreter, mode or path changed, or a set-up did not finish)"
    fi
    exit 1
fi

# ---------------------------------------------------------------- prerequisites
if [[ "$MODE" == pip ]]; then
    case "$PYVER" in
        3.10|3.11|3.12|3.13) ;;
        *) die "Python $PYVER ($PY) is not supported: the ROS 2 Jazzy wheels exist for CPython 3.10-3.13.
  Install one (e.g. apt-get install python3.12 python3.12-venv python3.12-dev, or pyenv install 3.12)
  and run again with PYTHON=python3.12." ;;
    esac
    "$PY" -c "import venv, ensurepip" >/dev/null 2>&1 || die "Python $PYVER lacks the venv/ensurepip modules.
  Debian/Ubuntu: apt-get install python$PYVER-venv"
    "$PY" - <<'EOF' || die "the C headers of Python $PYVER (Python.h) are missing: rosidl needs them to build
  message bindings. Debian/Ubuntu: apt-get install python$PYVER-dev"
import os, sys, sysconfig
sys.exit(0 if os.path.isfile(os.path.join(sysconfig.get_paths()["include"], "Python.h")) else 1)
EOF
    command -v cmake >/dev/null 2>&1 || die "CMake is missing (3.16 or newer is needed to build rrr3_msgs).
  Debian/Ubuntu: apt-get install cmake   (or: pip install cmake, then put it on PATH)"
    CMAKE_VER="$(cmake --version | head -n1 | awk '{print $3}')"
    "$PY" -c "import sys; v=tuple(int(x) for x in '$CMAKE_VER'.split('.')[:2]); sys.exit(0 if v >= (3, 16) else 1)" \
        || die "CMake $CMAKE_VER is too old: 3.16 or newer is needed. Debian/Ubuntu: apt-get install cmake"
    CC_BIN="${CC:-}"; [[ -z "$CC_BIN" ]] && for c in cc gcc clang; do command -v "$c" >/dev/null 2>&1 && { CC_BIN="$c"; break; }; done
    [[ -n "$CC_BIN" ]] && command -v "$CC_BIN" >/dev/null 2>&1 || die "no C compiler found (cc/gcc/clang).
  Debian/Ubuntu: apt-get install build-essential"
    CXX_BIN="${CXX:-}"; [[ -z "$CXX_BIN" ]] && for c in c++ g++ clang++; do command -v "$c" >/dev/null 2>&1 && { CXX_BIN="$c"; break; }; done
    [[ -n "$CXX_BIN" ]] && command -v "$CXX_BIN" >/dev/null 2>&1 || die "no C++ compiler found (c++/g++/clang++): the
  message type supports are C++. Debian/Ubuntu: apt-get install build-essential (or g++)"
fi

# ---------------------------------------------------------------- registry reachable?
# One small index query with a short timeout: a clear message instead of pip's retry stack traces.
check_registry() {
    local pipbin=("$@")
    "${pipbin[@]}" index versions ros-jazzy-rclpy --timeout 15 --retries 1 >/dev/null 2>&1
}

# ---------------------------------------------------------------- the venv
why="$(recreate_reason)"
if [[ -n "$why" ]]; then
    say "the venv at $VENV: $why: recreating it"
    rm -rf "$VENV"
fi
T0=$SECONDS
if [[ ! -d "$VENV" ]]; then
    say "creating $VENV ($MODE, Python $PYVER from $PY)"
    if [[ "$MODE" == system-ros ]]; then
        "$PY" -m venv --system-site-packages "$VENV"
    else
        "$PY" -m venv "$VENV"
    fi
fi
echo "$MODE" > "$MODEFILE"
VPY="$VENV/bin/python"

if ! check_registry "$VPY" -m pip; then
    die "cannot reach the Python package registry (pip index query for ros-jazzy-rclpy failed).
  The set-up must download the pinned wheels in requirements/. Check the network or proxy
  (pip config list; HTTPS_PROXY), then run 'make setup' again: it resumes where it stopped."
fi

# pip prints a warning per missing local find-links/index folder on some machines: keep the log readable.
pip_install() {
    local st
    set +e
    "$VPY" -m pip install --disable-pip-version-check --no-input --progress-bar off -q "$@" 2>&1 \
        | grep -v -e 'is ignored: it is neither a file nor a directory'
    st=("${PIPESTATUS[@]}")
    set -e
    return "${st[0]}"
}

# uv (requirements/installer.txt) installs the pinned closures in a fraction of pip's time (parallel
# downloads, unpacking and bytecode compilation; ~20 s against ~80 s here). uv does not read pip's
# configuration, so the index, extra indexes and find-links pip is configured with (pip config,
# PIP_* variables) are handed to it; a file: index or a find-links folder that does not exist is
# left out, as pip leaves it out with a warning.
uv_args_from_pip() {
    local line key value item
    while IFS= read -r line; do
        key="${line%%=*}"; value="${line#*=}"; value="${value#\'}"; value="${value%\'}"
        case "${key##*.}" in
            index-url|extra-index-url|find-links) ;;
            *) continue ;;
        esac
        for item in $value; do
            if [[ "$item" == file://* && ! -e "${item#file://}" ]] || [[ "$item" == /* && ! -e "$item" ]]; then
                continue
            fi
            case "${key##*.}" in
                index-url) printf '%s\n' --index-url "$item" ;;
                extra-index-url) printf '%s\n' --extra-index-url "$item" ;;
                find-links) printf '%s\n' --find-links "$item" ;;
            esac
        done
    done < <("$VPY" -m pip config list 2>/dev/null | sed 's/^:env:\./global./' | sort -u)
}
uv_install() {
    local uv="$VENV/bin/uv" args=()
    if [[ ! -x "$uv" ]]; then
        pip_install --no-deps -r "$REQ/installer.txt" || return 1
    fi
    mapfile -t args < <(uv_args_from_pip)
    # unsafe-best-match: every index is searched for the pinned version, as pip does
    "$uv" pip install --quiet --python "$VPY" --no-deps --compile-bytecode \
        --index-strategy unsafe-best-match "${args[@]}" "$@"
}

if [[ "$MODE" == pip ]]; then
    say "installing ROS 2 Jazzy wheels ($(grep -c '^ros-' "$ROSREQ") ros-* pins) and Python requirements"
    # The .txt files are complete closures (tools/freeze_requirements.py): no resolution needed.
    if ! uv_install -r "$ROSREQ" -r "$PYREQ"; then
        say "uv did not install them (see above); installing with pip"
        pip_install --no-deps -r "$ROSREQ" -r "$PYREQ" || die "pip could not install the pinned requirements (see above)."
    fi
    say "rewriting the build host's Python paths in the wheels' CMake files"
    "$VPY" "$ROOT/tools/fix_cmake_paths.py" "$VENV"
else
    # Install only what the sourced ROS 2 (system site) lacks; never shadow its numpy.
    missing="$("$VPY" - "$PYREQ" <<'EOF'
import importlib.metadata as md, re, sys
have = {re.sub(r"[-_.]+", "-", d.metadata["Name"]).lower() for d in md.distributions()}
for line in open(sys.argv[1]):
    line = line.split("#", 1)[0].strip()
    if line and re.sub(r"[-_.]+", "-", line.split("==")[0]).lower() not in have:
        print(line)
EOF
)"
    if [[ -n "$missing" ]]; then
        say "installing into the venv what the system lacks: $(echo $missing | tr '\n' ' ')"
        # shellcheck disable=SC2086
        pip_install --no-deps $missing || die "pip could not install: $missing"
    fi
fi

"$VPY" -m pip check >/dev/null 2>&1 || { say "warning: pip check reports inconsistencies:"; "$VPY" -m pip check || true; }

# ---------------------------------------------------------------- smoke test, then the stamp
"$VPY" -c "import rclpy, numpy, scipy, numba, yaml, matplotlib, rosbags, mcap, pytest, ament_index_python, colcon_core" \
    || die "the environment was installed but an import failed (see above)."
command -v colcon >/dev/null 2>&1 || [[ -x "$VENV/bin/colcon" ]] || die "colcon is not available."

printf '%s\n' "$STAMP_TEXT" > "$STAMP"
say "done in $((SECONDS - T0)) s: $(du -sh "$VENV" | cut -f1) at $VENV, $("$VPY" -m pip list 2>/dev/null | grep -c '^ros-' || true) ros-* distributions"
