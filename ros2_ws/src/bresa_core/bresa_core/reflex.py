"""The reflex check (Algorithm 1, lines 9-13): the safety critic scores each minor action before it runs."""

from __future__ import annotations

from dataclasses import dataclass
from typing import Callable

import numpy as np

RiskFn = Callable[[np.ndarray, np.ndarray], float]
"""Q_risk(s_hat, a_hat) -> risk in [0, 1], in the environment's units."""


def too_risky(risk: float, eps_safe: float) -> bool:
    """risk > eps_safe (Eq. 1, Algorithm 1 line 10), and a risk that is not a number (the critic on a
    non-finite state, or a broken critic) counts as too risky: on the robot the check fails safe."""
    return not risk <= eps_safe


@dataclass(frozen=True)
class Reflex:
    """Fires when the risk of the next minor action exceeds ``eps_safe``."""

    risk: RiskFn
    """The safety critic, Q_risk(s_hat, a_hat)."""
    eps_safe: float
    """Safety threshold eps_safe (Sec. III-B)."""

    def __post_init__(self) -> None:
        if not 0.0 <= self.eps_safe <= 1.0:
            raise ValueError(f"eps_safe must be in [0, 1], got {self.eps_safe}")

    def check(self, state: np.ndarray, minor_action: np.ndarray) -> tuple[bool, float]:
        """(fires, risk) for executing ``minor_action`` in ``state`` (``too_risky``: a NaN risk fires)."""
        risk = float(self.risk(state, minor_action))
        return not risk <= self.eps_safe, risk  # too_risky(risk, eps_safe), at every tick without the call
