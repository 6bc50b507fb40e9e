"""Control role: cascade (position PD, attitude) and rate controllers (L1, baseline)."""

from .analysis import L1Analysis, analyse, g_l1_norm, lipschitz_bound
from .cascade import CascadeParams, position_pd, rate_reference, thrust_and_attitude
from .contracts import RateController
from .l1 import (
    BaselineRateController,
    BaselineState,
    L1Design,
    L1Params,
    L1RateController,
    L1State,
    design,
    lyapunov_value,
    true_sigma,
)

__all__ = [
    "BaselineRateController",
    "BaselineState",
    "CascadeParams",
    "L1Analysis",
    "L1Design",
    "L1Params",
    "L1RateController",
    "L1State",
    "RateController",
    "analyse",
    "design",
    "g_l1_norm",
    "lipschitz_bound",
    "lyapunov_value",
    "position_pd",
    "rate_reference",
    "thrust_and_attitude",
    "true_sigma",
]
