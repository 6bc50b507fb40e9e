"""The separation filter's cost (``formation.safety = "cbf"``) against the same run without it.

Each row flies one scenario twice in the same benchmark run, ``formation.safety = "none"``
and ``"cbf"``, and reports the wall time per outer tick (100 Hz; ten physics steps of every
vehicle between ticks) with the filter beside the one without: the ratio is what the filter
adds to a whole tick, the difference over the followers what it costs one follower.
"""

from __future__ import annotations

from skyflock.scenarios import load
from skyflock.sim.engine import simulate

from .common import Row, best_of

CASES = (
    # (name, overrides): paper-fig7's semicircle, where the filter is active while the leader
    # moves, and 100 followers converging onto a sphere in 3D
    ("paper-fig7 (3 followers, ideal transport)", ["compare=[]", "transport=ideal"]),
    ("100 followers in 3D (ideal transport)",
     ["followers=100", "formation.plane=3d", "formation.radius=6", "initial.radius=50",
      "initial.jitter=0.3", "output.record_rate=10", "leader.start=[0.0, 0.0, 10.0]"]),
)


def _per_tick(scenario: str, over: list[str], repeats: int) -> tuple[float, int, int]:
    """(best wall time per outer tick [s], ticks, followers) of one run."""
    s = load(scenario, over)
    wall, res = best_of(lambda: simulate(s), repeats)
    assert res.exit_status == "completed", res.exit_status  # type: ignore[attr-defined]
    ticks = round(s.duration * s.control.outer_rate) + 1
    return wall / ticks, ticks, s.followers


def safety_rows(quick: bool) -> tuple[list[Row], dict]:
    """One row per case: wall time per tick with the filter, beside the run without it."""
    rows, raw = [], {}
    for (name, over), scenario in zip(CASES, ("paper-fig7", "paper-fig3"), strict=True):
        dur = ["duration=2"] if quick else (["duration=50"] if scenario == "paper-fig7"
                                            else ["duration=20"])
        repeats = 1 if quick else 2
        simulate(load(scenario, [*over, "duration=0.1", "formation.safety=cbf"]))  # compile
        none, ticks, f = _per_tick(scenario, [*over, *dur], repeats)
        cbf, _, _ = _per_tick(scenario, [*over, *dur, "formation.safety=cbf"], repeats)
        raw[name] = {"ticks": ticks, "followers": f, "none_s_per_tick": none,
                     "cbf_s_per_tick": cbf,
                     "filter_s_per_follower_tick": (cbf - none) / f}
        rows.append(Row(f"{name}: wall time per outer tick with formation.safety = 'cbf' "
                        f"(filter: {1e6 * (cbf - none) / f:.2g} us per follower and tick)",
                        1e6 * cbf, "us/tick", "formation.safety = 'none', same run", 1e6 * none))
    return rows, raw
