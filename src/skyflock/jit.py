"""Numba's ``njit``, or a pass-through when Numba is missing.

Every law of skyflock is one function decorated with :func:`njit`: compiled when Numba is
installed (the fast path the simulator runs), the same plain Python function otherwise.
``f.py_func`` is the uncompiled function for debugging.
"""

from __future__ import annotations

from collections.abc import Callable
from typing import Any

try:
    import numba

    HAVE_NUMBA = True
except ImportError:  # pragma: no cover - every law still runs, uncompiled
    HAVE_NUMBA = False


def njit(*args: Any, **kwargs: Any) -> Any:
    """``numba.njit`` with NumPy's floating-point error model: a division by zero gives inf
    or NaN, as in NumPy (a run then ends "diverged"), instead of a test before every
    division and a ZeroDivisionError out of compiled code."""
    if HAVE_NUMBA:
        kwargs.setdefault("error_model", "numpy")
        return numba.njit(*args, **kwargs)

    def wrap(f: Callable[..., Any]) -> Callable[..., Any]:
        f.py_func = f  # type: ignore[attr-defined]  # as a Numba dispatcher has
        return f

    return wrap(args[0]) if args and callable(args[0]) else wrap

__all__ = ["HAVE_NUMBA", "njit"]
