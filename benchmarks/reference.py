"""The NumPy oracle of the test suite (``tests/oracle``): the same-run baseline of the
simulation rows and the laws the design probes sweep."""

from __future__ import annotations

import sys
from pathlib import Path

TESTS = str(Path(__file__).resolve().parents[1] / "tests")
if TESTS not in sys.path:
    sys.path.insert(0, TESTS)

from oracle import cascade, dynamics, stepper  # noqa: E402  (importable once TESTS is on the path)
from oracle.allocation import allocate  # noqa: E402  (as above)
from oracle.engine import simulate as simulate_reference  # noqa: E402  (as above)

__all__ = ["allocate", "cascade", "dynamics", "simulate_reference", "stepper"]
