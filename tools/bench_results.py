"""The benchmarks' one results file: ``results/bench/bench.json``, merged key by key.

Each ``bench/*.py`` of ``make bench`` writes its own keys into the same JSON object (the Makefile
removes the file before the run), so one run's keys sit side by side.
"""

from __future__ import annotations

import json
import subprocess
import tarfile
from collections.abc import Mapping
from pathlib import Path
from typing import Any

ROOT = Path(__file__).resolve().parents[1]
#: the file make bench fills
BENCH_JSON = ROOT / "results" / "bench" / "bench.json"


def merge_bench_keys(keys: Mapping[str, Any], path: Path = BENCH_JSON) -> Path:
    """Merge ``keys`` into the JSON object at ``path`` (made, with its folder, if absent); the
    keys given replace those of the same name. Returns ``path``."""
    path.parent.mkdir(parents=True, exist_ok=True)
    data = json.loads(path.read_text()) if path.exists() else {}
    data.update(keys)
    path.write_text(json.dumps(data, indent=2) + "\n")
    return path


#: words in a benchmark key whose values are better when larger (real-time factors, rates)
LARGER_IS_BETTER = ("rtf", "per_s", "per_wall_s")


def better(key: str):
    """``max`` for a key whose values are better when larger (``LARGER_IS_BETTER``), else
    ``min`` (times): how several measurements of one key reduce to the best."""
    return max if any(tag in key for tag in LARGER_IS_BETTER) else min


def export_tree(rev: str, dest: Path) -> Path:
    """The src/ tree of git revision ``rev`` (a baseline to measure beside the working tree),
    extracted under ``dest``; returns dest / 'src'."""
    dest.mkdir(parents=True, exist_ok=True)
    archive = dest / "src.tar"
    with open(archive, "wb") as fh:
        subprocess.run(["git", "-C", str(ROOT), "archive", "--format=tar", rev, "src"], stdout=fh,
                       check=True, timeout=120)
    with tarfile.open(archive) as tar:
        tar.extractall(dest)
    return dest / "src"
