#!/usr/bin/env python3
"""Rewrite the build host's Python paths baked into the ROS 2 wheels (see shared notes
ros2-on-pip.md).

The PyPI wheels of ROS 2 were built in manylinux containers whose interpreter lived under
``/opt/python/cpXY-cpXY``.  Their exported CMake targets (``share/*/cmake/*Export.cmake``) and a few
other text files (ament index ``parent_prefix_path`` markers, ``*.cmake`` config files) still name
it, and CMake refuses to generate while an imported target points at a directory that does not
exist.

Rewrites, for any tag ``cpXY-cpXY`` (generic over the Python version):
  /opt/python/<tag>/include/pythonX.Y[t]
      -> the sysconfig include dir of this Python
  /opt/python/<tag>/lib/pythonX.Y/site-packages/numpy/_core/include
  /opt/python/<tag>/lib/pythonX.Y/site-packages/numpy/core/include
      -> numpy.get_include()
  /opt/python/<tag>  (anything else)
      -> this environment's prefix (sys.prefix)

Run with the venv's interpreter: ``python tools/fix_cmake_paths.py [PREFIX]`` (PREFIX defaults to
sys.prefix).  Idempotent; prints how many files it changed.  Exit status 0 on success.
"""
from __future__ import annotations

import os
import re
import sys
import sysconfig

__all__ = ["rewrite_text", "fix_prefix", "main"]

_TAG = r"/opt/python/cp\d+-cp\d+t?"
_NUMPY_INC = re.compile(_TAG + r"/lib/python\d+\.\d+t?/site-packages/numpy/(?:_core|core)/include")
_PY_INC = re.compile(_TAG + r"/include/python\d+\.\d+t?")
_PREFIX = re.compile(_TAG + r"(?=[/;\"'\s)]|$)")
_NEEDLE = b"/opt/python/cp"
# Text files only: the directories where the wheels keep CMake and ament index data.
_SCAN_DIRS = ("share", "lib/cmake")
_MAX_BYTES = 4 * 1024 * 1024


def rewrite_text(text: str, python_include: str, numpy_include: str, prefix: str) -> str:
    """Return ``text`` with every build-host Python path replaced (specific patterns first)."""
    text = _NUMPY_INC.sub(numpy_include.replace("\\", "/"), text)
    text = _PY_INC.sub(python_include.replace("\\", "/"), text)
    return _PREFIX.sub(prefix.replace("\\", "/"), text)


def fix_prefix(prefix: str) -> int:
    """Rewrite every text file under ``prefix``/share and ``prefix``/lib/cmake; return the count
    changed."""
    import numpy  # the venv's numpy: the one the generated Python extensions will be built against

    python_include = sysconfig.get_paths()["include"]
    numpy_include = numpy.get_include()
    for needed in (python_include, numpy_include):
        if not os.path.isdir(needed):
            raise SystemExit(f"fix_cmake_paths: expected include directory {needed} does not exist "
                             "(install the Python development headers)")
    changed = 0
    for sub in _SCAN_DIRS:
        root = os.path.join(prefix, sub)
        for dirpath, _dirnames, filenames in os.walk(root):
            for name in filenames:
                path = os.path.join(dirpath, name)
                if os.path.islink(path) or os.path.getsize(path) > _MAX_BYTES:
                    continue
                with open(path, "rb") as fh:
                    raw = fh.read()
                if _NEEDLE not in raw or b"\0" in raw:
                    continue
                new = rewrite_text(raw.decode("utf-8"), python_include, numpy_include, prefix)
                if new.encode("utf-8") != raw:
                    with open(path, "w", encoding="utf-8") as fh:
                        fh.write(new)
                    changed += 1
    return changed


def main(argv: list[str] | None = None) -> int:
    """Rewrite the files of the prefix argv[0] (default sys.prefix, ``fix_prefix``); 0."""
    argv = sys.argv[1:] if argv is None else argv
    prefix = os.path.abspath(argv[0]) if argv else sys.prefix
    n = fix_prefix(prefix)
    print(f"fix_cmake_paths: rewrote {n} file(s) under {prefix}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
