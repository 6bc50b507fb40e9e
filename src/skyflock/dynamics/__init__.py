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
    hover_state,
    mix,
    mixer_matrix,
    model,
    rk4_step,
    swarm_derivative,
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
    "hover_state",
    "mix",
    "mixer_matrix",
    "model",
    "rk4_step",
    "swarm_derivative",
]
