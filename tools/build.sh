#!/usr/bin/env bash
# colcon build of ros2_ws/ (what `make build` runs), skipped when nothing changed.
#
# A stamp (ros2_ws/install/.rrr3-build-stamp) holds a fingerprint of every file under src/ (path,
# modification time, size; caches left out) and of the venv's set-up stamp; colcon runs only when it
# differs. The fingerprint is taken before the build, so an edit made during it triggers the next one.
# RRR3_BUILD_FORCE=1 always runs colcon; extra arguments go to `colcon build`.
set -euo pipefail
ROOT="$(cd "$(dirname "${BASH_SOURCE[0]}")/.." && pwd)"
WS="$ROOT/ros2_ws"
STAMP="$WS/install/.rrr3-build-stamp"
VENV="${RRR3_VENV:-$ROOT/.venv}"

fingerprint() {
    {
        cat "$VENV/.rrr3-setup-stamp" 2>/dev/null || true
        echo "args: $*"
        find "$ROOT/src" \( -name __pycache__ -o -name .pytest_cache -o -name '*.egg-info' \) -prune \
            -o -type f -printf '%P %T@ %s\n' | LC_ALL=C sort
    } | sha256sum | cut -d' ' -f1
}
WANT="$(fingerprint "$@")"
if [[ "${RRR3_BUILD_FORCE:-0}" != 1 && -f "$STAMP" && "$(cat "$STAMP")" == "$WANT" ]]; then
    echo "build: up to date (nothing under src/ changed since the last build)"
    exit 0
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
# numba's on-disk cache (cache=True, __pycache__/*.nbi, *.nbc next to the installed modules) is
# keyed by each kernel's own source file, not by the kernels it calls in other files: after a
# rebuild that changed a callee only, a cached caller can carry the old callee (seen: a segfault
# once control_terms' scratch tuple changed). A build therefore starts the cache afresh (the next
# run compiles once, ~12 s: bench_plant numba_compile_cold_s).
# Runs from the source tree (bench scripts, tools/bench_compare.py) cache next to src/ likewise.
find "$WS/install" "$ROOT/src" \( -name '*.nbi' -o -name '*.nbc' \) -delete
echo "$WANT" > "$STAMP"
echo "build: done in $((SECONDS - T0)) s"
