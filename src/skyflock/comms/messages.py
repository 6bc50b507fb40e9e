"""The wire types, as IDL structs (XCDR1-compatible: ``@final``, keyed).

These declarations are the one definition of skyflock's wire layout: each
field's IDL type, order, key, and its unit and comment (:func:`layout.note`).
:mod:`skyflock.comms.layout` reads them as cyclonedds does and derives what
else must agree with them byte for byte: the IDL text (``python -m
skyflock.comms.layout`` prints it; ``tests/interop/skyflock.idl`` is that text
for other vendors), the codec's struct format and NumPy record, and the C
topic descriptor of :mod:`skyflock.comms.cvehicle`.

SwarmState batches what M VehicleState samples carry (a sequence of primitives
is packed in one call, where a sample costs a Python round of field-by-field
serialization): comms.codec.swarm_state builds one from whole-swarm arrays.

The module does not use ``from __future__ import annotations``: cyclonedds
resolves the field types from the evaluated annotations.
"""

from dataclasses import dataclass, field

import cyclonedds.idl.annotations as annotate
import cyclonedds.idl.types as t
from cyclonedds.idl import IdlStruct

from .layout import note

VEHICLE_STATE_TOPIC = "skyflock_vehicle_state"
FORMATION_CONFIG_TOPIC = "skyflock_formation_config"
LEADER_STATE_TOPIC = "skyflock_leader_state"
SWARM_STATE_TOPIC = "skyflock_swarm_state"


@dataclass
@annotate.final
class VehicleState(IdlStruct, typename="skyflock::VehicleState"):
    """One vehicle's state (topic skyflock_vehicle_state), one instance per vehicle."""

    vehicle_id: t.int32 = field(metadata=note("0 = leader"))
    annotate.key("vehicle_id")
    seq: t.uint32 = field(metadata=note("per-writer sequence number, +1 per sample"))
    stamp: t.float64 = field(metadata=note(
        "sim time (lockstep) or wall-clock UNIX time (agents)", "s"))
    position: t.array[t.float64, 3] = field(metadata=note("world, z up", "m", "values"))
    velocity: t.array[t.float64, 3] = field(metadata=note("world", "m/s", "values"))
    acceleration: t.array[t.float64, 3] = field(metadata=note(
        "commanded acceleration of the position loop", "m/s^2", "values"))
    attitude: t.array[t.float64, 3] = field(metadata=note(
        "roll, pitch, yaw (ZYX)", "rad", "values"))
    rates: t.array[t.float64, 3] = field(metadata=note("body p, q, r", "rad/s", "values"))
    role: t.int8 = field(metadata=note("0 leader, 1 follower"))
    mode: t.int8 = field(metadata=note("0 track, 1 formation, 2 hold, 3 land"))


@dataclass
@annotate.final
class FormationConfig(IdlStruct, typename="skyflock::FormationConfig"):
    """The formation's shape and gains (topic skyflock_formation_config), from the leader."""

    leader_id: t.int32 = field(metadata=note("the leader's vehicle id"))
    annotate.key("leader_id")
    radius: t.float64 = field(metadata=note("r, distance from the leader", "m"))
    spacing: t.float64 = field(metadata=note("L, minimum follower separation", "m"))
    center_gain: t.float64 = field(metadata=note("K_c", "1/s^2"))
    repulsion_gain: t.float64 = field(metadata=note("K_a", "1/s^2"))
    damping: t.float64 = field(metadata=note("b", "1/s"))
    damping_mode: str = field(metadata=note('"absolute" | "relative"'))
    plane: str = field(metadata=note('"horizontal" | "3d"'))
    altitude_offset: t.float64 = field(metadata=note(
        "follower altitude minus leader altitude", "m"))
    shape: str = field(metadata=note('"ring"'))


@dataclass
@annotate.final
class LeaderState(IdlStruct, typename="skyflock::LeaderState"):
    """The leader's state (topic skyflock_leader_state, EXCLUSIVE ownership)."""

    swarm_id: t.int32 = field(metadata=note(
        "one instance per swarm: the leader and backups compete for it"))
    annotate.key("swarm_id")
    strength: t.int32 = field(metadata=note("the writer's ownership strength (leader highest)"))
    state: VehicleState = field(metadata=note(
        "the writer's state; role 0: leading, 1: standing by"))


@dataclass
@annotate.final
class SwarmState(IdlStruct, typename="skyflock::SwarmState"):
    """M vehicles in one sample (topic skyflock_swarm_state), vehicle after vehicle."""

    swarm_id: t.int32 = field(metadata=note("one instance per publishing swarm (or process)"))
    annotate.key("swarm_id")
    seq: t.uint32 = field(metadata=note("+1 per sample and writer"))
    stamp: t.float64 = field(metadata=note("one stamp for all M vehicles", "s"))
    vehicle_id: t.sequence[t.int32] = field(metadata=note("M ids"))
    position: t.sequence[t.float64] = field(metadata=note("3 M: x, y, z of each vehicle", "m"))
    velocity: t.sequence[t.float64] = field(metadata=note("3 M", "m/s"))
    acceleration: t.sequence[t.float64] = field(metadata=note("3 M", "m/s^2"))
    attitude: t.sequence[t.float64] = field(metadata=note("3 M", "rad"))
    rates: t.sequence[t.float64] = field(metadata=note("3 M", "rad/s"))
    role: t.sequence[t.int8] = field(metadata=note("M"))
    mode: t.sequence[t.int8] = field(metadata=note("M"))


#: Every wire type, in IDL declaration order (a nested type before its users).
WIRE_TYPES = (VehicleState, FormationConfig, LeaderState, SwarmState)
