"""Optional just-in-time compilation of the scalar kernels with numba.

``njit`` compiles with ``numba.njit(cache=True)`` when numba imports and the environment variable
``RRR3_NO_JIT`` is not ``1``; otherwise it returns the plain Python function unchanged, so that the
very same source runs either way (a test compares the two paths).
"""

from __future__ import annotations

import os
from collections.abc import Callable
from typing import Any

__all__ = ["njit", "jitable", "interpreted", "JIT_ENABLED"]

_njit: Any = None
_register_jitable: Any = None
if os.environ.get("RRR3_NO_JIT", "0") != "1":
    try:  # numba is optional
        from numba import njit as _numba_njit
        from numba.extending import register_jitable as _numba_register_jitable
        _njit = _numba_njit
        _register_jitable = _numba_register_jitable
    except ImportError:  # pragma: no cover - depends on the installation
        _njit = None

#: True when the kernels are compiled by numba
JIT_ENABLED = _njit is not None


def njit(fn: Callable[..., Any]) -> Callable[..., Any]:
    """Compile ``fn`` with numba (nopython, cached on disk) if available, else return it as is."""
    if _njit is None:
        return fn
    return _njit(cache=True, fastmath=False)(fn)


def jitable(fn: Callable[..., Any]) -> Callable[..., Any]:
    """A small scalar helper of the kernels: compiled into the compiled kernels that call it
    (``numba.extending.register_jitable``), and the plain Python function itself everywhere
    else, so that an interpreted kernel calls it without a compiled call's dispatch cost."""
    if _register_jitable is None:
        return fn
    return _register_jitable(fn)


def interpreted(fn: Callable[..., Any]) -> Callable[..., Any]:
    """The plain Python function of a kernel made by ``njit`` (``py_func``), else ``fn`` itself.

    The reference classes run a kernel's source interpreted (numpy semantics, numbers unchanged
    from before the kernel existed); the compiled closed loop (rrr3_study.fast_loop) runs the
    same source compiled. Calls from an interpreted kernel to other kernels stay compiled.
    """
    return getattr(fn, "py_func", fn)
