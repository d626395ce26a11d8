"""Fill numba's on-disk cache of every compiled kernel before processes need it.

    python tools/numba_warmup.py

A build deletes the cache (tools/build.sh), so the first process that calls a kernel compiles it
(~45 s of one core for all of them) and every process that calls it meanwhile compiles it again:
tools/run_tests.sh runs this once, beside the lint gate, before the suites' processes start.
One very short run of every built-in controller mode through the compiled closed loop
(rrr3_study.fast_loop: the plant, controller, sensor and monitor kernels in one driver, each
kernel cached on its own as well) and of every registered mode, plug-ins included (they call the
model's kernels themselves: rrr3_examples' example_ctc), through the reference loop (the classes,
calling the same kernels one by one). Prints the time it took; exit 0, or 1 with the error of a
run that failed.
"""
from __future__ import annotations

import resource
import sys
import time


def main() -> int:
    """Run every built-in mode briefly on both engines and every plug-in on the reference; 0
    when all ran, 1 (with the error) otherwise."""
    t0 = time.monotonic()
    from rrr3_control.controllers import CONTROLLERS
    from rrr3_control.registry import mode_names
    from rrr3_study.closed_loop import run_closed_loop
    from rrr3_study.scenario import make_scenario

    for engine, modes in (("fast", sorted(CONTROLLERS)), ("reference", mode_names())):
        for mode in modes:
            try:
                run_closed_loop(make_scenario(mode=mode, duration=0.005), engine=engine)
            except Exception as exc:  # noqa: BLE001 - reported, the tests will say more
                print(f"numba_warmup: {mode} ({engine}) failed: {exc}", file=sys.stderr)
                return 1
    used = resource.getrusage(resource.RUSAGE_SELF)
    print(f"numba_warmup: kernels cached in {time.monotonic() - t0:.1f} s "
          f"({used.ru_utime + used.ru_stime:.1f} s of CPU)")
    return 0


if __name__ == "__main__":
    sys.exit(main())
