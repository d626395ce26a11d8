#!/usr/bin/env bash
# The lint and type gates of `make test` (tools/run_tests.sh runs this first), over the whole tree:
# src/, tests/, tools/ and bench/, every Python file in them. ruff (ruff.toml) checks it in one
# run. mypy (mypy.ini) checks it in one run per package folder (src/<pkg>/: the package, its test/
# and setup.py, whose module names repeat from package to package: test_params, conftest, setup)
# and one run for tests/, tools/ and bench/ together. Exit 0 only when every run is clean.
# Usage: tools/lint.sh [--fix]   (--fix lets ruff apply its safe fixes: import order, unused
# imports, the Python 3.11 spelling of annotations)
set -uo pipefail
ROOT="$(cd "$(dirname "${BASH_SOURCE[0]}")/.." && pwd)"
cd "$ROOT"

TREE=(src tests tools bench)
fix=()
[[ "${1:-}" == "--fix" ]] && fix=(--fix)
rc=0
ruff check --no-cache "${fix[@]}" "${TREE[@]}" || rc=1

# one mypy run per group of folders whose module names do not collide
groups=()
for pkg in src/*/; do
    [[ -n "$(find "$pkg" -name '*.py' -print -quit)" ]] && groups+=("${pkg%/}")
done
groups+=("tests tools bench")
# the runs share one cache (the standard library's, numpy's and the packages' analysis is done
# once), made fresh for this lint and removed after it: no state carries over between lints
cache="$(mktemp -d)"
trap 'rm -rf "$cache"' EXIT
for group in "${groups[@]}"; do
    # shellcheck disable=SC2086  # a group is a space-separated list of folders
    mypy --cache-dir="$cache" $group || rc=1
done
if [[ $rc -ne 0 ]]; then
    echo "lint: FAILED (ruff and/or mypy above), ${TREE[*]}" >&2
    exit 1
fi
echo "lint: clean (ruff; mypy in ${#groups[@]} runs), ${TREE[*]}"
