"""Vehicle dynamics: the paper's quadrotor, eq. (1)-(7)."""

from .params import QuadrotorParams
from .quadrotor import (
    EULER,
    POS,
    RATES,
    STATE_DIM,
    VEL,
    RotorInputs,
    derivative,
    hover_state,
    mix,
    mixer_matrix,
    motor_speeds,
    rk4_step,
    saturate,
    unmix,
)

__all__ = [
    "EULER",
    "POS",
    "RATES",
    "STATE_DIM",
    "VEL",
    "QuadrotorParams",
    "RotorInputs",
    "derivative",
    "hover_state",
    "mix",
    "mixer_matrix",
    "motor_speeds",
    "rk4_step",
    "saturate",
    "unmix",
]
