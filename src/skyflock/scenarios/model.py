"""The scenario: every parameter of a run, as frozen dataclasses.

Section and key names are the TOML file's: ``[formation] radius = 3`` is
``scenario.formation.radius``. A resolved scenario (defaults filled in,
overrides applied) is written into each run's ``metrics.json`` under
``scenario`` with the same names, so a run can be repeated from its output.
"""

from __future__ import annotations

import math
from dataclasses import asdict, dataclass, field
from typing import Any

from ..comms.qos import QosProfile
from ..control.cascade import CascadeParams
from ..control.l1 import L1Params
from ..control.pid import PidParams
from ..dynamics.battery import BatteryParams
from ..dynamics.energy import EnergyParams
from ..dynamics.motors import MotorFault, MotorParams
from ..dynamics.params import QuadrotorParams
from ..dynamics.sensors import SensorParams
from ..dynamics.wind import WindParams
from ..formation.potentials import FormationParams


@dataclass(frozen=True)
class PhysicsParams:
    rate: float = 1000.0  # physics and inner-loop (attitude, L1) rate [Hz]
    # threads stepping the vehicles between outer ticks in a whole-swarm run (the same states
    # whatever the number): 0 = every core for a swarm of sim.plugins.THREADS_FROM vehicles
    # or more (one thread below), 1 = one thread, N = N threads (at most the cores)
    threads: int = 0


@dataclass(frozen=True)
class ControlParams(CascadeParams):
    # "l1" (paper), "baseline" (non-adaptive), "pid" (PX4 form) or a user's law,
    # "package.module:Name" (control/contracts.py), with its parameters in [rate_params]
    rate_controller: str = "l1"
    # "pd" (the PD loop, kp and kd above) or a user's "package.module:Name"
    # (control/contracts.py: PositionLaw), with its parameters in [position_params]
    position_controller: str = "pd"
    outer_rate: float = 100.0  # position loop / formation law rate [Hz]


@dataclass(frozen=True)
class LeaderParams:
    # hover | line | circle | semicircle | waypoints | goal (the newest ROS 2 goal: [ros2])
    trajectory: str = "hover"
    start: tuple[float, float, float] = (0.0, 0.0, 5.0)  # hover point, line start [m]
    velocity: tuple[float, float, float] = (1.0, 0.0, 0.0)  # line velocity [m/s]
    center: tuple[float, float, float] = (0.0, 0.0, 5.0)  # circle/semicircle centre [m]
    radius: float = 10.0  # circle/semicircle radius [m]
    period: float = 60.0  # circle period [s]
    travel_time: float = 30.0  # semicircle duration [s]
    start_angle_deg: float = 180.0  # circle/semicircle start angle [deg]
    direction: str = "cw"  # semicircle sense: cw | ccw
    start_time: float = 0.0  # hold the start point until then [s]
    ramp: float = 2.0  # line/circle speed-up time; goal: time to move to a new goal [s]
    waypoints: tuple[tuple[float, float, float, float], ...] = ()  # (t, x, y, z) rows
    yaw_deg: float = 0.0  # heading held by every vehicle [deg]


@dataclass(frozen=True)
class InitialParams:
    layout: str = "ring"  # ring | random
    # distance of the followers from the leader at t = 0 [m]; unset in a scenario: 6, or the
    # smallest start that fits the swarm 1.2 L apart (scenarios.start.fit_start)
    radius: float = 6.0
    jitter: float = 0.3  # random offset of each start point (seeded) [m]


@dataclass(frozen=True)
class UncertaintyParams:
    # true inertia = (1 + inertia) * model inertia [-]: 0.4 = 40 % heavier than modelled
    # (paper Fig. 7), 1.0 = twice (Fig. 8); from -0.9 (a vehicle lighter than modelled) to 10
    inertia: float = 0.0
    torque: tuple[float, float, float] = (0.0, 0.0, 0.0)  # unmodelled body torque [N m]


@dataclass(frozen=True)
class DdsParams:
    qos: str = "qos2"  # qos1 | qos2 (Table 2) | custom (the [qos] section)
    domain_id: int = 0  # DDS domain; runs are also isolated by a discovery tag of their own
    tick_timeout: float = 0.05  # [s] wall time a lockstep tick waits for samples in flight
    interface: str = "lo"  # network interface; anything but lo leaves this machine
    config_file: str = ""  # a complete Cyclone DDS XML configuration to use instead
    xmit_loss: float = 0.0  # fraction of outgoing packets Cyclone drops (XmitLossiness test option)
    position_bound: float = 1e4  # [m] samples beyond are rejected
    speed_bound: float = 100.0  # [m/s] samples beyond are rejected
    future_tolerance: float = 0.5  # [s] samples stamped further ahead are rejected
    security: str = "none"  # none | dds-security (OMG DDS Security 1.1; needs 'make secure-setup')
    pki_dir: str = ""  # with dds-security: the folder 'skyflock pki init' wrote
    # agents: staggered (vehicle k ticks k/N of a period late) | aligned | snapshot (aligned,
    # and each follower reads snapshot_delay after the tick: every vehicle's state of it)
    tick_phase: str = "staggered"
    snapshot_delay: float = 0.003  # [s] with tick_phase = "snapshot": the tick to the read
    # agents: all (every follower reads every vehicle) | cells (the leader and the vehicles
    # in the grid cells around its own: DDS partitions, comms/cells.py)
    neighbourhood: str = "all"
    # agents: compiled (the whole tick in one compiled loop where the scenario allows it,
    # distributed/flight.py) | python (tick by tick in Python)
    agent_loop: str = "compiled"
    # agents: the leader's process's nice value (-20..19; 0: as started). Its samples reach
    # every follower, so a late leader tick is a missed deadline at all of them; below 0
    # needs root or RLIMIT_NICE (distributed/priority.py)
    leader_nice: int = 0


@dataclass(frozen=True)
class FailsafeParams:
    timeout: float = 0.2  # [s] leader data older than this -> failsafe
    action: str = "hold"  # hold (position, current altitude) | land
    land_speed: float = 0.5  # [m/s] descent rate of "land"


@dataclass(frozen=True)
class FaultParams:
    leader_silent: tuple[float, ...] = ()  # [start, end) [s]: the leader publishes nothing
    delay: float = 0.0  # [s] every received sample is held this long before use
    jitter: float = 0.0  # [s] plus a seeded uniform random extra in [0, jitter)
    # [[faults.motor]] tables: motor `motor` (0-3) of vehicle `vehicle` gives `effectiveness`
    # (0 failed .. 1 healthy) of its force from time `at` [s] (dynamics/motors.py)
    motor: tuple[MotorFault, ...] = ()


@dataclass(frozen=True)
class FailoverParams:
    """Backup leaders (distributed runs): followers that can take the leader's role."""

    backups: tuple[int, ...] = ()  # follower ids, strongest first; () = no failover
    lease: float = 0.25  # [s] liveliness lease of the leader-state writers: death -> switch
    rejoin: float = math.inf  # [s] inf: a new leader flies the leader's trajectory shifted to
    #                           where it took over; finite: it moves onto the path itself in
    #                           that time (minimum jerk); see docs/faults.md for the trade-off


@dataclass(frozen=True)
class OutputParams:
    record_rate: float = 100.0  # time-series sampling rate [Hz]; must divide physics.rate
    # auto (csv, or parquet above scenarios.loader.AUTO_PARQUET_ROWS rows when pyarrow is
    # installed; made one of the two when the scenario is loaded) | csv (timeseries.csv) |
    # parquet (timeseries.parquet, the parquet extra) | none (metrics and figures only)
    timeseries: str = "auto"
    # run.mcap: the time series as ROS 2 messages (Foxglove, PlotJuggler); not written with
    # timeseries = "none" (docs/mcap.md)
    mcap: bool = True
    # [Hz] run.mcap's per-vehicle topics and metrics (markers at most 10 Hz); must divide
    # record_rate; a rate above record_rate writes every sample
    mcap_rate: float = 10.0

    def mcap_every(self) -> int:
        """run.mcap's per-vehicle topics take every this many records."""
        return max(1, round(self.record_rate / self.mcap_rate))


@dataclass(frozen=True)
class GroundParams:
    """The ground plane: a vehicle below it has crashed and the run ends there."""

    enabled: bool = True
    height: float = 0.0  # z of the ground plane [m] (world frame, z up)


@dataclass(frozen=True)
class Ros2Params:
    """The ROS 2 bridge (docs/ros2.md): states out as ROS 2 topics, leader goals in."""

    enabled: bool = False
    namespace: str = "skyflock"  # topics /<namespace>/uav_K/odom, ...
    domain_id: int = -1  # DDS domain of the ROS 2 topics; -1: the run's dds.domain_id
    frame_id: str = "world"  # header.frame_id of every message (world frame, z up)
    rate: float = 100.0  # [Hz] odometry and pose; must divide control.outer_rate
    # skyflock run: fly at the wall clock's pace (1 s of simulated time per second), as a
    # ROS 2 node or RViz would watch it; false: as fast as the machine goes (agents always
    # fly in real time)
    realtime: bool = False

    def domain(self, run_domain: int) -> int:
        """The DDS domain of the ROS 2 topics in a run on ``run_domain``."""
        return run_domain if self.domain_id < 0 else self.domain_id

    def shares_domain(self, run_domain: int) -> bool:
        """The bridge is on ``run_domain``: the run's participants go without a discovery tag
        (a ROS 2 node knows none)."""
        return self.enabled and self.domain(run_domain) == run_domain


@dataclass(frozen=True)
class Scenario:
    """A complete, validated description of one run."""

    name: str = "custom"
    description: str = ""
    followers: int = 3
    duration: float = 30.0  # [s]
    seed: int = 0
    transport: str = "ideal"  # ideal (direct, paper Fig. 3) | dds (Cyclone DDS)
    compare: tuple[str, ...] = ()  # extra runs for comparison: "baseline", "pid", "nominal"
    vehicle: QuadrotorParams = field(default_factory=QuadrotorParams)
    physics: PhysicsParams = field(default_factory=PhysicsParams)
    control: ControlParams = field(default_factory=ControlParams)
    l1: L1Params = field(default_factory=L1Params)
    pid: PidParams = field(default_factory=PidParams)
    rate_params: tuple[tuple[str, Any], ...] = ()  # a user rate controller's [rate_params]
    trajectory_params: tuple[tuple[str, Any], ...] = ()  # a user leader path's table
    formation_params: tuple[tuple[str, Any], ...] = ()  # a user formation law's table
    position_params: tuple[tuple[str, Any], ...] = ()  # a user position controller's table
    formation: FormationParams = field(default_factory=FormationParams)
    leader: LeaderParams = field(default_factory=LeaderParams)
    initial: InitialParams = field(default_factory=InitialParams)
    uncertainty: UncertaintyParams = field(default_factory=UncertaintyParams)
    dds: DdsParams = field(default_factory=DdsParams)
    qos: QosProfile = field(default_factory=QosProfile)
    failsafe: FailsafeParams = field(default_factory=FailsafeParams)
    faults: FaultParams = field(default_factory=FaultParams)
    failover: FailoverParams = field(default_factory=FailoverParams)
    output: OutputParams = field(default_factory=OutputParams)
    ground: GroundParams = field(default_factory=GroundParams)
    ros2: Ros2Params = field(default_factory=Ros2Params)
    # [wind]: mean [m/s] world frame; gusts none|light|moderate|severe (MIL-F-8785C) or
    # intensity [m/s] and length_scale [m] per axis (u, v, w); seed; min_airspeed [m/s]
    # (dynamics/wind.py, docs/realism.md)
    wind: WindParams = field(default_factory=WindParams)
    # [motors]: time_constant [s] of each rotor force's first-order lag, 0 = instantaneous
    # (dynamics/motors.py)
    motors: MotorParams = field(default_factory=MotorParams)
    # [sensors]: enabled (false: the controllers see the true state); source mocap | gnss;
    # source_rate [Hz]; position_noise [m], velocity_noise [m/s] (gnss), attitude_noise [rad]
    # (mocap: each angle, gnss: the compass yaw), -1 = the source's preset; imu_rate [Hz];
    # gyro_noise [rad/s/sqrt(Hz)], gyro_bias [rad/s], gyro_bias_walk [rad/s/sqrt(s)];
    # accel_noise [m/s^2/sqrt(Hz)], accel_bias [m/s^2], accel_bias_walk [m/s^2/sqrt(s)];
    # seed; attitude_time_constant [s] of the attitude filter (dynamics/sensors.py,
    # control/estimation.py, docs/realism.md)
    sensors: SensorParams = field(default_factory=SensorParams)
    # [energy]: enabled (false: no power, energy or battery); rotor_radius [m] (10-inch
    # propellers); figure_of_merit [-] (ideal / shaft power in hover); drive_efficiency [-]
    # (shaft / electrical power, motor and speed controller); air_density [kg/m^3]
    # (dynamics/energy.py, docs/realism.md)
    energy: EnergyParams = field(default_factory=EnergyParams)
    # [battery] (with energy.enabled): capacity_mah [mAh]; cells [-] in series (LiPo, 3.27 to
    # 4.20 V each); internal_resistance_ohm [ohm] of the pack; initial_soc [-] state of
    # charge at t = 0 (dynamics/battery.py)
    battery: BatteryParams = field(default_factory=BatteryParams)

    @property
    def vehicles(self) -> int:
        """Leader plus followers."""
        return self.followers + 1

    def to_dict(self) -> dict[str, Any]:
        """Nested plain dict with the TOML names (tuples become lists, inf becomes "inf")."""
        d = _plain(asdict(self))
        for name in FREE_TABLES:
            d[name] = {k: _plain(v) for k, v in getattr(self, name)}
        return d


FREE_TABLES = ("rate_params", "trajectory_params", "formation_params",
               "position_params")  # user laws' own tables


def _plain(v: Any) -> Any:
    if isinstance(v, float) and v == float("inf"):
        return "inf"  # JSON has no infinity; the loader reads "inf" back
    if isinstance(v, dict):
        return {k: _plain(x) for k, x in v.items()}
    if isinstance(v, (list, tuple)):
        return [_plain(x) for x in v]
    return v
