"""A DDS domain of its own for a run nobody watches from outside.

``reproduce``, ``cell`` (``make demo``, ``make reproduce``) and the benchmarks call ``isolate()``
before any rclpy context exists (rcl reads ``ROS_DOMAIN_ID`` when a context is initialised), so
two such runs on one machine never see each other's topics:

* the user's choice wins: ``ROS_DOMAIN_ID`` already set in the environment, or an explicit
  ``domain_id`` (the executables' ``domain_id`` parameter, >= 0), is used as it is;
* otherwise a free domain in ``DOMAINS`` (101..232: above the 1..100 that some package tests
  derive from their PID, e.g. rrr3_common's; 232 is the largest id Fast DDS's default port mapping
  allows) is taken, starting from one derived from the process id, and held with an exclusive
  ``flock`` on ``/tmp/rrr3_dds_domain_<id>.lock`` for the life of the process (the kernel drops
  the lock when the process ends, however it ends: no stale locks), or until ``release()`` (a
  test's run that has ended). A domain whose lock another live process holds is skipped, so two
  concurrent runs never share one;
* ``ROS_AUTOMATIC_DISCOVERY_RANGE=LOCALHOST`` (unless set): discovery stays on this host.

Child processes inherit the environment (``cell_processes`` children, ``make bench``'s scripts
through ``python -m rrr3_bringup.isolation CMD ...``, which keeps the lock across ``exec``).
ROS-free (tests/test_core_purity.py).
"""

from __future__ import annotations

import fcntl
import os
import sys
from collections.abc import MutableMapping
from dataclasses import dataclass

from .errors import IsolationError

__all__ = ["DOMAINS", "LOCK_DIR", "Isolation", "IsolationError", "choose_domain", "isolate",
           "main", "release"]

#: Domain ids this module hands out.
DOMAINS = range(101, 233)
LOCK_DIR = "/tmp"
#: The locks this process holds: domain id -> open file descriptor (kept until exit).
_HELD: dict = {}


@dataclass(frozen=True)
class Isolation:
    """The domain a run uses: domain_id; source: 'environment' (ROS_DOMAIN_ID was set),
    'parameter' (explicit), 'own' (chosen and locked here); lock: the lock file or ''."""

    domain_id: int
    source: str
    lock: str = ""

    def describe(self) -> str:
        where = {"environment": "ROS_DOMAIN_ID from the environment",
                 "parameter": "the domain_id parameter",
                 "own": f"a domain of its own, locked by {self.lock}"}[self.source]
        return f"DDS domain {self.domain_id} ({where})"


def _lock_path(domain: int, lock_dir: str) -> str:
    return os.path.join(lock_dir, f"rrr3_dds_domain_{domain}.lock")


def _try_lock(domain: int, lock_dir: str) -> int | None:
    """An fd holding the exclusive lock of ``domain``, or None when another process holds it."""
    if domain in _HELD:
        return None  # this process already uses it for another run
    path = _lock_path(domain, lock_dir)
    fd = os.open(path, os.O_RDWR | os.O_CREAT, 0o666)
    try:
        fcntl.flock(fd, fcntl.LOCK_EX | fcntl.LOCK_NB)
    except OSError:
        os.close(fd)
        return None
    os.ftruncate(fd, 0)
    os.write(fd, f"{os.getpid()}\n".encode())
    return fd


def isolate(domain_id: int = -1, environ: MutableMapping[str, str] | None = None,
            lock_dir: str = LOCK_DIR, pid: int | None = None) -> Isolation:
    """Set ``ROS_DOMAIN_ID`` (and the discovery range) in ``environ`` (os.environ) for this run;
    see the module docstring. domain_id >= 0: that one; -1: the environment's, else one of its
    own. Call it before rclpy.init. IsolationError when every domain in DOMAINS is taken."""
    env = os.environ if environ is None else environ
    env.setdefault("ROS_AUTOMATIC_DISCOVERY_RANGE", "LOCALHOST")
    if domain_id >= 0:
        if domain_id > DOMAINS[-1]:
            raise IsolationError(f"domain_id {domain_id} is above {DOMAINS[-1]}")
        env["ROS_DOMAIN_ID"] = str(domain_id)
        return Isolation(domain_id, "parameter")
    if env.get("ROS_DOMAIN_ID", "").strip():
        try:
            return Isolation(int(env["ROS_DOMAIN_ID"]), "environment")
        except ValueError:
            raise IsolationError(f"ROS_DOMAIN_ID={env['ROS_DOMAIN_ID']!r} is not a number") \
                from None
    start = (os.getpid() if pid is None else pid) % len(DOMAINS)
    for i in range(len(DOMAINS)):
        domain = DOMAINS[(start + i) % len(DOMAINS)]
        fd = _try_lock(domain, lock_dir)
        if fd is not None:
            _HELD[domain] = fd
            env["ROS_DOMAIN_ID"] = str(domain)
            return Isolation(domain, "own", _lock_path(domain, lock_dir))
    raise IsolationError(f"no free DDS domain in {DOMAINS.start}..{DOMAINS[-1]} (every "
                         f"{LOCK_DIR}/rrr3_dds_domain_*.lock is held)")


def release(domain_id: int) -> None:
    """Give up the lock this process holds on ``domain_id`` (taken by isolate() for a run that
    has ended, every process of it gone), so that another run may take the domain; a domain this
    process does not hold is left alone."""
    fd = _HELD.pop(domain_id, None)
    if fd is not None:
        os.close(fd)


def choose_domain(executable: str, refused: int,
                  refusal: str = "refused to start: ") -> int | None:
    """The domain choice of an executable's ``main`` (``cell``, ``reproduce``, ``python -m
    rrr3_bringup.isolation``), made before any rclpy context exists: ``isolate()``, then
    ``<executable>: DDS domain ...`` (Isolation.describe) on stderr, and None. When isolate()
    refuses (IsolationError): ``<executable>: <refusal><why>`` on stderr, and ``refused``, the
    executable's exit code for a refusal."""
    try:
        iso = isolate()
    except IsolationError as exc:
        print(f"{executable}: {refusal}{exc}", file=sys.stderr)
        return refused
    print(f"{executable}: {iso.describe()}", file=sys.stderr, flush=True)
    return None


def main(argv: list[str] | None = None) -> int:
    """``python -m rrr3_bringup.isolation CMD [ARGS...]``: CMD in a domain of its own (unless
    ROS_DOMAIN_ID is set), the lock kept across ``exec`` for CMD's life."""
    argv = sys.argv[1:] if argv is None else argv
    if not argv:
        print(main.__doc__, file=sys.stderr)
        return 2
    refused = choose_domain("isolation", 1, refusal="")
    if refused is not None:
        return refused
    for fd in _HELD.values():
        os.set_inheritable(fd, True)
    os.execvp(argv[0], argv)
    return 0  # not reached


if __name__ == "__main__":
    sys.exit(main())
