"""skyflock: multi-UAV leader-follower formation control over DDS.

Quadrotor model (paper eq. 1-7), L1 adaptive rate control (eq. 9-25) and
potential-field formation (eq. 26-50), simulated as whole-swarm arrays.
"""

__version__ = "0.1.0"

__all__ = ["__version__"]
