"""Load scenario TOML files, apply ``--set KEY=VALUE`` overrides, validate.

Every failure raises :class:`ScenarioError` with one line naming the key and
what it accepts; nothing here prints or exits.
"""

from __future__ import annotations

import dataclasses
import math
import tomllib
from collections.abc import Iterable, Mapping
from importlib import resources
from pathlib import Path
from typing import Any

from ..control.plugins import position_law, rate_law
from ..formation.laws import formation_law
from ..formation.potentials import FormationParams, min_ring_radius, ring_fits
from ..plugins import PluginError, is_spec
from ..security.documents import DOMAIN_MAX
from ..trajectories import user_trajectory
from .model import FREE_TABLES, Scenario
from .rules import RULES, ScenarioError

SECTIONS = {f.name for f in dataclasses.fields(Scenario)
            if dataclasses.is_dataclass(f.default_factory)}


def scenario_dir() -> Path:
    """Folder of the built-in scenarios: the wheel's copy, else the repository's."""
    packaged = resources.files("skyflock") / "_scenarios"
    if packaged.is_dir():
        return Path(str(packaged))
    return Path(__file__).resolve().parents[3] / "scenarios"


def builtin_scenarios() -> dict[str, Path]:
    """Name -> path of every built-in scenario file."""
    d = scenario_dir()
    return {p.stem: p for p in sorted(d.glob("*.toml"))} if d.is_dir() else {}


def describe_builtin() -> list[tuple[str, str]]:
    """(name, one-line description) of every built-in scenario."""
    out = []
    for name, path in builtin_scenarios().items():
        try:
            desc = load(path).description
        except ScenarioError as exc:  # a broken file is listed, not fatal
            desc = f"(invalid: {exc})"
        out.append((name, desc))
    return out


def resolve(source: str | Path) -> Path:
    """A built-in name or a path to a TOML file."""
    p = Path(source)
    if p.suffix == ".toml" or p.exists():
        if not p.is_file():
            raise ScenarioError(f"scenario: no such file {str(source)!r}")
        return p
    known = builtin_scenarios()
    if str(source) in known:
        return known[str(source)]
    names = ", ".join(known) or "none installed"
    raise ScenarioError(f"scenario: unknown name {str(source)!r} (built-in: {names})")


def load(source: str | Path, overrides: Iterable[str] = ()) -> Scenario:
    """Read a scenario (name or path), apply overrides, validate."""
    path = resolve(source)
    try:
        doc = tomllib.loads(path.read_text(encoding="utf-8"))
    except tomllib.TOMLDecodeError as exc:
        raise ScenarioError(f"{path.name}: not valid TOML ({exc})") from None
    except (OSError, UnicodeDecodeError) as exc:
        raise ScenarioError(f"{path.name}: cannot be read ({exc})") from None
    doc.setdefault("name", path.stem)
    return from_dict(doc, overrides)


def parse_override(item: str) -> tuple[str, Any]:
    """'formation.radius=4' -> ('formation.radius', 4.0); values are TOML, or bare strings."""
    if "=" not in item:
        raise ScenarioError(f"--set {item!r}: expected KEY=VALUE")
    key, raw = (s.strip() for s in item.split("=", 1))
    if not key:
        raise ScenarioError(f"--set {item!r}: empty key")
    try:
        value = tomllib.loads(f"v = {raw}")["v"]
    except tomllib.TOMLDecodeError:
        value = raw
    return key, value


def from_dict(doc: Mapping[str, Any], overrides: Iterable[str] = ()) -> Scenario:
    """Build a validated scenario from a parsed document plus override strings."""
    flat = _flatten(doc)
    for item in overrides:
        key, value = parse_override(item)
        name, _, sub = key.partition(".")
        if name in FREE_TABLES and sub:  # one entry of a user law's own table
            table = dict(flat.get(name, {}))
            table[sub] = value
            flat[name] = table
            continue
        if key not in RULES:
            raise ScenarioError(_unknown(key))
        flat[key] = value
    values: dict[str, Any] = {}
    for key, value in flat.items():
        if key not in RULES:
            raise ScenarioError(_unknown(key))
        values[key] = RULES[key].check(key, value)
    scenario = _build(values)
    check_consistency(scenario)
    return scenario


def _flatten(doc: Mapping[str, Any]) -> dict[str, Any]:
    flat: dict[str, Any] = {}
    for key, value in doc.items():
        if key in FREE_TABLES:  # a user law's own table: its Params checks the keys
            if not isinstance(value, Mapping):
                raise ScenarioError(f"{key}: must be a table ([{key}])")
            flat[key] = dict(value)
        elif key in SECTIONS:
            if not isinstance(value, Mapping):
                raise ScenarioError(f"{key}: must be a table ([{key}])")
            for sub, v in value.items():
                if isinstance(v, Mapping):
                    raise ScenarioError(_unknown(f"{key}.{sub}"))
                flat[f"{key}.{sub}"] = v
        elif isinstance(value, Mapping):
            raise ScenarioError(_unknown(key))
        else:
            flat[key] = value
    return flat


def _printable(key: str) -> str:
    """A key as it can be shown on one line (odd characters quoted)."""
    return key if key.isprintable() and key.strip() == key and key else repr(key)


def _unknown(key: str) -> str:
    shown = _printable(str(key))
    section = str(key).split(".", 1)[0]
    if "." in key and section in SECTIONS:
        keys = sorted(k.split(".", 1)[1] for k in RULES if k.startswith(section + "."))
        return f"{shown}: unknown key (known in [{section}]: {', '.join(keys)})"
    top = sorted([k for k in RULES if "." not in k] + [f"[{s}]" for s in SECTIONS])
    return f"{shown}: unknown key (known: {', '.join(top)})"


def _build(values: Mapping[str, Any]) -> Scenario:
    top: dict[str, Any] = {}
    sections: dict[str, dict[str, Any]] = {s: {} for s in SECTIONS}
    for key, v in values.items():
        if "." in key:
            sec, sub = key.split(".", 1)
            sections[sec][sub] = v
        else:
            top[key] = v
    default = Scenario()
    for sec, kw in sections.items():
        top[sec] = dataclasses.replace(getattr(default, sec), **kw)
    return Scenario(**top)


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
    if s.followers > 1 and gap - 2.0 * i.jitter < 1.2 * f.spacing:
        raise ScenarioError(f"initial.radius: a wedge start with slots {i.radius:g} m apart and "
                            f"jitter {i.jitter:g} m leaves {gap - 2.0 * i.jitter:.4g} m between "
                            f"followers, need >= 1.2 L = {1.2 * f.spacing:.4g} m")


def check_consistency(s: Scenario) -> None:
    """Rules that involve more than one key."""
    _check_security(s)
    _check_vehicle(s)
    _check_rates(s)
    _check_user_laws(s)
    _check_shape(s)
    _check_start(s)
    _check_safety(s.formation)
    bad = [b for b in s.failover.backups if b > s.followers]
    if bad:
        raise ScenarioError(
            f"failover.backups: ids must be followers, integers in [1, {s.followers}] "
            f"(got {bad[0]})"
        )
    ld = s.leader
    if ld.trajectory == "waypoints" and len(ld.waypoints) < 2:
        raise ScenarioError("leader.waypoints: needs at least 2 [t, x, y, z] rows for 'waypoints'")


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


def _check_rates(s: Scenario) -> None:
    """The control and record rates divide the physics rate."""
    ratio = s.physics.rate / s.control.outer_rate
    if s.control.outer_rate > s.physics.rate or not math.isclose(ratio, round(ratio), abs_tol=1e-9):
        raise ScenarioError(
            f"control.outer_rate: must divide physics.rate ({s.physics.rate:g} Hz) "
            f"(got {s.control.outer_rate:g})"
        )
    if s.output.record_rate > s.physics.rate:
        raise ScenarioError(
            f"output.record_rate: must be <= physics.rate ({s.physics.rate:g} Hz) "
            f"(got {s.output.record_rate:g})"
        )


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
        gap = 2.0 * i.radius * math.sin(math.pi / s.followers) - 2.0 * i.jitter
        if gap < 1.2 * f.spacing:
            need_r = (1.2 * f.spacing + 2.0 * i.jitter) / (2.0 * math.sin(math.pi / s.followers))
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
