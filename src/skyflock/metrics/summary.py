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
* l1_norm_condition: |G|_L1 L of eq. (24), must be < 1
* converged: completed, radius error final < 5 % of r, min separation >= 0.9 L
"""

from __future__ import annotations

import math
from typing import Any

import numpy as np

from ..dynamics import POS
from ..sim.result import Result

SETTLE_FRACTION = 0.05
SEPARATION_FRACTION = 0.9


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
    r, spacing = s.formation.radius, s.formation.spacing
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
    completed = res.exit_status == "completed"
    converged = bool(
        completed and final < SETTLE_FRACTION * r
        and (s.followers < 2 or sep >= SEPARATION_FRACTION * spacing)
    )
    out: dict[str, Any] = {
        "converged": converged,
        "exit_status": res.exit_status,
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
    if res.comparisons:
        out["comparison"] = _comparisons(res, track_rms)
    out["scenario"] = s.to_dict()
    return out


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


COMPARED = ("converged", "exit_status", "leader_tracking_error_rms", "leader_tracking_error_max",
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
