"""Reading the project's YAML files: parsed once per file version, with libyaml when present.

Every configuration file a run reads (robot, plant, controller, trajectory and sensor files given
by path, scenario.yaml, the named disturbances, a sweep spec) goes through ``read_yaml``; the
schemas (package data, ``schema.load_schema``) are read once per process anyway. A sweep builds
two scenarios per run, each reading scenario.yaml and disturbances.yaml: with PyYAML's
pure-Python parser that was ~4 ms a file, a fifth of a 5 s run's wall time on the fast engine.
The parse of a file is kept per (path, modification time, size), so an edited file is read
again, and each caller gets its own deep copy. ``yaml.CSafeLoader`` (libyaml's scanner and
parser, PyYAML's safe constructor: the same values) is used when PyYAML was built with it, else
``yaml.SafeLoader``.
"""

from __future__ import annotations

import copy
import os
from pathlib import Path
from typing import Any

import yaml

__all__ = ["read_yaml", "LOADER"]

#: the safe loader used: libyaml's when available
LOADER = getattr(yaml, "CSafeLoader", yaml.SafeLoader)

_CACHE: dict[tuple[str, int, int], Any] = {}


def read_yaml(path: str | os.PathLike[str]) -> Any:
    """The parsed content of the YAML file at ``path`` (a fresh copy; None for an empty file).

    Raises OSError when the file cannot be read and yaml.YAMLError when it does not parse, as
    ``yaml.safe_load(open(path))`` does.
    """
    p = Path(path)
    st = p.stat()
    key = (str(p.resolve()), st.st_mtime_ns, st.st_size)
    if key not in _CACHE:
        with open(p, encoding="utf-8") as fh:
            _CACHE[key] = yaml.load(fh, Loader=LOADER)  # noqa: S506 - a safe loader
    return copy.deepcopy(_CACHE[key])
