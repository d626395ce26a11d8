#!/usr/bin/env bash
# The lint and type gates of `make test` (tools/run_tests.sh runs this first): ruff (ruff.toml:
# pycodestyle, pyflakes, isort, a pydocstyle subset; line length 100) and mypy (mypy.ini) on the
# core packages: rrr3_model, the rrr3_sim core, the rrr3_control core, the scenario / closed loop
# of rrr3_bringup, and the tools that generate from the parameter schema. Exit 0 only when both
# are clean. The files in ruff.toml's per-file-ignores (being edited by others while the gate was
# set up) are still checked for everything but the listed rules; that list only shrinks.
# Usage: tools/lint.sh [--fix]   (--fix lets ruff sort imports and drop unused ones)
set -uo pipefail
ROOT="$(cd "$(dirname "${BASH_SOURCE[0]}")/.." && pwd)"
cd "$ROOT"

SCOPE=(
    src/rrr3_model/rrr3_model
    src/rrr3_sim/rrr3_sim/__init__.py src/rrr3_sim/rrr3_sim/errors.py
    src/rrr3_sim/rrr3_sim/integrators.py src/rrr3_sim/rrr3_sim/disturbance.py
    src/rrr3_sim/rrr3_sim/plant.py src/rrr3_sim/rrr3_sim/step_schedule.py
    src/rrr3_control/rrr3_control/__init__.py src/rrr3_control/rrr3_control/errors.py
    src/rrr3_control/rrr3_control/rac.py src/rrr3_control/rrr3_control/fuzzy.py
    src/rrr3_control/rrr3_control/afc.py src/rrr3_control/rrr3_control/trajectory.py
    src/rrr3_control/rrr3_control/setpoint_buffer.py src/rrr3_control/rrr3_control/conversions.py
    src/rrr3_control/rrr3_control/controllers.py src/rrr3_control/rrr3_control/setpoint_check.py
    src/rrr3_study/rrr3_study/scenario.py src/rrr3_study/rrr3_study/closed_loop.py
    src/rrr3_study/rrr3_study/metrics.py src/rrr3_study/rrr3_study/fast_loop.py
    src/rrr3_sim/rrr3_sim/sensor_models.py src/rrr3_control/rrr3_control/inertia_estimation.py
    src/rrr3_study/rrr3_study/divergence.py src/rrr3_study/rrr3_study/sweep.py
    src/rrr3_study/rrr3_study/stray_burst.py src/rrr3_recording/rrr3_recording/coverage.py
    src/rrr3_bringup/rrr3_bringup/graph_parameters.py src/rrr3_bringup/rrr3_bringup/isolation.py
    src/rrr3_bringup/rrr3_bringup/scheduling.py src/rrr3_study/rrr3_study/adaptive_afc_study.py
    src/rrr3_common/rrr3_common/diagnostics.py src/rrr3_common/rrr3_common/visualization.py
    src/rrr3_study/rrr3_study/errors.py src/rrr3_study/rrr3_study/run_data.py
    src/rrr3_study/rrr3_study/__init__.py
    tools/params_schema.py
)

fix=()
[[ "${1:-}" == "--fix" ]] && fix=(--fix)
rc=0
ruff check --no-cache "${fix[@]}" "${SCOPE[@]}" || rc=1
mypy --no-incremental --cache-dir=/dev/null "${SCOPE[@]}" || rc=1
if [[ $rc -ne 0 ]]; then
    echo "lint: FAILED (ruff and/or mypy above), ${#SCOPE[@]} paths" >&2
    exit 1
fi
echo "lint: clean (ruff, mypy), ${#SCOPE[@]} paths"
