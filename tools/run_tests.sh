#!/usr/bin/env bash
# Run every test suite (what `make test` runs after set-up and build), one pytest process per
# folder, as `colcon test` does per package: each package's src/<pkg>/test/, then tests/.
# Separate processes keep the suites independent (their conftest.py files, equal test file names,
# and the rclpy state of one never leak into another). pytest's exit 5 ("no tests collected") is a
# failure. Before the suites: the lint and type gates (tools/lint.sh); a finding fails the run. A last line sums all runs up: "N passed, N failed, N skipped" (xfail counts as skipped).
# Extra arguments go to every pytest run (e.g. tools/run_tests.sh -x -k roundtrip).
set -euo pipefail
ROOT="$(cd "$(dirname "${BASH_SOURCE[0]}")/.." && pwd)"
cd "$ROOT"
REPORTS="$ROOT/ros2_ws/log/pytest"
rm -rf "$REPORTS"; mkdir -p "$REPORTS"

dirs=()
for d in src/*/test tests; do [[ -d "$d" ]] && dirs+=("$d"); done
[[ ${#dirs[@]} -gt 0 ]] || { echo "run_tests: no test folders found" >&2; exit 1; }

failed=()
# The lint and type gates first (tools/lint.sh: ruff + mypy on the core packages); their closing
# line is not a test count, and the summary below stays the last line.
echo "=== lint (tools/lint.sh)"
if ! bash "$ROOT/tools/lint.sh"; then
    failed+=("lint (tools/lint.sh)")
fi

for d in "${dirs[@]}"; do
    name="${d//\//_}"
    echo "=== pytest $d"
    set +e
    # each suite in a DDS domain of its own, locked for its life (rrr3_bringup.isolation; a
    # ROS_DOMAIN_ID set by the caller wins), inherited by the processes its tests start
    python -m rrr3_bringup.isolation \
        python -m pytest -q -p no:cacheprovider --junitxml="$REPORTS/$name.xml" "$@" "$d"
    rc=$?
    set -e
    if [[ $rc -eq 5 ]]; then
        echo "run_tests: pytest collected no tests in $d: that counts as a failure" >&2
    fi
    [[ $rc -eq 0 ]] || failed+=("$d (exit $rc)")
done

python - "$REPORTS" <<'PYEOF'
import glob, sys, xml.etree.ElementTree as ET
p = f = s = 0
for path in sorted(glob.glob(sys.argv[1] + "/*.xml")):
    for suite in ET.parse(path).getroot().iter("testsuite"):
        tests, fails = int(suite.get("tests", 0)), int(suite.get("failures", 0)) + int(suite.get("errors", 0))
        skips = int(suite.get("skipped", 0))
        p += tests - fails - skips; f += fails; s += skips
print(f"run_tests: {len(glob.glob(sys.argv[1] + '/*.xml'))} suites")
print(f"{p} passed, {f} failed, {s} skipped")
PYEOF
if [[ ${#failed[@]} -gt 0 ]]; then
    echo "run_tests: FAILED: ${failed[*]}" >&2
    exit 1
fi
