"""The rules of a scenario that involve more than one key, checked once it is built
(``check_consistency``, called by the loader): security, ROS 2, the vehicle, rates that must
divide, user laws, the formation's shape and its start, the safety filter, realism."""

from __future__ import annotations

import math

from ..control.plugins import position_law, rate_law
from ..formation.laws import formation_law
from ..formation.potentials import FormationParams, min_ring_radius, ring_fits
from ..plugins import PluginError, is_spec
from ..security.documents import DOMAIN_MAX
from ..trajectories import user_trajectory
from .model import Scenario
from .realism import check_realism
from .rules import ScenarioError
from .start import start_radius_needed


def _check_wedge(f: FormationParams) -> None:
    """The wedge's closest slots are one pair (2 r sin a apart) and neighbours on an arm (r)."""
    if f.radius < f.spacing:
        raise ScenarioError(f"formation.radius: the wedge's slots are r apart on an arm: need "
                            f"r >= spacing {f.spacing:g} m (got {f.radius:g})")
    pair = 2.0 * f.radius * math.sin(math.radians(f.wedge_angle_deg))
    if pair < f.spacing * (1.0 - 1e-12):
        need = math.degrees(math.asin(min(1.0, f.spacing / (2.0 * f.radius))))
        raise ScenarioError(f"formation.wedge_angle_deg: the first pair is 2 r sin(angle) = "
                            f"{pair:.4g} m apart, need >= spacing {f.spacing:g} m: angle >= "
                            f"{need:.4g} (got {f.wedge_angle_deg:g})")


def _check_wedge_start(s: Scenario) -> None:
    """A wedge start (slots initial.radius apart) must leave 1.2 L between the followers."""
    i, f = s.initial, s.formation
    gap = min(i.radius, 2.0 * i.radius * math.sin(math.radians(f.wedge_angle_deg)))
    if s.followers > 1 and i.radius < start_radius_needed(s):
        raise ScenarioError(f"initial.radius: a wedge start with slots {i.radius:g} m apart and "
                            f"jitter {i.jitter:g} m leaves {gap - 2.0 * i.jitter:.4g} m between "
                            f"followers, need >= 1.2 L = {1.2 * f.spacing:.4g} m")


def check_consistency(s: Scenario) -> None:
    """Rules that involve more than one key."""
    _check_security(s)
    _check_vehicle(s)
    _check_rates(s)
    _check_snapshot(s)
    _check_user_laws(s)
    _check_shape(s)
    _check_start(s)
    _check_safety(s.formation)
    check_realism(s)
    bad = [b for b in s.failover.backups if b > s.followers]
    if bad:
        raise ScenarioError(
            f"failover.backups: ids must be followers, integers in [1, {s.followers}] "
            f"(got {bad[0]})"
        )
    ld = s.leader
    if ld.trajectory == "waypoints" and len(ld.waypoints) < 2:
        raise ScenarioError("leader.waypoints: needs at least 2 [t, x, y, z] rows for 'waypoints'")
    _check_ros2(s)


def _check_ros2(s: Scenario) -> None:
    """The bridge's rate divides the control rate; the goal path reads the bridge's goals."""
    r = s.ros2
    if r.enabled and not _divides(s.control.outer_rate, r.rate):
        raise ScenarioError(f"ros2.rate: must divide control.outer_rate "
                            f"({s.control.outer_rate:g} Hz) (got {r.rate:g})")
    if s.leader.trajectory == "goal" and not r.enabled:
        raise ScenarioError("leader.trajectory: 'goal' flies to the ROS 2 goals: needs "
                            "ros2.enabled = true")
    if r.shares_domain(s.dds.domain_id) and s.dds.security != "none":
        raise ScenarioError(f"ros2.domain_id: a ROS 2 node cannot join the secured domain "
                            f"{s.dds.domain_id}; give the bridge a domain of its own "
                            f"(got {r.domain_id})")
    if s.leader.trajectory == "goal" and s.failover.backups:
        raise ScenarioError("failover.backups: a backup leader does not read the ROS 2 goals "
                            "of leader.trajectory = 'goal'; use another path or no backups")


def _check_vehicle(s: Scenario) -> None:
    """The motors can lift the vehicle with a margin, and let it descend."""
    v = s.vehicle
    if v.motor_force_max <= v.motor_force_min:
        raise ScenarioError(
            f"vehicle.motor_force_max: must be > vehicle.motor_force_min "
            f"({v.motor_force_min:g} N) (got {v.motor_force_max:g})"
        )
    need = 1.2 * v.hover_thrust / 4.0
    if v.motor_force_max < need:
        raise ScenarioError(
            f"vehicle.motor_force_max: must be >= {need:.3g} N so that 4 rotors lift "
            f"{v.mass:g} kg with a 20 % margin (got {v.motor_force_max:g})"
        )
    if 4.0 * v.motor_force_min > 0.8 * v.hover_thrust:
        raise ScenarioError(
            f"vehicle.motor_force_min: must be <= {0.2 * v.hover_thrust:.3g} N so the "
            f"vehicle can descend (got {v.motor_force_min:g})"
        )


def _divides(whole: float, part: float) -> bool:
    ratio = whole / part
    return part <= whole * (1.0 + 1e-12) and math.isclose(ratio, round(ratio), abs_tol=1e-9)


def _check_rates(s: Scenario) -> None:
    """The control and record rates divide the physics rate; the run is a whole number of
    record periods (so its last sample is its end)."""
    rate = s.physics.rate
    if not _divides(rate, s.control.outer_rate):
        raise ScenarioError(f"control.outer_rate: must divide physics.rate ({rate:g} Hz) "
                            f"(got {s.control.outer_rate:g})")
    if not _divides(rate, s.output.record_rate):
        raise ScenarioError(f"output.record_rate: must divide physics.rate ({rate:g} Hz) into "
                            f"whole steps ({_nearest(rate, s.output.record_rate)} do) (got "
                            f"{s.output.record_rate:g})")
    o = s.output
    if (o.mcap and o.timeseries != "none" and o.mcap_rate < o.record_rate
            and not _divides(o.record_rate, o.mcap_rate)):
        raise ScenarioError(f"output.mcap_rate: must divide output.record_rate "
                            f"({o.record_rate:g} Hz) ({_nearest(o.record_rate, o.mcap_rate)} "
                            f"do) (got {o.mcap_rate:g})")
    period = 1.0 / s.output.record_rate
    if not math.isclose(s.duration / period, round(s.duration / period), abs_tol=1e-6):
        raise ScenarioError(f"duration: must be a whole number of record periods (1/"
                            f"output.record_rate = {period:g} s) so the run's end is recorded "
                            f"(got {s.duration:g})")


def _check_snapshot(s: Scenario) -> None:
    """With snapshot ticks, a follower's read leaves at least half a period for its work."""
    tick = 1.0 / s.control.outer_rate
    if s.dds.tick_phase == "snapshot" and not s.dds.snapshot_delay < 0.5 * tick:
        raise ScenarioError(f"dds.snapshot_delay: must be below half a control period "
                            f"({0.5 * tick:g} s at control.outer_rate = {s.control.outer_rate:g}"
                            f" Hz): the tick's work follows it (got {s.dds.snapshot_delay:g})")


def _nearest(rate: float, want: float) -> str:
    """The record rates below and above ``want`` that divide ``rate``, as text."""
    steps = round(rate)
    fits = [rate / d for d in range(1, steps + 1) if steps % d == 0]
    lower = [f for f in fits if f < want]
    upper = [f for f in fits if f > want]
    near = ([f"{max(lower):g} Hz"] if lower else []) + ([f"{min(upper):g} Hz"] if upper else [])
    return " and ".join(near)


def _check_user_laws(s: Scenario) -> None:
    """Each user law named loads, has its contract and runs once; a law's table needs it."""
    laws = (
        (s.control.rate_controller, s.rate_params, "rate_params", "control.rate_controller",
         lambda: rate_law(s.control.rate_controller, dict(s.rate_params), s.vehicle,
                          1.0 / s.physics.rate)),
        (s.leader.trajectory, s.trajectory_params, "trajectory_params", "leader.trajectory",
         lambda: user_trajectory(s.leader.trajectory, dict(s.trajectory_params))),
        (s.formation.law, s.formation_params, "formation_params", "formation.law",
         lambda: formation_law(s.formation.law, dict(s.formation_params), s.formation,
                               s.followers)),
        (s.control.position_controller, s.position_params, "position_params",
         "control.position_controller",
         lambda: position_law(s.control.position_controller, dict(s.position_params),
                              s.vehicle, s.control)),
    )
    for name, table, table_name, key, build in laws:
        if is_spec(name):
            try:
                build()
            except PluginError as exc:
                raise ScenarioError(str(exc)) from None
        elif table:
            raise ScenarioError(f"{table_name}: only a user law named in {key} takes it "
                                f"({key} is {name!r})")


def _check_shape(s: Scenario) -> None:
    """The followers fit the built-in shape at its spacing."""
    f = s.formation
    if f.law == "wedge":
        _check_wedge(f)
    elif f.law == "ring" and f.plane == "horizontal" and not ring_fits(s.followers, f.radius,
                                                                        f.spacing):
        raise ScenarioError(
            f"formation.radius: {s.followers} followers at spacing {f.spacing:g} m need "
            f"radius >= {min_ring_radius(s.followers, f.spacing):.4g} m (got {f.radius:g})"
        )
    if f.law == "ring" and f.plane == "3d" and s.followers > _sphere_capacity(f.radius,
                                                                              f.spacing):
        raise ScenarioError(
            f"followers: a sphere of radius {f.radius:g} m holds at most "
            f"{_sphere_capacity(f.radius, f.spacing)} followers at spacing {f.spacing:g} m "
            f"(got {s.followers})"
        )


def _check_start(s: Scenario) -> None:
    """The start layout leaves 1.2 L between the followers."""
    i, f = s.initial, s.formation
    if i.layout == "ring" and f.law == "wedge":
        _check_wedge_start(s)
    elif i.layout == "ring" and s.followers > 1:
        need_r = start_radius_needed(s)
        if i.radius < need_r:
            raise ScenarioError(
                f"initial.radius: {s.followers} followers starting on a ring with jitter "
                f"{i.jitter:g} m need radius >= {need_r:.4g} m to start 1.2 L apart "
                f"(got {i.radius:g})"
            )


def _check_safety(f: FormationParams) -> None:
    """The filter's range reaches beyond the distance it protects."""
    d = f.safety_fraction * f.spacing
    if f.safety_range <= d:
        raise ScenarioError(f"formation.safety_range: must be > the protected distance "
                            f"safety_fraction x spacing = {d:.4g} m (got {f.safety_range:g})")


def _sphere_capacity(radius: float, spacing: float) -> int:
    """Spherical caps of angular radius asin(L/2r) that fit on a sphere (area bound)."""
    if spacing >= 2.0 * radius:
        return 1
    half = math.asin(spacing / (2.0 * radius))
    return max(1, int(2.0 / (1.0 - math.cos(half))))


def _check_security(s: Scenario) -> None:
    """dds.security needs a PKI folder, a domain its access control covers, and our own XML."""
    d = s.dds
    if d.security == "none":
        return
    if not d.pki_dir:
        raise ScenarioError("dds.pki_dir: must name the folder 'skyflock pki init' wrote when "
                            "dds.security = 'dds-security' (got '')")
    if d.domain_id > DOMAIN_MAX:
        raise ScenarioError(f"dds.domain_id: must be an integer in [0, {DOMAIN_MAX}] with "
                            f"dds.security (the governance covers no other) (got {d.domain_id})")
    if d.config_file:
        raise ScenarioError("dds.config_file: cannot be combined with dds.security (each vehicle "
                            "needs its own identity in the configuration skyflock builds)")
    if d.neighbourhood != "all":
        raise ScenarioError("dds.neighbourhood: must be 'all' with dds.security (the "
                            "permissions skyflock writes grant the default partition only) "
                            f"(got {d.neighbourhood!r})")
