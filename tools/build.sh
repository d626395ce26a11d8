#!/usr/bin/env bash
# colcon build of ros2_ws/ (what `make build` runs), skipped when nothing changed.
#
# A stamp (ros2_ws/install/.rrr3-build-stamp) holds a fingerprint of every file under src/ (path,
# modification time, size; caches left out), of the venv's set-up stamp and of the workspace's own
# path (also written out, `root=<path>`); colcon runs only when it differs. The fingerprint is taken
# before the build, so an edit made during it triggers the next one.
#
# A checkout moved or copied with its ros2_ws/build and install/ keeps trees made for the old path:
# CMake's cache, Makefiles and cmake_install.cmake, colcon's sitecustomize.py and setup scripts all
# name it, and building there writes into the original (CMake only prints an error, exits 0, and
# installs into the old prefix). Before anything else the script therefore reads where each tree
# says it lives (the stamp's root=, every build/*/CMakeCache.txt's CMAKE_CACHEFILE_DIR, colcon's
# build/*/prefix_override/sitecustomize.py, install/setup.sh, install/local_setup.sh and every
# install/*/share/*/package.sh) and, when one names another path, removes build/ and install/ and
# builds afresh. After colcon, a "CMake Error" in any package's stderr log fails the build even when
# colcon reported success, and the trees are checked again.
#
#   tools/build.sh [colcon build arguments]
#   tools/build.sh --check    (say what it would do, change nothing; exit 0 when up to date, else 1)
# RRR3_BUILD_FORCE=1 always runs colcon.
set -euo pipefail
CHECK=0
if [[ "${1:-}" == --check ]]; then
    [[ $# -eq 1 ]] || { echo "usage: tools/build.sh --check (alone)" >&2; exit 2; }
    CHECK=1; shift
fi
ROOT="$(cd "$(dirname "${BASH_SOURCE[0]}")/.." && pwd)"
WS="$ROOT/ros2_ws"
WS_REAL="$(realpath -m "$WS")"
STAMP="$WS/install/.rrr3-build-stamp"
VENV="${RRR3_VENV:-$ROOT/.venv}"
LOGS="${COLCON_LOG_PATH:-$WS/log}"

die() { printf '\nbuild: ERROR: %s\n\n' "$*" >&2; exit 1; }

# The first place a build/ or install/ tree names that is not where it lies: "<file> names <path>";
# nothing when every tree belongs here.
_names_other() {  # _names_other FILE NAMED EXPECTED
    [[ -z "$2" || "$(realpath -m "$2")" == "$(realpath -m "$3")" ]] && return 1
    echo "${1#"$WS/"} names $2"
}
foreign_tree() {
    local f named pkg
    if [[ -f "$STAMP" ]]; then
        named="$(sed -n 's/^root=//p' "$STAMP" | tail -n1)"
        _names_other "$STAMP" "$named" "$WS" && return 0
    fi
    for f in "$WS"/build/*/CMakeCache.txt; do
        [[ -f "$f" ]] || continue
        named="$(sed -n 's/^CMAKE_CACHEFILE_DIR:INTERNAL=//p' "$f" | tail -n1)"
        _names_other "$f" "$named" "$(dirname "$f")" && return 0
    done
    for f in "$WS"/build/*/prefix_override/sitecustomize.py; do
        [[ -f "$f" ]] || continue
        pkg="$(basename "$(dirname "$(dirname "$f")")")"
        named="$(sed -n "s/^ *sys\.prefix = sys\.exec_prefix = '\(.*\)'$/\1/p" "$f" | tail -n1)"
        _names_other "$f" "$named" "$WS/install/$pkg" && return 0
    done
    for f in "$WS"/install/setup.sh "$WS"/install/local_setup.sh; do
        [[ -f "$f" ]] || continue
        named="$(sed -n 's/^_colcon_prefix\(_chain\)\{0,1\}_sh_COLCON_CURRENT_PREFIX=//p' "$f" | tail -n1)"
        named="${named#\"}"; named="${named%\"}"
        _names_other "$f" "$named" "$WS/install" && return 0
    done
    for f in "$WS"/install/*/share/*/package.sh; do
        [[ -f "$f" ]] || continue
        pkg="$(basename "$(dirname "$(dirname "$(dirname "$f")")")")"
        named="$(sed -n 's/^_colcon_package_sh_COLCON_CURRENT_PREFIX=//p' "$f" | tail -n1)"
        named="${named#\"}"; named="${named%\"}"
        _names_other "$f" "$named" "$WS/install/$pkg" && return 0
    done
    return 0
}

foreign="$(foreign_tree)"
if [[ -n "$foreign" ]]; then
    if [[ "$CHECK" == 1 ]]; then
        echo "build: would remove ros2_ws/build and install/, made for another path ($foreign), and build"
        exit 1
    fi
    echo "build: ros2_ws/build and install/ were made for another path ($foreign): removing them"
    rm -rf "$WS/build" "$WS/install"
fi

fingerprint() {
    {
        cat "$VENV/.rrr3-setup-stamp" 2>/dev/null || true
        echo "root: $WS_REAL"
        echo "args: $*"
        find "$ROOT/src" \( -name __pycache__ -o -name .pytest_cache -o -name '*.egg-info' \) -prune \
            -o -type f -printf '%P %T@ %s\n' | LC_ALL=C sort
    } | sha256sum | cut -d' ' -f1
}
WANT="$(fingerprint "$@")"
STAMP_TEXT="$WANT"$'\n'"root=$WS_REAL"
if [[ "${RRR3_BUILD_FORCE:-0}" != 1 && -f "$STAMP" && "$(cat "$STAMP")" == "$STAMP_TEXT" ]]; then
    echo "build: up to date (nothing under src/ changed since the last build)"
    exit 0
fi
if [[ "$CHECK" == 1 ]]; then
    echo "build: would build (no stamp, or src/, the venv's set-up or the path changed)"
    exit 1
fi

# The venv and the ROS 2 prefix, but not this workspace's own install/ (an overlay is not sourced
# into the build of itself). env.sh and colcon's scripts are not written for `set -u`.
set +u
RRR3_ENV_NO_WORKSPACE=1 . "$ROOT/tools/env.sh"
set -u
cd "$WS"
T0=$SECONDS
rm -f "$STAMP"
colcon build \
    --parallel-workers "${RRR3_BUILD_WORKERS:-2}" \
    --cmake-args -DBUILD_TESTING=OFF -DPython3_EXECUTABLE="$(command -v python)" \
    "$@"
# CMake prints some errors and still exits 0 (a CMakeCache.txt made in another directory is one):
# colcon then reports the package finished. Its stderr log says otherwise.
errs="$(grep -l '^CMake Error' "$LOGS"/latest_build/*/stderr.log 2>/dev/null || true)"
[[ -z "$errs" ]] || die "colcon finished, but CMake reported errors (see above), in:
$errs"
foreign="$(foreign_tree)"
[[ -z "$foreign" ]] || die "after the build, a tree still belongs to another path: $foreign"
# numba's on-disk cache (cache=True, __pycache__/*.nbi, *.nbc next to the installed modules) is
# keyed by each kernel's own source file, not by the kernels it calls in other files: after a
# rebuild that changed a callee only, a cached caller can carry the old callee (seen: a segfault
# once control_terms' scratch tuple changed). A build therefore starts the cache afresh (the next
# run compiles once, ~12 s: bench_plant numba_compile_cold_s).
# Runs from the source tree (bench scripts, tools/bench_compare.py) cache next to src/ likewise.
find "$WS/install" "$ROOT/src" \( -name '*.nbi' -o -name '*.nbc' \) -delete
printf '%s\n' "$STAMP_TEXT" > "$STAMP"
echo "build: done in $((SECONDS - T0)) s"
