"""Per-run metrics: the numbers written to ``metrics.json``.

Definitions (F followers, r = formation.radius, L = formation.spacing):
* formation_radius_error_final: max over followers of |d_ci - r| at the last sample [m]
* formation_radius_error_rms: RMS of d_ci - r over all followers and samples [m]
* min_follower_separation: smallest follower-follower distance at any outer-loop tick [m]
* leader_tracking_error_rms: RMS of |p_leader - p_ref| over the samples [m]
* leader_tracking_error_max: the largest |p_leader - p_ref| of the samples [m]
* attitude_tracking_error_rms: RMS over vehicles and samples of |eta2_des - eta2| [rad]
* settling_time: first time after which every |d_ci - r| stays <= 5 % of r [s] (null: never)
* lyapunov_V_initial / _final: max over vehicles of V (eq. 14) at the first / last sample,
  with the true sigma(t) the simulator knows (theta = 0); L1 runs only
* l1_prediction_error_max: largest |xhat - x|_inf at any physics step [rad/s]
* l1_prediction_error_bound: see control.analysis (bound_name says which)
* l1_norm_condition: |G|_L1 L of eq. (24), must be < 1, with C(s) at the true input gain
  (eq. 20); l1_norm_condition_model_gain: the same with the model's gain
* verdict: each criterion of a formation that did what it promises, with its value, its
  threshold and whether it passed (:func:`verdict`); criteria that do not apply to the run
  (separation with one follower, links with the ideal transport and no fault) are left out
* converged: every criterion of the verdict passed
* with energy.enabled (``dynamics.energy``, ``dynamics.battery``): energy_j, each vehicle's
  electrical energy drawn over the run [J] (a list, index = vehicle id, 0 the leader; null
  for a vehicle without a record); energy_total_j, the formation's sum [J];
  battery_soc_min, the lowest state of charge of any vehicle at any sample [-] (below 0:
  a pack that would have been empty); battery_soc_final (a list) [-]; battery_voltage_min,
  the lowest terminal voltage [V]; power_max_w, the largest electrical power of a vehicle
  at a sample [W]
"""

from __future__ import annotations

import math
from typing import Any, NamedTuple

import numpy as np

from ..control.modes import Mode
from ..dynamics import POS
from ..sim.result import Result

SETTLE_FRACTION = 0.05
SEPARATION_FRACTION = 0.9
SETTLED_FOR = 0.2  # settled over at least the last 20 % of the run
TRACKING_FRACTION = 0.05  # leader RMS tracking error within 5 % of r, as the formation
FAILSAFE_FRACTION = 0.01  # at most 1 % of the follower-time in failsafe
BEHIND_FRACTION = 0.01  # at most 1 % of an agent launch's ticks begun failsafe.timeout late


def settling_time(times: np.ndarray, radius_error: np.ndarray, radius: float) -> float | None:
    """First t after which every follower's |error| stays within 5 % of r."""
    if radius_error.size == 0 or len(times) == 0:
        return None
    ok = np.all(np.abs(radius_error) <= SETTLE_FRACTION * radius, axis=1)
    if not ok[-1]:
        return None
    bad = np.flatnonzero(~ok)
    return float(times[0] if len(bad) == 0 else times[min(bad[-1] + 1, len(times) - 1)])


def _finite(x: float) -> float | None:
    return float(x) if math.isfinite(x) else None


def summarize(res: Result) -> dict[str, Any]:
    """All metrics of one run as a JSON-ready dict (comparisons included)."""
    s = res.scenario
    r = s.formation.radius
    err = res.radius_error
    if len(res.times):
        final = float(np.max(np.abs(err[-1]))) if err.shape[1] else 0.0
        rms = float(np.sqrt(np.mean(err**2))) if err.size else 0.0
        track = res.states[:, 0, POS] - res.reference
        track_rms = float(np.sqrt(np.mean(np.sum(track**2, axis=1))))
        track_max = float(np.sqrt(np.max(np.sum(track**2, axis=1))))
        att_rms = float(np.sqrt(np.mean(res.attitude_error**2)))
    else:
        final = rms = track_rms = track_max = att_rms = math.nan
    sep_sampled = float(np.min(res.separation)) if len(res.separation) else math.inf
    sep = min(res.min_separation_run, sep_sampled)
    settle = settling_time(res.times, err, r)
    simulated = float(res.times[-1]) if len(res.times) else 0.0
    lowest = float(np.min(res.states[:, :, 2])) if len(res.times) else math.nan
    checks = verdict(res, Measured(final, sep, settle, track_rms, lowest))
    out: dict[str, Any] = {
        "converged": all(c["pass"] for c in checks.values()),
        "exit_status": res.exit_status,
        "verdict": checks,
        "formation_radius_error_final": final,
        "formation_radius_error_rms": rms,
        "min_follower_separation": _finite(sep),
        "leader_tracking_error_rms": track_rms,
        "leader_tracking_error_max": track_max,
        "settling_time": settle,
        "attitude_tracking_error_rms": att_rms,
        "rate_controller": s.control.rate_controller,
        "simulated_time": simulated,
        "wall_time": res.wall_time,
        "real_time_factor": simulated / res.wall_time
        if len(res.times) and res.wall_time > 0 else None,
    }
    if res.analysis is not None:
        out.update(_l1_metrics(res, res.analysis))
    if res.comm:
        out["comms"] = res.comm
    if res.safety:
        out["safety"] = res.safety
    if res.estimation:
        out["estimation"] = res.estimation
    if res.comparisons:
        out["comparison"] = _comparisons(res, track_rms)
    if s.energy.enabled:
        out.update(energy_metrics(res.battery))
    out["scenario"] = s.to_dict()
    return out


def energy_metrics(battery: np.ndarray) -> dict[str, Any]:
    """The energy figures of the battery samples (R, N, 5) (``Result.battery``; NaN rows: a
    vehicle without a record there)."""
    soc, energy, power, volt = (battery[:, :, i] for i in range(4))
    has = np.isfinite(soc)

    def last(a: np.ndarray) -> list[float | None]:
        return [float(a[np.flatnonzero(has[:, v])[-1], v]) if has[:, v].any() else None
                for v in range(a.shape[1])]

    def low(a: np.ndarray, f: Any) -> float | None:
        return float(f(a[has])) if has.any() else None

    per = last(energy)
    return {"energy_j": per, "energy_total_j": float(sum(e for e in per if e is not None)),
            "battery_soc_min": low(soc, np.min), "battery_soc_final": last(soc),
            "battery_voltage_min": low(volt, np.min), "power_max_w": low(power, np.max)}


class Measured(NamedTuple):
    """The run's figures the verdict judges."""

    radius_error_final: float  # [m]
    separation: float  # [m] smallest follower-follower distance
    settling_time: float | None  # [s]
    tracking_rms: float  # [m]
    lowest_z: float  # [m] lowest altitude of any vehicle in the records


def _criterion(value: Any, must: str, threshold: Any, ok: bool, rule: str) -> dict[str, Any]:
    """One criterion: ``value`` must be ``must`` (<, <=, >=, ==) ``threshold``."""
    return {"value": value, "must": must, "threshold": threshold, "pass": bool(ok),
            "rule": rule}


def verdict(res: Result, m: Measured) -> dict[str, dict[str, Any]]:
    """Each criterion of the run: ``{"value", "must", "threshold", "pass", "rule"}``."""
    s = res.scenario
    r, spacing = s.formation.radius, s.formation.spacing
    out = {"completed": _criterion(res.exit_status, "==", "completed",
                                   res.exit_status == "completed", "the run reached its end")}
    out["radius_error_final"] = _criterion(
        m.radius_error_final, "<", SETTLE_FRACTION * r, m.radius_error_final < SETTLE_FRACTION * r,
        "every follower's formation error at the end [m] < 5 % of formation.radius")
    if s.followers > 1:
        thr = SEPARATION_FRACTION * spacing
        out["separation"] = _criterion(_finite(m.separation), ">=", thr, m.separation >= thr,
                                       "closest followers at any tick [m] >= 0.9 "
                                       "formation.spacing")
    latest = (1.0 - SETTLED_FOR) * s.duration
    out["settling"] = _criterion(
        m.settling_time, "<=", latest, m.settling_time is not None and m.settling_time <= latest,
        "time after which every formation error stays within 5 % of formation.radius [s] "
        "<= 80 % of the duration")
    thr = TRACKING_FRACTION * r
    out["tracking"] = _criterion(m.tracking_rms, "<=", thr, m.tracking_rms <= thr,
                                 "leader RMS distance to its path [m] <= 5 % of "
                                 "formation.radius")
    links = _link_health(res)
    if links is not None:
        out["links"] = links
    if (realtime := realtime_criterion(res.comm)) is not None:
        out["realtime"] = realtime
    ground = s.ground.height if s.ground.enabled else -math.inf
    crash = res.exit_status.startswith("ground collision")
    out["ground"] = _criterion("below (exit_status)" if crash else _finite(m.lowest_z), ">=",
                               _finite(ground), not (m.lowest_z < ground or crash),
                               "lowest altitude of any vehicle [m] >= ground.height")
    return out


def realtime_criterion(comm: dict[str, Any]) -> dict[str, Any] | None:
    """Whether an agent launch kept up (``comm`` of a launch: ``behind_tick_fraction``); None
    for runs in one process, whose vehicles share one clock."""
    behind = comm.get("behind_tick_fraction")
    if behind is None:
        return None
    return _criterion(behind, "<=", BEHIND_FRACTION, behind <= BEHIND_FRACTION,
                      "share of the agents' ticks begun more than failsafe.timeout after they "
                      "were due <= 1 % (beyond it the processes fell behind each other: the "
                      "run measures the machine's load, not the laws)")


def _link_health(res: Result) -> dict[str, Any] | None:
    """The share of follower-time in failsafe (HOLD or LAND: leader data too old), counted
    from each follower's first tick in formation (before it, no leader sample has come yet),
    when links can fail: runs over DDS, or with a silent leader."""
    s = res.scenario
    faulty = s.transport != "ideal" or bool(s.faults.leader_silent) or "failsafe_time" in res.comm
    if not faulty or not len(res.times) or s.followers == 0:
        return None
    modes = res.modes[:, 1:]
    established = np.maximum.accumulate(modes == int(Mode.FORMATION), axis=0)
    failsafe = (modes == int(Mode.HOLD)) | (modes == int(Mode.LAND))
    count = int(np.sum(established))
    share = float(np.sum(failsafe & established)) / count if count else 1.0
    return _criterion(share, "<=", FAILSAFE_FRACTION, share <= FAILSAFE_FRACTION,
                      "share of follower-time in failsafe (leader data older than "
                      "failsafe.timeout) after the first leader sample <= 1 %")


NOT = {"<": ">=", "<=": ">", ">=": "<", "==": "!="}


def failing(metrics: dict[str, Any]) -> list[str]:
    """One line per failed criterion of ``metrics["verdict"]``: name, value, the broken
    bound and what the criterion is."""
    lines = []
    for name, c in metrics.get("verdict", {}).items():
        if not c["pass"]:
            v, t = c["value"], c["threshold"]
            shown = "never" if v is None else (f"{v:.4g}" if isinstance(v, float) else str(v))
            limit = f"{t:.4g}" if isinstance(t, float) else str(t)
            lines.append(f"{name}: {shown} {NOT[c['must']]} {limit} ({c['rule']})")
    return lines


def _l1_metrics(res: Result, a: Any) -> dict[str, Any]:
    """What the L1 design guarantees (``control.analysis``) and what the run measured."""
    s = res.scenario
    held = bool(res.sigma_max <= s.l1.sigma_bound and res.sigma_rate_max <= s.l1.sigma_rate_bound)
    return dict(
        lyapunov_V_initial=float(np.max(res.lyapunov[0])) if len(res.times) else None,
        lyapunov_V_final=float(np.max(res.lyapunov[-1])) if len(res.times) else None,
        l1_prediction_error_max=res.prediction_error_max,
        l1_prediction_error_bound=a.prediction_error_bound,
        l1_prediction_error_bound_name=a.bound_name,
        l1_norm_condition=float(a.l1_norm_condition),
        l1_norm_condition_holds=bool(a.condition_holds),
        l1_g_norm=float(a.g_l1_norm),
        l1_norm_condition_model_gain=float(a.l1_norm_condition_model_gain),
        l1_lipschitz_bound=float(a.lipschitz_bound),
        l1_filter_bandwidth=list(a.filter_bandwidth),
        l1_bound_assumptions={
            "sigma_max": res.sigma_max,
            "sigma_bound": s.l1.sigma_bound,
            "sigma_rate_max": res.sigma_rate_max,
            "sigma_rate_bound": s.l1.sigma_rate_bound,
            "held": held,
        },
    )


COMPARED = ("converged", "verdict", "exit_status", "leader_tracking_error_rms",
            "leader_tracking_error_max",
            "attitude_tracking_error_rms", "formation_radius_error_final",
            "formation_radius_error_rms", "min_follower_separation", "settling_time",
            "rate_controller")


def _comparisons(res: Result, track_rms: float) -> dict[str, Any]:
    """The metrics of each comparison run, and its leader tracking beside this run's."""
    comp: dict[str, Any] = {}
    for name, other in res.comparisons.items():
        m = summarize(other)
        comp[name] = {k: m[k] for k in COMPARED}
        if "l1_prediction_error_max" in m:
            comp[name]["l1_prediction_error_max"] = m["l1_prediction_error_max"]
        comp[name]["uncertainty_inertia"] = other.scenario.uncertainty.inertia
        if m["leader_tracking_error_rms"]:
            comp[name]["leader_tracking_error_ratio"] = track_rms / m["leader_tracking_error_rms"]
    return comp
