"""Control role: cascade (position PD, attitude), rate controllers (L1, baseline), failsafe."""

from .analysis import L1Analysis, analyse, g_l1_norm, lipschitz_bound
from .cascade import (
    CascadeGains,
    CascadeParams,
    attitude_error,
    cascade_gains,
    position_pd,
    rate_reference,
    thrust_attitude,
)
from .contracts import RateLaw
from .failsafe import FailsafeGains, failsafe_acceleration, failsafe_gains, guard_update
from .l1 import (
    BaselineGains,
    BaselineRateController,
    BaselineState,
    L1Design,
    L1Params,
    L1RateController,
    L1State,
    baseline_gains,
    baseline_update,
    design,
    l1_update,
    lyapunov_value,
    true_sigma,
)
from .modes import Mode, Role

__all__ = [
    "BaselineGains",
    "BaselineRateController",
    "BaselineState",
    "CascadeGains",
    "CascadeParams",
    "FailsafeGains",
    "L1Analysis",
    "L1Design",
    "L1Params",
    "L1RateController",
    "L1State",
    "Mode",
    "RateLaw",
    "Role",
    "analyse",
    "attitude_error",
    "baseline_gains",
    "baseline_update",
    "cascade_gains",
    "design",
    "failsafe_acceleration",
    "failsafe_gains",
    "g_l1_norm",
    "guard_update",
    "l1_update",
    "lipschitz_bound",
    "lyapunov_value",
    "position_pd",
    "rate_reference",
    "thrust_attitude",
    "true_sigma",
]
