"""The 2-D navigation task (Sec. IV-A.1, IV-B.1)."""

from bresa_sim.nav.env import NavConfig, NavEnv
from bresa_sim.nav.layout import Layout

__all__ = ["Layout", "NavConfig", "NavEnv"]
