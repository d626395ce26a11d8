#!/usr/bin/env bash
# Run every test suite (what `make test` runs after set-up and build): the lint and type gates
# (tools/lint.sh), each package's src/<pkg>/test/ and the cross-package tests/, one pytest process
# per folder, as `colcon test` does per package. Separate processes keep the suites independent
# (their conftest.py files, equal test file names, and the rclpy state of one never leak into
# another); they run side by side, the two big ones with pytest-xdist workers, each worker in a
# DDS domain of its own (docs/testing.md):
#
#   1. the lint gate, numba's kernel cache filled once (tools/numba_warmup.py; a build empties
#      it) with the install space's bytecode, the rrr3_common suite and tests/test_moved_checkout.py
#      (neither calls a kernel);
#   2. once the cache is full: tests/ (RRR3_TEST_WORKERS workers, default 3),
#      src/rrr3_recording/test (2 workers) and the other package suites one after another, beside
#      what still runs of 1.;
#   3. when all that has ended: the tests of tests/ marked ``serial`` (they judge real-time
#      behaviour), alone.
#
# Each job's output goes to ros2_ws/log/pytest/<job>.log and is printed when its phase ends.
# pytest's exit 5 ("no tests collected") is a failure (for tests/: when neither of its two runs
# collected one). A finding of the lint gate fails the run. The last line sums all runs up:
# "N passed, N failed, N skipped" (xfail counts as skipped).
# Extra arguments go to every pytest run (e.g. tools/run_tests.sh -x -k roundtrip).
set -euo pipefail
ROOT="$(cd "$(dirname "${BASH_SOURCE[0]}")/.." && pwd)"
cd "$ROOT"
REPORTS="$ROOT/ros2_ws/log/pytest"
rm -rf "$REPORTS"; mkdir -p "$REPORTS"
WORKERS="${RRR3_TEST_WORKERS:-3}"
T0=$SECONDS

dirs=()
for d in src/*/test tests; do [[ -d "$d" ]] && dirs+=("$d"); done
[[ ${#dirs[@]} -gt 0 ]] || { echo "run_tests: no test folders found" >&2; exit 1; }

failed=()
declare -A rc_of   # job name -> exit code
declare -A pid_job # pid -> job name
started=()         # job names in start order (their logs are printed in this order)

# start NAME CMD...: CMD in the background, its output into $REPORTS/NAME.log
start() {
    local name="$1"; shift
    "$@" > "$REPORTS/$name.log" 2>&1 &
    pid_job[$!]="$name"
    started+=("$name")
    echo "run_tests: $(( SECONDS - T0 )) s: started $name"
}

# wait_for [NAME]: wait until job NAME has ended (no NAME: every job), noting the exit code of
# each job that ends meanwhile
wait_for() {
    local pid rc
    while [[ ${#pid_job[@]} -gt 0 ]]; do
        [[ $# -gt 0 && -n "${rc_of[$1]:-}" ]] && return 0
        set +e
        wait -n -p pid "${!pid_job[@]}"
        rc=$?
        set -e
        rc_of[${pid_job[$pid]}]=$rc
        echo "run_tests: $(( SECONDS - T0 )) s: ${pid_job[$pid]} ended (exit $rc)"
        unset "pid_job[$pid]"
    done
}

# print_logs: the logs of the jobs started so far, in start order
print_logs() {
    local name
    for name in "${started[@]}"; do
        echo "=== $name"
        cat "$REPORTS/$name.log"
    done
    started=()
}

# pytest_suite NAME DIR ARGS...: one pytest run in a DDS domain of its own, locked for its life
# (rrr3_bringup.isolation; a ROS_DOMAIN_ID set by the caller wins), inherited by the processes
# its tests start (xdist workers take one of their own: the suites' conftest.py)
pytest_suite() {
    local name="$1" dir="$2"; shift 2
    python -m rrr3_bringup.isolation \
        python -m pytest -q -p no:cacheprovider --junitxml="$REPORTS/$name.xml" "$@" "$dir"
}

# the package suites without workers, one after another (a few seconds each)
small_suites() {
    local d rc=0
    for d in "$@"; do
        echo "=== pytest $d"
        pytest_suite "${d//\//_}" "$d" "${EXTRA[@]}" || rc=$?
        echo "$d exit $rc" >> "$REPORTS/small_suites.rc"
        rc=0
    done
}

# tests/ in two runs (tests/conftest.py, RRR3_TEST_PHASE): the workers' pool, then the serial rest;
# the copied-checkout test (it builds a copy of the workspace and calls no kernel) runs on its own
# in phase 1
CHECKOUT_TEST=tests/test_moved_checkout.py
tests_parallel() {
    local ignore=()
    [[ -f "$CHECKOUT_TEST" ]] && ignore=(--ignore="$CHECKOUT_TEST")
    RRR3_TEST_PHASE=parallel pytest_suite tests tests -n "$WORKERS" "${XDIST[@]}" "${ignore[@]}" \
        "${EXTRA[@]}"
}
tests_checkout() {
    RRR3_TEST_PHASE=parallel pytest_suite tests_checkout "$CHECKOUT_TEST" "${EXTRA[@]}"
}
tests_serial() {
    RRR3_TEST_PHASE=serial pytest_suite tests_serial tests "${EXTRA[@]}"
}

warm_up() {
    python -m compileall -q "$ROOT/ros2_ws/install" > /dev/null
    python "$ROOT/tools/numba_warmup.py"
}

EXTRA=("$@")
# RRR3_CPU_LOG=FILE: every test's CPU (its own and its waited-for children's) into FILE, one JSON
# line per phase (tools/cpu_per_test.py; `python tools/cpu_per_test.py FILE` sums it up)
if [[ -n "${RRR3_CPU_LOG:-}" ]]; then
    export PYTHONPATH="$ROOT/tools${PYTHONPATH:+:$PYTHONPATH}"
    EXTRA+=(-p cpu_per_test)
fi
XDIST=(--dist loadgroup --no-loadscope-reorder)
small=()
for d in "${dirs[@]}"; do
    case "$d" in
        tests|src/rrr3_recording/test|src/rrr3_common/test) ;;
        *) small+=("$d") ;;
    esac
done

# 1. the gates, the caches and the suite that needs no kernel; the other suites wait for the
# kernel cache only
start lint bash "$ROOT/tools/lint.sh"
start warm_up warm_up
[[ -d src/rrr3_common/test ]] && start pytest_src_rrr3_common_test \
    pytest_suite src_rrr3_common_test src/rrr3_common/test "${EXTRA[@]}"
[[ -f "$CHECKOUT_TEST" ]] && start pytest_tests_checkout tests_checkout
wait_for warm_up

# 2. the suites, side by side
[[ -d tests ]] && start pytest_tests tests_parallel
[[ -d src/rrr3_recording/test ]] && start pytest_src_rrr3_recording_test \
    pytest_suite src_rrr3_recording_test src/rrr3_recording/test -n 2 "${XDIST[@]}" "${EXTRA[@]}"
rm -f "$REPORTS/small_suites.rc"
[[ ${#small[@]} -gt 0 ]] && start small_suites small_suites "${small[@]}"
wait_for
print_logs

# 3. the real-time tests of tests/, alone
[[ -d tests ]] && start pytest_tests_serial tests_serial
wait_for
print_logs

# verdicts
[[ ${rc_of[lint]} -eq 0 ]] || failed+=("lint (tools/lint.sh)")
[[ ${rc_of[warm_up]} -eq 0 ]] || failed+=("numba warm-up (tools/numba_warmup.py)")
verdict() {  # verdict DIR RC: a suite's exit code (5: nothing collected) into failed
    if [[ $2 -eq 5 ]]; then
        echo "run_tests: pytest collected no tests in $1: that counts as a failure" >&2
    fi
    [[ $2 -eq 0 ]] || failed+=("$1 (exit $2)")
}
[[ -d src/rrr3_common/test ]] && verdict src/rrr3_common/test "${rc_of[pytest_src_rrr3_common_test]}"
[[ -d src/rrr3_recording/test ]] && verdict src/rrr3_recording/test "${rc_of[pytest_src_rrr3_recording_test]}"
if [[ ${#small[@]} -gt 0 ]]; then
    while read -r d _ rc; do verdict "$d" "$rc"; done < "$REPORTS/small_suites.rc"
fi
[[ -f "$CHECKOUT_TEST" ]] && verdict "$CHECKOUT_TEST" "${rc_of[pytest_tests_checkout]}"
if [[ -d tests ]]; then
    # two runs of one folder: "nothing collected" in one of them is no failure by itself
    par=${rc_of[pytest_tests]} ser=${rc_of[pytest_tests_serial]}
    if [[ $par -eq 5 && $ser -eq 5 ]]; then
        verdict tests 5
    else
        [[ $par -eq 5 ]] && par=0
        [[ $ser -eq 5 ]] && ser=0
        verdict "tests (parallel)" "$par"
        verdict "tests (serial)" "$ser"
    fi
fi

echo "run_tests: done in $(( SECONDS - T0 )) s"
python - "$REPORTS" <<'PYEOF'
import glob, sys, xml.etree.ElementTree as ET
p = f = s = 0
for path in sorted(glob.glob(sys.argv[1] + "/*.xml")):
    for suite in ET.parse(path).getroot().iter("testsuite"):
        tests, fails = int(suite.get("tests", 0)), int(suite.get("failures", 0)) + int(suite.get("errors", 0))
        skips = int(suite.get("skipped", 0))
        p += tests - fails - skips; f += fails; s += skips
print(f"run_tests: {len(glob.glob(sys.argv[1] + '/*.xml'))} pytest runs")
print(f"{p} passed, {f} failed, {s} skipped")
PYEOF
if [[ ${#failed[@]} -gt 0 ]]; then
    echo "run_tests: FAILED: ${failed[*]}" >&2
    exit 1
fi
