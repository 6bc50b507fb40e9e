"""RotorPy 3.0 on one vehicle at the same physics rate (1 kHz), through its ``Environment.run``.

Its default multirotor (Crazyflie parameters), SE3 controller and a hover
trajectory: the figure is vehicle-steps per second of wall time, the unit the
simulation rows use. Needs the optional ``bench`` extra (``pip install -e '.[bench]'``).
"""

from __future__ import annotations

import time

RATE = 1000.0  # [Hz] the physics rate of skyflock's paper scenarios


def rotorpy_steps_per_s(duration: float) -> tuple[float, dict]:
    """Vehicle-steps/s of RotorPy at ``RATE`` over ``duration`` simulated seconds."""
    from rotorpy.controllers.quadrotor_control import SE3Control
    from rotorpy.environments import Environment
    from rotorpy.trajectories.hover_traj import HoverTraj
    from rotorpy.vehicles.crazyflie_params import quad_params
    from rotorpy.vehicles.multirotor import Multirotor

    env = Environment(vehicle=Multirotor(quad_params), controller=SE3Control(quad_params),
                      trajectory=HoverTraj(), sim_rate=RATE)
    t = time.perf_counter()
    env.run(t_final=duration, plot=False, animate_bool=False, verbose=False)
    wall = time.perf_counter() - t
    steps = duration * RATE
    return steps / wall, {"duration": duration, "rate": RATE, "wall": wall,
                          "real_time_factor": duration / wall}


def available() -> str | None:
    """None if RotorPy imports, else why not."""
    try:
        import rotorpy  # noqa: F401
    except ImportError as exc:
        return f"RotorPy not installed ({exc.name}); pip install -e '.[bench]'"
    return None
