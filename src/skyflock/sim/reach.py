"""Can the vehicle fly the leader's path? Checked from the path and the vehicle before a run.

The path's reference p(t), v(t), a(t) is sampled over the run (at the control rate, at most
``MAX_SAMPLES`` points). Flying it needs the specific force f = a + (k_t / m) v + g e_z (eq. 1-3:
translational drag k_t, gravity g). The vehicle can give f only if

* its thrust suffices: |f| <= 4 motor_force_max / m,
* its tilt suffices: |f_xy| <= f_z tan(control.max_tilt_deg) (the attitude command is clipped
  there, ``control.cascade.thrust_attitude``),
* it need not push down: f_z >= 4 motor_force_min / m.

A path that breaks one of these at any sample is refused, naming the key, the time and the
figures; one that stays above the ground plane with the whole formation is required too.
"""

from __future__ import annotations

import functools
import math
import warnings
from typing import Any

import numpy as np

from ..plugins import is_spec
from ..scenarios.model import LeaderParams, Scenario
from .setup import SetupError, build_trajectory

MAX_SAMPLES = 20_000
PATH_KEY = {"hover": "leader.start", "line": "leader.velocity", "circle": "leader.period",
            "semicircle": "leader.travel_time", "waypoints": "leader.waypoints",
            "goal": "leader.start"}


Samples = tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]


def path_samples(s: Scenario) -> Samples:
    """(t, p, v, a) of the leader's reference over the run, (n,) and (n, 3) read-only
    arrays. The same path over the same time is sampled once per process (a sweep checks
    every run before the first starts, most of them on one path)."""
    args = (s.leader, s.trajectory_params, s.duration, s.control.outer_rate)
    try:
        hash(args)
    except TypeError:  # a user path's table holding a list: sampled each time
        return _samples(*args)
    return _cached_samples(*args)


def _samples(leader: LeaderParams, params: tuple[tuple[str, Any], ...], duration: float,
             rate: float) -> Samples:
    traj = build_trajectory(leader, params)
    n = int(min(MAX_SAMPLES, math.floor(duration * rate) + 1))
    t = np.linspace(0.0, duration, max(n, 2))
    p, v, a = (np.empty((len(t), 3)) for _ in range(3))
    for i, ti in enumerate(t):
        p[i], v[i], a[i] = traj.sample(float(ti))
    for x in (t, p, v, a):
        x.setflags(write=False)
    return t, p, v, a


_cached_samples = functools.lru_cache(maxsize=8)(_samples)


class BeyondReach(UserWarning):
    """The path is beyond the vehicle's reach, but a user position controller flies it (and
    may shape it: a speed limit, a time scaling): said, not refused."""


def check_reach(s: Scenario) -> None:
    """Raise :class:`SetupError` (one line) if the vehicle cannot fly the leader's path (with
    a user position controller: warn, :class:`BeyondReach`)."""
    t, p, v, a = path_samples(s)
    key = "leader.trajectory" if is_spec(s.leader.trajectory) else PATH_KEY[s.leader.trajectory]
    _check_ground(s, key, t, p)
    try:
        _check_force(s, key, t, v, a)
    except SetupError as exc:
        if not is_spec(s.control.position_controller):
            raise
        warnings.warn(f"{exc} (control.position_controller {s.control.position_controller!r} "
                      f"flies it)", BeyondReach, stacklevel=2)


def _check_force(s: Scenario, key: str, t: np.ndarray, v: np.ndarray, a: np.ndarray) -> None:
    """The thrust and tilt limits of the module's docstring."""
    q = s.vehicle
    f = a + (q.drag_translational / q.mass) * v
    f[:, 2] += q.gravity
    top, bottom = 4.0 * q.motor_force_max / q.mass, 4.0 * q.motor_force_min / q.mass
    horiz = np.hypot(f[:, 0], f[:, 1])
    tilt = math.tan(math.radians(s.control.max_tilt_deg))
    total = np.linalg.norm(f, axis=1)
    figures = f"{q.mass:g} kg, 4 x {q.motor_force_max:g} N, tilt <= {s.control.max_tilt_deg:g} deg"
    if np.any(bad := total > top):
        i = int(np.argmax(bad))
        raise SetupError(f"{key}: the leader's path needs a thrust of {total[i]:.4g} N/kg at "
                         f"t={t[i]:.3f} s (speed {np.linalg.norm(v[i]):.4g} m/s), the vehicle "
                         f"gives at most {top:.4g} N/kg ({figures})")
    if np.any(bad := horiz > np.maximum(f[:, 2], 0.0) * tilt + 1e-9):
        i = int(np.argmax(bad))
        raise SetupError(f"{key}: the leader's path needs a horizontal thrust of "
                         f"{horiz[i]:.4g} N/kg at t={t[i]:.3f} s (speed "
                         f"{np.linalg.norm(v[i]):.4g} m/s), the tilt limit gives at most "
                         f"{max(f[i, 2], 0.0) * tilt:.4g} N/kg there ({figures})")
    if np.any(bad := f[:, 2] < bottom - 1e-9):
        i = int(np.argmax(bad))
        raise SetupError(f"{key}: the leader's path falls faster than the vehicle can at "
                         f"t={t[i]:.3f} s (vertical acceleration {a[i, 2]:.4g} m/s^2, at least "
                         f"{bottom - q.gravity:.4g} with the motors at their minimum)")


def _check_ground(s: Scenario, key: str, t: np.ndarray, p: np.ndarray) -> None:
    """The leader and every follower's altitude stay above the ground plane."""
    if not s.ground.enabled:
        return
    f = s.formation
    below = f.radius if f.plane == "3d" else max(0.0, -f.altitude_offset)
    low = p[:, 2] - below
    i = int(np.argmin(low))
    if low[i] <= s.ground.height:
        who = "the leader" if below == 0.0 else f"the formation ({below:g} m below the leader)"
        raise SetupError(f"{key}: {who} would be at z = {low[i]:.4g} m at t={t[i]:.3f} s, not "
                         f"above the ground plane ground.height = {s.ground.height:g} m")
