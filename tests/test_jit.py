"""skyflock.jit: the compiled laws' cache follows every source that holds compiled code, and
no cached function calls a parallel loop that another process compiled."""

from __future__ import annotations

import importlib
import os
import pkgutil
import shutil
import subprocess
import sys
import textwrap
from pathlib import Path
from typing import Any

import numpy as np
import pytest

import skyflock
from skyflock import jit
from skyflock.scenarios import load
from skyflock.sim import plugins

pytestmark = pytest.mark.parallel  # no DDS, no wall-clock timing


def _copy_package(tmp: Path) -> Path:
    root = Path(jit.__file__).resolve().parent
    dst = tmp / "skyflock"
    shutil.copytree(root, dst, ignore=shutil.ignore_patterns("__pycache__"))
    return dst


def test_digest_changes_with_a_law_and_not_with_other_code(tmp_path: Path) -> None:
    """Editing a file with compiled functions (a law) changes the cache folder; editing one
    without (the command line) does not."""
    pkg = _copy_package(tmp_path)
    before = jit.source_digest(pkg)
    assert before == jit.source_digest(Path(jit.__file__).resolve().parent)
    cli = pkg / "cli" / "main.py"
    cli.write_text(cli.read_text() + "\n# a comment\n")
    assert jit.source_digest(pkg) == before
    law = pkg / "control" / "l1.py"
    law.write_text(law.read_text().replace("Gamma dt Proj", "Gamma  dt Proj", 1))
    assert jit.source_digest(pkg) != before


def test_cache_dir_is_under_numba_cache_dir(monkeypatch, tmp_path: Path) -> None:
    """NUMBA_CACHE_DIR, when set, is the base of the digest folder."""
    monkeypatch.setenv("NUMBA_CACHE_DIR", str(tmp_path))
    got = jit.cache_dir()
    assert got.parent == tmp_path and got.name == f"numba-{jit.source_digest()}"


# A cached caller (top) of a parallel loop, through a function on the way (way), with a law
# below the loop (leaf); SIGNATURE picks top's second argument's type, COPY calls copies
# made by jit.recompiled, WAY_CACHED breaks the rule of skyflock.jit on purpose.
_LOOPS = textwrap.dedent("""
    import os, sys
    import numpy as np
    from skyflock.jit import CACHE_DIR, njit, prange, recompiled

    @njit(cache=True)
    def leaf(v):
        return v * 2.0 + 1.0

    @njit(cache=False, parallel=True)
    def loop(x):
        for i in prange(x.size):
            x[i] = leaf(x[i])

    @njit(cache=os.environ["WAY_CACHED"] == "1")
    def way(x):
        loop(x)
        return x.sum()

    @njit(cache=True)
    def top(x, extra):
        return way(x) + extra

    if sys.argv[2] == "copy":
        copies = CACHE_DIR / "copies"
        loop = recompiled(loop, {"leaf": recompiled(leaf, {}, copies)}, copies)
        way = recompiled(way, {"loop": loop}, copies)
        top = recompiled(top, {"way": way}, copies)
    print(top(np.ones(1000), 1 if sys.argv[1] == "int" else 1.0))
""")


def _sequence(tmp: Path, way_cached: bool, kind: str) -> list[int]:
    """Exit codes of four processes sharing a fresh cache: top's first signature, then its
    second one three times (compiled with the way loaded, then loaded whole twice)."""
    (tmp / "loops.py").write_text(_LOOPS)
    env = dict(os.environ, NUMBA_CACHE_DIR=str(tmp / "cache"), WAY_CACHED=str(int(way_cached)),
               PYTHONPATH=os.pathsep.join([str(tmp), str(Path(skyflock.__file__).parents[1])]))
    codes = []
    for signature in ("int", "float", "float", "float"):
        p = subprocess.run([sys.executable, str(tmp / "loops.py"), signature, kind], env=env,
                           capture_output=True, text=True, timeout=300)
        codes.append(p.returncode)
        assert p.returncode != 0 or p.stdout.strip() == "3001.0", p.stdout
    return codes


@pytest.mark.parametrize("kind", ["original", "copy"])
def test_a_new_signature_of_a_parallel_loops_caller_loads_in_later_processes(
        tmp_path: Path, kind: str) -> None:
    """With the way to a parallel loop not cached (and a copy of an uncached function not
    cached either), a second signature of the cached caller, compiled after the first,
    loads in every later process."""
    assert _sequence(tmp_path, False, kind) == [0, 0, 0, 0]


def test_the_rule_is_needed_numba_crashes_without_it(tmp_path: Path) -> None:
    """The control: with the way cached, the process that loads the second signature
    crashes (Numba issues 4807 and 8578). If this fails, Numba has fixed it, and the rule
    in skyflock.jit may go."""
    codes = _sequence(tmp_path, True, "original")
    assert codes[:2] == [0, 0] and codes[2] != 0, codes


def _callees(f: Any) -> list[Any]:
    """The compiled functions ``f``'s code names (globals, and attributes of modules)."""
    g, out = f.py_func.__globals__, []
    for name in f.py_func.__code__.co_names:
        v = g.get(name)
        if hasattr(v, "__path__") or type(v).__name__ == "module":
            out += [getattr(v, n) for n in f.py_func.__code__.co_names if hasattr(v, n)]
        else:
            out.append(v)
    return [c for c in out if hasattr(c, "py_func") and hasattr(c, "targetoptions")]


def _reaches_parallel(f: Any, seen: dict[Any, bool]) -> bool:
    if f not in seen:
        seen[f] = False  # a cycle does not reach by itself
        seen[f] = bool(f.targetoptions.get("parallel")) or any(
            _reaches_parallel(c, seen) for c in _callees(f))
    return seen[f]


def _cached(f: Any) -> bool:
    return type(f._cache).__name__ != "NullCache"


def _broken(tops: list[Any]) -> list[str]:
    """Functions below ``tops`` that break the rule: cached and a parallel loop or called
    by a compiled function on the way to one."""
    seen: dict[Any, bool] = {}
    stack, done, bad = list(tops), set(), []
    while stack:
        f = stack.pop()
        if f in done:
            continue
        done.add(f)
        for c in _callees(f):
            if _reaches_parallel(c, seen) and _cached(c):
                bad.append(f"{f.py_func.__qualname__} -> {c.py_func.__qualname__}")
            stack.append(c)
    return bad + [f.py_func.__qualname__ for f in tops
                  if f.targetoptions.get("parallel") and _cached(f)]


@pytest.mark.skipif(not jit.HAVE_NUMBA, reason="the rule is about Numba's cache")
def test_no_cached_function_calls_the_way_to_a_parallel_loop() -> None:
    """Every compiled function of skyflock, and the copies with user laws (on threads), keep
    the rule of skyflock.jit; and the simulator does have a parallel loop to keep it for."""
    tops = []
    for m in pkgutil.walk_packages(skyflock.__path__, "skyflock."):
        if "njit" in Path(importlib.util.find_spec(m.name).origin or "").read_text():
            mod = importlib.import_module(m.name)
            tops += [v for v in vars(mod).values() if hasattr(v, "targetoptions")]
    laws = ["control.rate_controller='examples.rates:NdiRate'",
            "formation.law='examples.laws:Column'", "formation_params.gap=3",
            "control.position_controller='examples.positions:SpeedLimited'"]
    copies = plugins.loops_for(load("paper-fig3", laws), threads=True)
    tops += [copies.run_ticks, copies.inner_steps]
    seen: dict[Any, bool] = {}
    assert _reaches_parallel(plugins.BUILTIN.run_ticks, seen)
    assert _reaches_parallel(copies.run_ticks, seen)
    assert _broken(tops) == []


def test_an_entry_point_runs_the_same_code_as_the_dispatch() -> None:
    """jit.entry: the compiled overload for the arguments' types, called directly, gives the
    dispatcher's results bit for bit (the agents' physics steps, called both ways from the
    same state); a plain function comes back as it is."""
    from skyflock.sim.inner_loop import InnerLoop
    from skyflock.sim.setup import build_trajectory, initial_state

    s = load("paper-fig6", ["followers=2"])
    state = initial_state(s, build_trajectory(s.leader, s.trajectory_params))
    fast, slow = InnerLoop(s, state), InnerLoop(s, state)
    a_des = np.array([[0.3, -0.2, 0.1]] * 3)
    fast.set_acceleration(state, a_des)  # through the entry point, bound at this call
    slow.set_acceleration(state, a_des)
    a, _ = fast.run(state, 10)
    b = slow.buffers
    b.state[:] = state
    slow._steps(slow.params, b, slow.rate_user, 10, True)  # Numba's dispatch
    assert fast._run is not None and fast._run is not slow._steps
    assert np.array_equal(a, b.state) and not np.array_equal(a, state)

    def plain(x: float) -> float:
        return x

    assert jit.entry(plain, 1.0) is plain
