"""The wire types, as IDL structs (XCDR1-compatible: ``@final``, keyed).

Equivalent IDL, which any DDS vendor's tools accept::

    module skyflock {
      @final struct VehicleState {
        @key int32 vehicle_id;     // 0 = leader
        uint32 seq;                // per-writer sequence number, +1 per sample
        double stamp;              // [s] sim time (lockstep) or wall-clock UNIX time (agents)
        double position[3];        // [m] world, z up
        double velocity[3];        // [m/s] world
        double acceleration[3];    // [m/s^2] commanded acceleration of the position loop
        double attitude[3];        // [rad] roll, pitch, yaw (ZYX)
        double rates[3];           // [rad/s] body p, q, r
        int8 role;                 // 0 leader, 1 follower
        int8 mode;                 // 0 track, 1 formation, 2 hold, 3 land
      };
      @final struct FormationConfig {
        @key int32 leader_id;
        double radius;             // r [m]
        double spacing;            // L [m]
        double center_gain;        // K_c [1/s^2]
        double repulsion_gain;     // K_a [1/s^2]
        double damping;            // b [1/s]
        string damping_mode;       // "absolute" | "relative"
        string plane;              // "horizontal" | "3d"
        double altitude_offset;    // [m]
        string shape;              // "ring"
      };
      @final struct LeaderState {  // topic skyflock_leader_state, EXCLUSIVE ownership
        @key int32 swarm_id;       // one instance per swarm: the leader and backups compete for it
        int32 strength;            // the writer's ownership strength (leader highest)
        VehicleState state;        // the writer's state; role 0: leading, 1: standing by
      };
      @final struct SwarmState {   // topic skyflock_swarm_state: M vehicles in one sample
        @key int32 swarm_id;       // one instance per publishing swarm (or process)
        uint32 seq;                // +1 per sample and writer
        double stamp;              // [s] one stamp for all M vehicles
        sequence<int32> vehicle_id;     // M ids
        sequence<double> position;      // 3 M [m], vehicle after vehicle (x, y, z)
        sequence<double> velocity;      // 3 M [m/s]
        sequence<double> acceleration;  // 3 M [m/s^2]
        sequence<double> attitude;      // 3 M [rad]
        sequence<double> rates;         // 3 M [rad/s]
        sequence<int8> role;            // M
        sequence<int8> mode;            // M
      };
    };

SwarmState batches what M VehicleState samples carry (a sequence of primitives
is packed in one call, where a sample costs a Python round of field-by-field
serialization): comms.codec.swarm_state builds one from whole-swarm arrays.

The module does not use ``from __future__ import annotations``: cyclonedds
resolves the field types from the evaluated annotations.
"""

from dataclasses import dataclass

import cyclonedds.idl.annotations as annotate
import cyclonedds.idl.types as t
from cyclonedds.idl import IdlStruct

VEHICLE_STATE_TOPIC = "skyflock_vehicle_state"
FORMATION_CONFIG_TOPIC = "skyflock_formation_config"
LEADER_STATE_TOPIC = "skyflock_leader_state"
SWARM_STATE_TOPIC = "skyflock_swarm_state"


@dataclass
@annotate.final
class VehicleState(IdlStruct, typename="skyflock::VehicleState"):
    vehicle_id: t.int32
    annotate.key("vehicle_id")
    seq: t.uint32
    stamp: t.float64
    position: t.array[t.float64, 3]
    velocity: t.array[t.float64, 3]
    acceleration: t.array[t.float64, 3]
    attitude: t.array[t.float64, 3]
    rates: t.array[t.float64, 3]
    role: t.int8
    mode: t.int8


@dataclass
@annotate.final
class FormationConfig(IdlStruct, typename="skyflock::FormationConfig"):
    leader_id: t.int32
    annotate.key("leader_id")
    radius: t.float64
    spacing: t.float64
    center_gain: t.float64
    repulsion_gain: t.float64
    damping: t.float64
    damping_mode: str
    plane: str
    altitude_offset: t.float64
    shape: str


@dataclass
@annotate.final
class LeaderState(IdlStruct, typename="skyflock::LeaderState"):
    swarm_id: t.int32
    annotate.key("swarm_id")
    strength: t.int32
    state: VehicleState


@dataclass
@annotate.final
class SwarmState(IdlStruct, typename="skyflock::SwarmState"):
    swarm_id: t.int32
    annotate.key("swarm_id")
    seq: t.uint32
    stamp: t.float64
    vehicle_id: t.sequence[t.int32]
    position: t.sequence[t.float64]
    velocity: t.sequence[t.float64]
    acceleration: t.sequence[t.float64]
    attitude: t.sequence[t.float64]
    rates: t.sequence[t.float64]
    role: t.sequence[t.int8]
    mode: t.sequence[t.int8]
