"""Settings that would do nothing: an error, not a silent no-op.

A key given in the scenario file or with ``--set`` must act on the run it is given for. Some
keys only act in some modes or beside other settings: the DDS keys in a run over the
``ideal`` transport, a custom QoS table with a named profile, a circle's period on a line.
:func:`check_unused` names the first such key and why it does nothing; keys left at their
defaults are never an error.

Modes: ``run`` (one process, the scenario's ``transport``), ``distributed`` (``skyflock
launch`` and ``skyflock agent``: one process per vehicle, always over DDS); ``None`` (the
Python API loading a scenario without saying how it will fly) checks only what holds in
every mode. ``transport`` itself is not checked: a scenario file says how ``skyflock run``
exchanges the leader's state and may also be launched.
"""

from __future__ import annotations

import warnings
from collections.abc import Collection, Mapping
from typing import Any

from .model import Scenario
from .realism import realism_unused
from .rules import ScenarioError

MODES = ("run", "distributed")
LEADER_KEYS = {  # what each built-in leader path reads (yaw_deg: every vehicle, every path)
    "hover": {"start"},
    "line": {"start", "velocity", "start_time", "ramp"},
    "circle": {"center", "radius", "period", "start_angle_deg", "start_time", "ramp"},
    "semicircle": {"center", "radius", "travel_time", "start_angle_deg", "direction",
                   "start_time"},
    "waypoints": {"waypoints"},
    "goal": {"start", "ramp"},
}
# agents' features
DISTRIBUTED_ONLY = ("failover.", "dds.tick_phase", "dds.snapshot_delay", "dds.neighbourhood",
                    "dds.agent_loop", "dds.leader_nice")
IDEAL_RUN = "transport = 'ideal' in 'skyflock run' (no DDS in the loop)"


class UnusedSetting(UserWarning):
    """A key of the scenario file that the overrides made do nothing (e.g. leader.start after
    ``--set leader.trajectory=...``): said, but not an error."""


def check_unused(s: Scenario, given: Mapping[str, Any], mode: str | None,
                 overridden: Collection[str] = ()) -> list[str]:
    """Raise :class:`ScenarioError` for the first key of ``given`` (key -> checked value) that
    does nothing; a key of the file that does nothing once ``overridden`` keys changed it is a
    warning (:class:`UnusedSetting`) instead, and is returned (the caller drops it). Keys at
    their default value in the file are never refused (a resolved scenario names every key)."""
    if mode is not None and mode not in MODES:
        raise ValueError(f"mode: one of {MODES} or None (got {mode!r})")
    ratio = s.control.outer_rate / s.output.record_rate
    if mode == "distributed" and (ratio < 1.0 - 1e-12 or abs(ratio - round(ratio)) > 1e-9):
        raise ScenarioError(f"output.record_rate: must divide control.outer_rate "
                            f"({s.control.outer_rate:g} Hz) in 'skyflock launch' and 'agent' "
                            f"(each vehicle records at its ticks) (got {s.output.record_rate:g})")
    idle = []
    for key in sorted(given):
        why = _why_unused(s, key, mode)
        if not why or (key not in overridden and given[key] == _default(key)):
            continue
        if key in overridden or not overridden:
            raise ScenarioError(f"{key}: does nothing with {why}; remove it")
        warnings.warn(f"{key} (from the scenario file) does nothing with {why}",
                      UnusedSetting, stacklevel=2)
        idle.append(key)
    return idle


def _default(key: str) -> Any:
    section, _, name = key.partition(".")
    default = Scenario()
    return getattr(getattr(default, section), name) if name else getattr(default, section)


def _why_unused(s: Scenario, key: str, mode: str | None) -> str | None:
    section, _, name = key.partition(".")
    if mode == "run" and key.startswith(DISTRIBUTED_ONLY):
        return "'skyflock run' (one process; it acts in 'skyflock launch' and 'agent')"
    if mode == "run" and s.transport == "ideal" and (
            section in ("dds", "qos") or key in ("faults.delay", "faults.jitter")):
        return IDEAL_RUN
    if section == "qos" and s.dds.qos != "custom":
        return f"dds.qos = {s.dds.qos!r} (the [qos] table is the 'custom' profile)"
    if section == "ros2" and name != "enabled" and not s.ros2.enabled:
        return "ros2.enabled = false"
    if mode == "distributed" and key == "physics.threads":
        return "'skyflock launch' and 'agent' (each process steps its one vehicle)"
    if mode == "distributed" and key == "ros2.realtime":
        return "'skyflock launch' and 'agent' (agents always fly at the wall clock's pace)"
    if key == "dds.pki_dir" and s.dds.security == "none":
        return "dds.security = 'none'"
    if section == "leader" and name != "yaw_deg":
        return _leader_unused(s.leader.trajectory, name)
    if section == "l1" and s.control.rate_controller != "l1":
        return f"control.rate_controller = {s.control.rate_controller!r}"
    if section == "pid" and s.control.rate_controller != "pid" and "pid" not in s.compare:
        return (f"control.rate_controller = {s.control.rate_controller!r} and no 'pid' in "
                f"compare")
    return _detail_unused(s, key) or realism_unused(s, key)


# the parameters of each barrier (formation.safety_barrier): the other's do nothing
BARRIER_KEYS = {
    "distance": ("formation.safety_alpha1", "formation.safety_alpha2"),
    "braking": ("formation.safety_braking", "formation.safety_gamma"),
}


def _leader_unused(trajectory: str, name: str) -> str | None:
    used = LEADER_KEYS.get(trajectory)
    if name == "trajectory" or (used is not None and name in used):
        return None
    return f"leader.trajectory = {trajectory!r}"


def _detail_unused(s: Scenario, key: str) -> str | None:
    if key == "formation.wedge_angle_deg" and s.formation.law != "wedge":
        return f"formation.law = {s.formation.law!r}"
    if key.startswith("formation.safety_") and s.formation.safety == "none":
        return "formation.safety = 'none'"
    barrier = s.formation.safety_barrier
    if key not in BARRIER_KEYS[barrier] and any(key in k for k in BARRIER_KEYS.values()):
        return f"formation.safety_barrier = {barrier!r}"
    if key == "failsafe.land_speed" and s.failsafe.action != "land":
        return f"failsafe.action = {s.failsafe.action!r}"
    if key == "output.mcap_rate" and not s.output.mcap:
        return "output.mcap = false (no run.mcap)"
    if key == "output.mcap_rate" and s.output.timeseries == "none":
        return "output.timeseries = 'none' (no run.mcap)"
    if key == "dds.snapshot_delay" and s.dds.tick_phase != "snapshot":
        return f"dds.tick_phase = {s.dds.tick_phase!r} (a follower reads right after its write)"
    if key == "ground.height" and not s.ground.enabled:
        return "ground.enabled = false"
    if (key == "initial.jitter" and s.initial.layout == "random"
            and s.formation.plane == "horizontal"):
        return "initial.layout = 'random' in the horizontal plane (its points are random already)"
    return None
