#!/usr/bin/env python3
"""``ros2 run PKG EXE [args...]`` for environments without ros2cli (the PyPI wheels have none).

Resolves the executable exactly as ros2run does: the package's prefix from the ament index
(``ament_index_python.get_package_prefix``), then the executable file ``<prefix>/lib/<pkg>/<exe>``,
and replaces this process with it (``os.execv``: signals such as SIGINT reach the node directly).
When the real ``ros2`` command exists (a full ROS 2 install) it is used instead, unless
``RRR3_NO_ROS2CLI=1``.

    python tools/ros2run.py rrr3_control controller --ros-args -p mode:=flrac_afc
    python tools/ros2run.py --list rrr3_bringup
"""
from __future__ import annotations

import os
import shutil
import sys

__all__ = ["ExecutableNotFoundError", "find_executable", "list_executables", "main"]


class ExecutableNotFoundError(LookupError):
    """The package is not in the ament index, or has no such executable in lib/<pkg>/."""


def _package_libdir(package: str) -> str:
    from ament_index_python.packages import PackageNotFoundError, get_package_prefix

    try:
        prefix = get_package_prefix(package)
    except PackageNotFoundError as exc:
        raise ExecutableNotFoundError(
            f"package '{package}' is not in the ament index (AMENT_PREFIX_PATH="
            f"{os.environ.get('AMENT_PREFIX_PATH', '')!r}); build the workspace and source "
            "ros2_ws/install/setup.bash (or tools/env.sh)") from exc
    return os.path.join(prefix, "lib", package)


def list_executables(package: str) -> list[str]:
    """Names of the executable files in ``<prefix>/lib/<package>/`` (sorted), as ros2run lists
    them."""
    libdir = _package_libdir(package)
    if not os.path.isdir(libdir):
        return []
    return sorted(name for name in os.listdir(libdir)
                  if os.path.isfile(os.path.join(libdir, name))
                  and os.access(os.path.join(libdir, name), os.X_OK))


def find_executable(package: str, executable: str) -> str:
    """Absolute path of ``<prefix>/lib/<package>/<executable>``; raises ExecutableNotFoundError."""
    libdir = _package_libdir(package)
    path = os.path.join(libdir, executable)
    if not (os.path.isfile(path) and os.access(path, os.X_OK)):
        found = list_executables(package)
        raise ExecutableNotFoundError(f"no executable '{executable}' in {libdir} "
                                      f"(found: {found or 'none'})")
    return path


def main(argv: list[str] | None = None) -> int:
    """The command line (module docstring): replaced by the executable; 1 or 2 when refused."""
    argv = sys.argv[1:] if argv is None else argv
    if len(argv) == 2 and argv[0] == "--list":
        try:
            print("\n".join(list_executables(argv[1])))
        except ExecutableNotFoundError as exc:
            print(f"ros2run: {exc}", file=sys.stderr)
            return 1
        return 0
    if len(argv) < 2 or argv[0].startswith("-"):
        print(__doc__, file=sys.stderr)
        return 2
    package, executable, rest = argv[0], argv[1], argv[2:]
    ros2 = shutil.which("ros2")
    if ros2 and os.environ.get("RRR3_NO_ROS2CLI", "0") != "1":
        os.execv(ros2, [ros2, "run", package, executable, *rest])
    try:
        path = find_executable(package, executable)
    except ExecutableNotFoundError as exc:
        print(f"ros2run: {exc}", file=sys.stderr)
        return 1
    sys.stdout.flush()
    os.execv(path, [path, *rest])
    return 0  # not reached


if __name__ == "__main__":
    sys.exit(main())
