"""What each scenario key accepts. One rule per key, one line per failure."""

from __future__ import annotations

import difflib
import math
import re
from collections.abc import Iterable
from dataclasses import dataclass, fields
from itertools import pairwise
from typing import Any

from ..accepts import ACCEPTS, Range
from ..control.l1 import L1Params
from ..dynamics.battery import BatteryParams
from ..dynamics.energy import EnergyParams
from ..dynamics.params import FRAMES
from ..dynamics.presets import PRESETS

INF = math.inf
ROS_NAME = re.compile(r"^[A-Za-z_]\w{0,63}(/[A-Za-z_]\w{0,63}){0,7}$", re.ASCII)
LAW_SPEC = re.compile(r"^[A-Za-z_][\w.]*:[A-Za-z_]\w*$")  # "package.module:Name"


class ScenarioError(ValueError):
    """A scenario file or override is invalid; the message is one line."""


def _fmt(x: float) -> str:
    if isinstance(x, int) and not isinstance(x, bool):  # an integer bound, exactly (2**63 - 1)
        return str(x)
    return "inf" if x == INF else ("-inf" if x == -INF else f"{x:g}")


def did_you_mean(word: Any, options: Iterable[str], shown: str = "{!r}") -> str:
    """"; did you mean 'x'?" for the option closest to ``word``, else "": the same word in
    another case, or difflib's closest match (a looser cutoff for words of 3 letters or less,
    where one wrong letter is already half of the word)."""
    if not isinstance(word, str):
        return ""
    opts = list(options)
    same = [o for o in opts if o.lower() == word.lower()]
    cutoff = 0.5 if len(word) <= 3 else 0.6
    close = same or difflib.get_close_matches(word, opts, n=1, cutoff=cutoff)
    return f"; did you mean {shown.format(close[0])}?" if close else ""


@dataclass(frozen=True)
class Num:
    lo: float = -INF
    hi: float = INF
    lo_open: bool = False
    hi_open: bool = False
    integer: bool = False
    allow_inf: bool = False  # accept inf (meaning "infinite") above lo

    def describe(self) -> str:
        kind = "an integer" if self.integer else "a number"
        if self.allow_inf:
            return f"{kind} > {_fmt(self.lo)} or inf"
        if self.lo == -INF and self.hi == INF:
            return f"{kind} (finite)"
        if self.hi == INF:
            return f"{kind} {'>' if self.lo_open else '>='} {_fmt(self.lo)}"
        if self.lo == -INF:
            return f"{kind} {'<' if self.hi_open else '<='} {_fmt(self.hi)}"
        lb = "(" if self.lo_open else "["
        rb = ")" if self.hi_open else "]"
        return f"{kind} in {lb}{_fmt(self.lo)}, {_fmt(self.hi)}{rb}"

    def check(self, key: str, v: Any) -> float | int:
        if self.allow_inf and v == "inf":
            return INF
        if isinstance(v, bool) or not isinstance(v, (int, float)):
            raise ScenarioError(f"{key}: must be {self.describe()} (got {v!r})")
        if self.integer and not isinstance(v, int):
            if not (math.isfinite(v) and float(v).is_integer()):
                raise ScenarioError(f"{key}: must be {self.describe()} (got {v!r})")
            v = int(v)
        if isinstance(v, float) and not math.isfinite(v):
            if self.allow_inf and v == INF:
                return v
            raise ScenarioError(f"{key}: must be {self.describe()} (got {v!r})")
        bad = (
            (v <= self.lo if self.lo_open else v < self.lo)
            or (v >= self.hi if self.hi_open else v > self.hi)
        )
        if bad:
            raise ScenarioError(f"{key}: must be {self.describe()} (got {v!r})")
        return int(v) if self.integer else float(v)


@dataclass(frozen=True)
class Preset:
    """A number the ``rule`` accepts, or -1: the preset of a named source (``[sensors]``)."""

    rule: Num

    def describe(self) -> str:
        return f"{self.rule.describe()}, or -1 for the source's preset"

    def check(self, key: str, v: Any) -> float | int:
        if v == -1 and not isinstance(v, bool):
            return -1.0
        try:
            return self.rule.check(key, v)
        except ScenarioError:
            raise ScenarioError(f"{key}: must be {self.describe()} (got {v!r:.60})") from None


@dataclass(frozen=True)
class Choice:
    options: tuple[str, ...]

    def describe(self) -> str:
        return "one of " + ", ".join(repr(o) for o in self.options)

    def check(self, key: str, v: Any) -> str:
        if not isinstance(v, str) or v not in self.options:
            hint = did_you_mean(v, self.options)
            raise ScenarioError(f"{key}: must be {self.describe()} (got {v!r}{hint})")
        return v


@dataclass(frozen=True)
class Flag:
    def describe(self) -> str:
        return "true or false"

    def check(self, key: str, v: Any) -> bool:
        if not isinstance(v, bool):
            raise ScenarioError(f"{key}: must be {self.describe()} (got {v!r:.60})")
        return v


@dataclass(frozen=True)
class Text:
    max_len: int = 500

    def describe(self) -> str:
        return f"a string of at most {self.max_len} characters"

    def check(self, key: str, v: Any) -> str:
        if not isinstance(v, str) or len(v) > self.max_len:
            raise ScenarioError(f"{key}: must be {self.describe()} (got {v!r:.60})")
        return v


def _numbers(v: Any, n: int, bound: float) -> bool:
    """v is a list of n finite numbers (not booleans) within +-bound."""
    return (
        isinstance(v, (list, tuple)) and len(v) == n
        and all(not isinstance(x, bool) and isinstance(x, (int, float)) for x in v)
        and all(math.isfinite(x) and abs(x) <= bound for x in v)
    )


@dataclass(frozen=True)
class Vec3:
    bound: float = 1e6

    def describe(self) -> str:
        return f"a list of 3 finite numbers within +-{_fmt(self.bound)}"

    def check(self, key: str, v: Any) -> tuple[float, float, float]:
        if not _numbers(v, 3, self.bound):
            raise ScenarioError(f"{key}: must be {self.describe()} (got {v!r:.80})")
        return (float(v[0]), float(v[1]), float(v[2]))


@dataclass(frozen=True)
class LawName:
    """A built-in law's name, or a user's as "package.module:Name"."""

    builtins: tuple[str, ...]

    def describe(self) -> str:
        names = ", ".join(repr(c) for c in self.builtins)
        return f"one of {names} or 'package.module:Name'"

    def check(self, key: str, v: Any) -> str:
        if not isinstance(v, str) or not (v in self.builtins or LAW_SPEC.match(v)):
            hint = did_you_mean(v, self.builtins)
            raise ScenarioError(f"{key}: must be {self.describe()} (got {v!r:.80}{hint})")
        return v


@dataclass(frozen=True)
class FreeTable:
    """A table of a user law's parameters: names to numbers, booleans, strings or lists of
    numbers; the law's own Params checks them."""

    def describe(self) -> str:
        return "a table of names to numbers, booleans, strings or lists of numbers"

    def check(self, key: str, v: Any) -> tuple[tuple[str, Any], ...]:
        items = v.items() if isinstance(v, dict) else v
        try:
            pairs = tuple((str(k), x) for k, x in items)
        except (TypeError, ValueError):
            raise ScenarioError(f"{key}: must be {self.describe()} (got {v!r:.80})") from None
        for k, x in pairs:
            ok = isinstance(x, (bool, int, float, str)) or (
                isinstance(x, (list, tuple)) and all(
                    isinstance(e, (int, float)) and not isinstance(e, bool) for e in x))
            if not ok:
                raise ScenarioError(f"{key}.{k}: must be a number, boolean, string or list of "
                                    f"numbers (got {x!r:.80})")
        return tuple(sorted(pairs))


@dataclass(frozen=True)
class Gains3:
    """Three non-negative gains, one per axis."""

    bound: float = 1e6

    def describe(self) -> str:
        return f"a list of 3 numbers in [0, {_fmt(self.bound)}]"

    def check(self, key: str, v: Any) -> tuple[float, float, float]:
        if not _numbers(v, 3, self.bound) or min(v) < 0.0:
            raise ScenarioError(f"{key}: must be {self.describe()} (got {v!r:.80})")
        return (float(v[0]), float(v[1]), float(v[2]))


@dataclass(frozen=True)
class Rows4:
    def describe(self) -> str:
        return "a list of [t, x, y, z] rows of finite numbers with increasing t"

    def check(self, key: str, v: Any) -> tuple[tuple[float, float, float, float], ...]:
        if not isinstance(v, (list, tuple)):
            raise ScenarioError(f"{key}: must be {self.describe()} (got {v!r:.80})")
        rows: list[tuple[float, float, float, float]] = []
        for row in v:
            if not _numbers(row, 4, 1e6):
                raise ScenarioError(f"{key}: must be {self.describe()} (got row {row!r:.60})")
            t, x, y, z = (float(c) for c in row)
            rows.append((t, x, y, z))
        if any(b[0] <= a[0] for a, b in pairwise(rows)):
            raise ScenarioError(f"{key}: must be {self.describe()} (times not increasing)")
        return tuple(rows)


@dataclass(frozen=True)
class Window:
    def describe(self) -> str:
        return "[] or [start, end] with 0 <= start < end (seconds)"

    def check(self, key: str, v: Any) -> tuple[float, ...]:
        ok = isinstance(v, (list, tuple)) and (
            len(v) == 0 or (
                len(v) == 2
                and all(not isinstance(x, bool) and isinstance(x, (int, float)) for x in v)
                and all(math.isfinite(x) for x in v) and 0 <= v[0] < v[1]
            )
        )
        if not ok:
            raise ScenarioError(f"{key}: must be {self.describe()} (got {v!r:.60})")
        return tuple(float(x) for x in v)


@dataclass(frozen=True)
class Ids:
    """A list of distinct vehicle ids (integers in [lo, hi])."""

    lo: int = 1
    hi: int = 100_000

    def describe(self) -> str:
        return f"a list of distinct integers in [{self.lo}, {self.hi}]"

    def check(self, key: str, v: Any) -> tuple[int, ...]:
        ok = isinstance(v, (list, tuple)) and all(
            not isinstance(x, bool) and isinstance(x, int) and self.lo <= x <= self.hi for x in v
        ) and len(set(v)) == len(v)
        if not ok:
            raise ScenarioError(f"{key}: must be {self.describe()} (got {v!r:.80})")
        return tuple(v)


@dataclass(frozen=True)
class Names:
    options: tuple[str, ...]

    def describe(self) -> str:
        return "a list drawn from " + ", ".join(repr(o) for o in self.options)

    def check(self, key: str, v: Any) -> tuple[str, ...]:
        if isinstance(v, str):
            v = [v] if v else []
        if not isinstance(v, (list, tuple)) or any(x not in self.options for x in v):
            bad = next((x for x in v if x not in self.options), None) if isinstance(
                v, (list, tuple)) else None
            hint = did_you_mean(bad, self.options)
            raise ScenarioError(f"{key}: must be {self.describe()} (got {v!r:.80}{hint})")
        return tuple(dict.fromkeys(v))


@dataclass(frozen=True)
class MotorFaults:
    """``[[faults.motor]]``: tables of vehicle, motor, effectiveness, at (the run's ids and
    duration are checked with the whole scenario: ``scenarios.realism``)."""

    def describe(self) -> str:
        return ("a list of tables [[faults.motor]] {vehicle = K, motor = 0-3, "
                "effectiveness = 0..1, at = seconds}")

    def check(self, key: str, v: Any) -> tuple[Any, ...]:
        from ..dynamics.motors import MotorFault

        if not isinstance(v, (list, tuple)):
            raise ScenarioError(f"{key}: must be {self.describe()} (got {v!r:.80})")
        out, seen = [], set()
        for i, t in enumerate(v):
            if not isinstance(t, dict) or set(t) != {"vehicle", "motor", "effectiveness", "at"}:
                raise ScenarioError(f"{key}[{i}]: must be a table of exactly vehicle, motor, "
                                    f"effectiveness, at (got {t!r:.80})")
            f = MotorFault(vehicle=int(Num(0, 100_000, integer=True).check(
                               f"{key}[{i}].vehicle", t["vehicle"])),
                           motor=int(Num(0, 3, integer=True).check(f"{key}[{i}].motor",
                                                                   t["motor"])),
                           effectiveness=Num(0.0, 1.0).check(f"{key}[{i}].effectiveness",
                                                             t["effectiveness"]),
                           at=Num(0.0, 86_400.0).check(f"{key}[{i}].at", t["at"]))
            if (f.vehicle, f.motor) in seen:
                raise ScenarioError(f"{key}[{i}]: motor {f.motor} of vehicle {f.vehicle} has a "
                                    f"fault already (one per motor)")
            seen.add((f.vehicle, f.motor))
            out.append(f)
        return tuple(out)


@dataclass(frozen=True)
class RosName:
    """A ROS 2 name: letters, digits and underscores, in parts separated by '/'."""

    def describe(self) -> str:
        return "a ROS 2 name: parts of letters, digits and _ (no digit first), '/' between"

    def check(self, key: str, v: Any) -> str:
        if not isinstance(v, str) or not ROS_NAME.match(v):
            raise ScenarioError(f"{key}: must be {self.describe()} (got {v!r:.60})")
        return v


POS = Num(0.0, lo_open=True)
NONNEG = Num(0.0)
FRACTION_OPEN = Num(0.0, 1.0, lo_open=True, hi_open=True)

RULES: dict[str, Any] = {
    "name": Text(80),
    "description": Text(500),
    "followers": Num(1, 100_000, integer=True),
    "duration": Num(0.0, 86_400.0, lo_open=True),
    "seed": Num(0, 2**63 - 1, integer=True),
    "transport": Choice(("ideal", "dds")),
    "compare": Names(("baseline", "pid", "nominal")),
    # [vehicle]: paper Table 1, or a preset's values (dynamics/presets.py) and keys beside it
    "vehicle.preset": Choice(tuple(PRESETS)),
    "vehicle.frame": Choice(tuple(FRAMES)),
    "vehicle.mass": Num(0.0, 1000.0, lo_open=True),
    "vehicle.gravity": Num(0.0, 100.0, lo_open=True),
    "vehicle.drag_translational": Num(0.0, 100.0),
    "vehicle.drag_rotational": Num(0.0, 100.0),
    "vehicle.drag_factor": Num(0.0, 1.0, lo_open=True),
    "vehicle.thrust_factor": Num(0.0, 1.0, lo_open=True),
    "vehicle.inertia_x": Num(0.0, 100.0, lo_open=True),
    "vehicle.inertia_y": Num(0.0, 100.0, lo_open=True),
    "vehicle.inertia_z": Num(0.0, 100.0, lo_open=True),
    "vehicle.arm_length": Num(0.0, 10.0, lo_open=True),
    "vehicle.rotor_inertia": Num(0.0, 1.0),
    "vehicle.motor_force_min": Num(0.0, 1e4),
    "vehicle.motor_force_max": Num(0.0, 1e4, lo_open=True),
    # [physics]
    "physics.rate": Num(100.0, 100_000.0),
    "physics.threads": Num(0, 1024, integer=True),
    # [control]
    "control.rate_controller": LawName(("l1", "baseline", "pid")),
    "rate_params": FreeTable(),
    "control.position_controller": LawName(("pd",)),
    "position_params": FreeTable(),
    "control.outer_rate": Num(1.0, 10_000.0),
    "control.kp": Num(0.0, 1e4, lo_open=True),
    "control.kd": Num(0.0, 1e4, lo_open=True),
    "control.max_tilt_deg": Num(0.0, 80.0, lo_open=True),
    "control.attitude_gain": Num(0.0, 1e4, lo_open=True),
    "control.yaw_gain": Num(0.0, 1e4, lo_open=True),
    "control.max_rate": Num(0.0, 100.0, lo_open=True),
    "control.max_angular_accel": Num(0.0, 1e5, lo_open=True),
    # [l1]: declared in control/l1.py (L1Params), see declared_rules()
    # [pid]
    "pid.kp": Gains3(1e6),
    "pid.ki": Gains3(1e9),
    "pid.kd": Gains3(1e3),
    "pid.kff": Gains3(1e6),
    "pid.integrator_limit": Gains3(1e9),
    "pid.derivative_cutoff": Num(0.0, 1e5, lo_open=True),
    # [formation]
    "formation.radius": Num(0.0, 1e5, lo_open=True),
    "formation.spacing": Num(0.0, 1e5, lo_open=True),
    "formation.center_gain": Num(0.0, 1e4, lo_open=True),
    "formation.repulsion_gain": Num(0.0, 1e5),
    "formation.damping": Num(0.0, 1e4),
    "formation.damping_mode": Choice(("absolute", "relative")),
    "formation.plane": Choice(("horizontal", "3d")),
    "formation.altitude_offset": Num(-1e4, 1e4),
    "formation.law": LawName(("ring", "wedge")),
    "formation_params": FreeTable(),
    "formation.wedge_angle_deg": Num(5.0, 85.0),
    "formation.safety": Choice(("none", "cbf")),
    "formation.safety_fraction": Num(0.0, 10.0, lo_open=True),
    "formation.safety_range": Num(0.0, 1e5, lo_open=True),
    "formation.safety_alpha1": Num(0.0, 1e3, lo_open=True),
    "formation.safety_alpha2": Num(0.0, 1e3, lo_open=True),
    "formation.safety_barrier": Choice(("distance", "braking")),
    "formation.safety_braking": Num(0.0, 1e3, lo_open=True),
    "formation.safety_gamma": Num(0.0, 1e3, lo_open=True),
    "formation.safety_accel": Num(0.0, 1e3, lo_open=True),
    # [leader]
    "leader.trajectory": LawName(("hover", "line", "circle", "semicircle", "waypoints",
                                   "goal")),
    "trajectory_params": FreeTable(),
    "leader.start": Vec3(),
    "leader.velocity": Vec3(100.0),
    "leader.center": Vec3(),
    "leader.radius": Num(0.0, 1e5, lo_open=True),
    "leader.period": Num(0.0, 1e6, lo_open=True),
    "leader.travel_time": Num(0.0, 1e6, lo_open=True),
    "leader.start_angle_deg": Num(-360.0, 360.0),
    "leader.direction": Choice(("cw", "ccw")),
    "leader.start_time": Num(0.0, 86_400.0),
    "leader.ramp": Num(0.0, 1e4),
    "leader.waypoints": Rows4(),
    "leader.yaw_deg": Num(-360.0, 360.0),
    # [initial]
    "initial.layout": Choice(("ring", "random")),
    "initial.radius": Num(0.0, 1e5, lo_open=True),
    "initial.jitter": Num(0.0, 1e3),
    # [uncertainty]
    "uncertainty.inertia": Num(-0.9, 10.0),
    "uncertainty.torque": Vec3(10.0),
    # [dds]
    "dds.qos": Choice(("qos1", "qos2", "custom")),
    "dds.domain_id": Num(0, 232, integer=True),
    "dds.tick_timeout": Num(0.0, 10.0, lo_open=True),
    "dds.interface": Text(64),
    "dds.config_file": Text(4096),
    "dds.xmit_loss": Num(0.0, 0.9),
    "dds.position_bound": Num(0.0, 1e7, lo_open=True),
    "dds.speed_bound": Num(0.0, 1e4, lo_open=True),
    "dds.future_tolerance": Num(0.0, 3600.0),
    "dds.security": Choice(("none", "dds-security")),
    "dds.pki_dir": Text(4096),
    "dds.tick_phase": Choice(("staggered", "aligned", "snapshot")),
    "dds.snapshot_delay": Num(0.0, 1.0, lo_open=True),
    "dds.neighbourhood": Choice(("all", "cells")),
    "dds.agent_loop": Choice(("compiled", "python")),
    "dds.leader_nice": Num(-20, 19, integer=True),
    # [qos]: the "custom" profile
    "qos.durability": Choice(("volatile", "transient_local")),
    "qos.reliability": Choice(("best_effort", "reliable")),
    "qos.max_blocking_time": Num(0.0, 60.0),
    "qos.history": Choice(("keep_last", "keep_all")),
    "qos.depth": Num(1, 100_000, integer=True),
    "qos.deadline": Num(0.0, lo_open=True, allow_inf=True),
    "qos.liveliness": Choice(("automatic", "manual_by_participant", "manual_by_topic")),
    "qos.lease": Num(0.0, lo_open=True, allow_inf=True),
    "qos.lifespan": Num(0.0, lo_open=True, allow_inf=True),
    # [failsafe]
    "failsafe.timeout": Num(0.0, 3600.0, lo_open=True),
    "failsafe.action": Choice(("hold", "land")),
    "failsafe.land_speed": Num(0.0, 10.0, lo_open=True),
    # [faults]
    "faults.leader_silent": Window(),
    "faults.delay": Num(0.0, 10.0),
    "faults.jitter": Num(0.0, 10.0),
    "faults.motor": MotorFaults(),
    # [wind] (dynamics/wind.py)
    "wind.mean": Vec3(100.0),
    "wind.gusts": Choice(("none", "light", "moderate", "severe")),
    "wind.intensity": Gains3(100.0),
    "wind.length_scale": Gains3(1e5),
    "wind.seed": Num(0, 2**63 - 1, integer=True),
    "wind.min_airspeed": Num(0.0, 100.0, lo_open=True),
    # [motors] (dynamics/motors.py)
    "motors.time_constant": Num(0.0, 10.0),
    # [sensors] (dynamics/sensors.py, control/estimation.py)
    "sensors.enabled": Flag(),
    "sensors.source": Choice(("mocap", "gnss")),
    "sensors.source_rate": Preset(Num(0.0, 1e5, lo_open=True)),
    "sensors.position_noise": Preset(Num(0.0, 1e4, lo_open=True)),
    "sensors.velocity_noise": Preset(Num(0.0, 100.0, lo_open=True)),
    "sensors.attitude_noise": Preset(Num(0.0, 3.2)),
    "sensors.imu_rate": Num(0.0, 1e5, lo_open=True),
    "sensors.gyro_noise": Num(0.0, 1.0, lo_open=True),
    "sensors.gyro_bias": Num(0.0, 10.0),
    "sensors.gyro_bias_walk": Num(0.0, 1.0),
    "sensors.accel_noise": Num(0.0, 10.0, lo_open=True),
    "sensors.accel_bias": Num(0.0, 100.0),
    "sensors.accel_bias_walk": Num(0.0, 10.0),
    "sensors.seed": Num(0, 2**63 - 1, integer=True),
    "sensors.attitude_time_constant": Num(0.0, 100.0, lo_open=True),
    # [energy] (dynamics/energy.py; its numbers: declared there, see declared_rules()) and
    # [battery] (dynamics/battery.py)
    "energy.enabled": Flag(),
    "battery.cells": Num(1, 24, integer=True),
    # [failover]
    "failover.backups": Ids(),
    "failover.lease": Num(0.0, 60.0, lo_open=True),
    "failover.rejoin": Num(0.0, allow_inf=True),
    # [output]
    "output.record_rate": Num(0.1, 100_000.0),
    "output.timeseries": Choice(("auto", "csv", "parquet", "none")),
    "output.mcap": Flag(),
    "output.mcap_rate": Num(0.0, 100_000.0, lo_open=True),
    # [ground]
    "ground.enabled": Flag(),
    "ground.height": Num(-1e4, 1e4),
    # [ros2]
    "ros2.enabled": Flag(),
    "ros2.namespace": RosName(),
    "ros2.domain_id": Num(-1, 232, integer=True),
    "ros2.frame_id": RosName(),
    "ros2.rate": Num(0.0, 10_000.0, lo_open=True),
    "ros2.realtime": Flag(),
}


def declared_rules(section: str, record: type) -> dict[str, Num]:
    """The rules a parameter record declares with ``skyflock.accepts.param``, as
    ``section.field`` keys: the range lives beside the parameter, in its role folder."""
    out = {}
    for f in fields(record):
        rng = f.metadata.get(ACCEPTS)
        if isinstance(rng, Range):
            out[f"{section}.{f.name}"] = Num(rng.lo, rng.hi, rng.lo_open, rng.hi_open,
                                             rng.integer)
    return out


RULES.update(declared_rules("l1", L1Params))
RULES.update(declared_rules("energy", EnergyParams))
RULES.update(declared_rules("battery", BatteryParams))
