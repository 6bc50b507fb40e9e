"""Vehicle dynamics: the paper's quadrotor, eq. (1)-(7)."""

from .params import QuadrotorParams
from .quadrotor import (
    EULER,
    POS,
    RATES,
    STATE_DIM,
    VEL,
    QuadrotorModel,
    derivative,
    derivative_at,
    euler_trig,
    hover_state,
    mix,
    mixer_matrix,
    model,
    rk4_step,
    swarm_derivative,
    turned_trig,
)

__all__ = [
    "EULER",
    "POS",
    "RATES",
    "STATE_DIM",
    "VEL",
    "QuadrotorModel",
    "QuadrotorParams",
    "derivative",
    "derivative_at",
    "euler_trig",
    "hover_state",
    "mix",
    "mixer_matrix",
    "model",
    "rk4_step",
    "swarm_derivative",
    "turned_trig",
]
