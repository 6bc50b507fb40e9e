"""Numba's ``njit`` for every law of skyflock, or a pass-through when Numba is missing.

Every law is one function decorated with :func:`njit`: compiled when Numba is installed (the
fast path the simulator runs), the same plain Python function otherwise; ``f.py_func`` is
the uncompiled function for debugging.

The compiled code is cached on disk, in a folder named after a digest of skyflock's own
sources that hold compiled functions (``<NUMBA_CACHE_DIR or ~/.cache/skyflock>/numba-<digest>``).
Numba checks a cached function against its own file only: a loop compiled with the laws of
other files inlined would otherwise keep running an edited law's old code. With the digest,
a change to any of those sources starts a fresh cache; older folders unused for a day are
removed.

A ``parallel=True`` function, and every function on the way to it from the cached function
that calls it, is compiled with ``cache=False``: only the caller at the top of that way and
the laws below the parallel loop are cached. A cached function compiled in a process that
loaded the parallel function (or a caller of it) from the cache instead of compiling it
crashes every later process that loads it, with a segmentation fault (Numba issues 4807 and
8578). That happens as soon as a second signature of the top caller is compiled (a scenario
of other types) after the first was cached. With the way uncached, a new signature compiles
the way afresh in its own process, and a cached one loads whole.
"""

from __future__ import annotations

import contextlib
import hashlib
import os
import shutil
import time
import types
from collections.abc import Callable, Iterator
from pathlib import Path
from typing import Any

try:
    import fcntl
except ImportError:  # pragma: no cover - not on Windows: processes then compile side by side
    fcntl = None  # type: ignore[assignment]

try:
    import numba
    from numba.typed import List as _List

    HAVE_NUMBA = True
    prange: Any = numba.prange  # a loop a function compiled with parallel=True spreads
except ImportError:  # pragma: no cover - every law still runs, uncompiled
    HAVE_NUMBA = False
    _List = list
    prange = range

KEEP_CACHES = 3  # digest folders kept (other checkouts or versions may share the base)
PACKAGE_ROOT = Path(__file__).resolve().parent
_UNCACHED: set[Any] = set()  # the plain functions njit compiled with cache=False


def source_digest(root: Path = PACKAGE_ROOT) -> str:
    """A digest of the package's sources that hold compiled functions (those naming njit:
    a compiled function can only inline another compiled one)."""
    h = hashlib.sha256()
    for f in sorted(root.rglob("*.py")):
        text = f.read_bytes()
        if b"njit" in text:
            h.update(f.relative_to(root).as_posix().encode())
            h.update(text)
    return h.hexdigest()[:16]


def cache_dir() -> Path:
    """Where this version of skyflock's compiled laws are cached."""
    env = os.environ.get("NUMBA_CACHE_DIR")
    xdg = os.environ.get("XDG_CACHE_HOME") or os.path.join(os.path.expanduser("~"), ".cache")
    base = Path(env) if env else Path(xdg) / "skyflock"
    return base / f"numba-{source_digest()}"


def _prune(current: Path) -> None:
    """Remove the digest folders beside ``current`` beyond the newest KEEP_CACHES that have
    not changed for a day (another checkout may be running from a recent one)."""
    try:
        olds = sorted((p for p in current.parent.glob("numba-*") if p != current),
                      key=lambda p: p.stat().st_mtime, reverse=True)
        stale = [p for p in olds[KEEP_CACHES - 1:] if time.time() - p.stat().st_mtime > 86400]
    except OSError:
        return
    for p in stale:
        shutil.rmtree(p, ignore_errors=True)


CACHE_DIR = cache_dir()
if HAVE_NUMBA:
    _prune(CACHE_DIR)


@contextlib.contextmanager
def compiling_once(what: str = "agents") -> Iterator[None]:
    """Processes started together compile the cache of ``what`` one at a time: the first
    compiles, the others wait and load what it wrote, instead of each compiling the same
    functions at once (three agents on two cores: each three times slower). Once one
    process has been through (a ``warm-<what>`` file in the cache folder), the others load
    side by side without waiting. Each ``what`` has a lock of its own: a run's loop and the
    agents' kernels compile side by side (on two cores both in 2 min, against 3.2 min one
    after the other: ``skyflock compile``)."""
    done = CACHE_DIR / f"warm-{what}"
    if fcntl is None or not HAVE_NUMBA or done.exists():
        yield
        return
    try:
        CACHE_DIR.mkdir(parents=True, exist_ok=True)
        lock = open(CACHE_DIR / f"compile-{what}.lock", "a")  # noqa: SIM115 (closed below)
    except OSError:  # a read-only cache: Numba compiles in memory, each process for itself
        yield
        return
    with lock:
        fcntl.flock(lock, fcntl.LOCK_EX)
        try:
            yield
            done.touch()
        finally:
            fcntl.flock(lock, fcntl.LOCK_UN)


def njit(*args: Any, **kwargs: Any) -> Any:
    """``numba.njit`` with skyflock's cache folder and NumPy's floating-point error model: a
    division by zero gives inf or NaN, as in NumPy (a run then ends "diverged"), instead of
    a test before every division and a ZeroDivisionError out of compiled code."""
    if not HAVE_NUMBA:
        def wrap(f: Callable[..., Any]) -> Callable[..., Any]:
            f.py_func = f  # type: ignore[attr-defined]  # as a Numba dispatcher has
            return f

        return wrap(args[0]) if args and callable(args[0]) else wrap
    kwargs.setdefault("error_model", "numpy")
    decorator = numba.njit(**kwargs)

    def compile_here(f: Callable[..., Any]) -> Any:
        if not kwargs.get("cache", False):
            _UNCACHED.add(f)  # its copies are not cached either (recompiled)
        # the cache folder is chosen when the decorator enables caching: set it just then,
        # so that other libraries' Numba functions keep theirs
        config: Any = numba.config  # its settings are set at run time, from the environment
        saved = config.CACHE_DIR
        config.CACHE_DIR = str(CACHE_DIR)
        try:
            return decorator(f)
        finally:
            config.CACHE_DIR = saved

    return compile_here(args[0]) if args and callable(args[0]) else compile_here


_THREAD_CAP = [0]  # at most this many threads in this process (0: no cap)


def cap_threads(n: int) -> None:
    """Never run the ``prange`` loops of this process on more than ``n`` threads (0: no cap):
    each of K workers sharing the cores takes its share."""
    _THREAD_CAP[0] = max(0, n)


def thread_cap() -> int:
    """The cap :func:`cap_threads` set (0: none)."""
    return _THREAD_CAP[0]


def fork_ready() -> bool:
    """Ready this process to fork workers that run compiled code; False if it cannot be.
    Once Numba has started its threads (loading a loop that has a parallel part is enough),
    forking is safe only on a fork-safe threading layer: a child of a process using GNU
    OpenMP (Numba's ``omp`` layer, its first choice where libgomp is installed) ends at once.
    If the threads have not started, they will start on a fork-safe layer (TBB, else Numba's
    workqueue), unless ``NUMBA_THREADING_LAYER`` asks for another."""
    if not HAVE_NUMBA:
        return True
    config: Any = numba.config
    try:
        return bool(numba.threading_layer() != "omp")
    except ValueError:  # not started yet
        if config.THREADING_LAYER == "default":
            config.THREADING_LAYER = "forksafe"
        return config.THREADING_LAYER in ("forksafe", "safe", "tbb", "workqueue")


def set_threads(n: int) -> int:
    """Run the ``prange`` loops on ``n`` threads (0: every core Numba sees, at most its
    ``NUMBA_NUM_THREADS`` and the process's cap); returns how many."""
    if not HAVE_NUMBA:
        return 1
    config: Any = numba.config  # its settings are set at run time, from the environment
    most = int(config.NUMBA_NUM_THREADS)
    if _THREAD_CAP[0] > 0:
        most = min(most, _THREAD_CAP[0])
    n = most if n <= 0 else min(n, most)
    numba.set_num_threads(n)
    return n


def entry(f: Any, *args: Any) -> Callable[..., Any]:
    """The compiled ``f`` for the types of ``args`` (compiled or loaded now), to call without
    Numba's dispatch: the dispatcher types every argument at every call, 15-25 us for a
    record of arrays, more than one vehicle's ten physics steps. Only for a call site whose
    arguments keep exactly those types (the same records and arrays of the same dtype and
    layout, Python ints and bools): the entry point does not check them. ``f`` itself
    without Numba."""
    if not HAVE_NUMBA or not hasattr(f, "compile"):
        return f
    from numba.core.typing.typeof import Purpose, typeof

    return f.compile(tuple(typeof(a, Purpose.argument) for a in args))


def typed_list(items: list[Any]) -> Any:
    """A ``numba.typed.List`` of ``items`` (a plain list without Numba)."""
    if not HAVE_NUMBA:
        return list(items)
    from numba.typed import List

    return List(items)


def recompiled(f: Any, replace: dict[str, Any], cache: Path | None) -> Any:
    """A second compiled copy of the njit function ``f`` whose globals ``replace`` rebinds
    (a law the copy calls instead of the one ``f`` calls), cached in its own folder (None:
    not cached, for a copy that calls Python; nor when ``f`` is not, a parallel loop or a
    function on the way to one); parallel (``prange`` on threads) if ``f`` is."""
    py = f.py_func
    if py in _UNCACHED:
        cache = None
    g = dict(py.__globals__)
    g.update(replace)
    copy = types.FunctionType(py.__code__, g, py.__name__, py.__defaults__, py.__closure__)
    copy.__qualname__ = py.__qualname__
    if not HAVE_NUMBA:
        copy.py_func = copy  # type: ignore[attr-defined]  # as a Numba dispatcher has
        return copy
    parallel = bool(getattr(f, "targetoptions", {}).get("parallel", False))
    if cache is None:
        return numba.njit(cache=False, error_model="numpy", parallel=parallel)(copy)
    config: Any = numba.config  # its settings are set at run time, from the environment
    saved = config.CACHE_DIR
    config.CACHE_DIR = str(cache)
    try:
        return numba.njit(cache=True, error_model="numpy", parallel=parallel)(copy)
    finally:
        config.CACHE_DIR = saved


def python_bridge(f: Callable[..., Any], sample: Any) -> Any:
    """A compiled function that calls the plain-Python ``f`` (through Numba's object mode)
    and returns what it returns, typed as ``sample`` (one of its results). Not cached: it
    holds a Python object."""
    out_type = numba.typeof(sample)

    def call(*args: Any) -> Any:
        with numba.objmode(out=out_type):
            out = f(*args)
        return out

    return numba.njit(cache=False, error_model="numpy")(call)


@njit(cache=True)
def boxed(x):
    """``x`` as the one item of a typed list: a record a ``prange`` loop can read (Numba
    0.68 passes records nested in records to a parallel loop's threads only so)."""
    out = _List()
    out.append(x)
    return out


__all__ = ["CACHE_DIR", "HAVE_NUMBA", "boxed", "njit", "prange", "recompiled", "set_threads",
           "source_digest", "typed_list"]
