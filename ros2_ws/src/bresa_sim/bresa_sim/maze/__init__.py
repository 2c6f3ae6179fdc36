"""The contact-rich maze exploration task (Sec. IV-A.2, IV-B.2) in MuJoCo.

The names below import on first use, so that ``bresa_sim.maze.layout`` (the maze as YAML and geometry)
loads without MuJoCo, e.g. in the launcher, which derives the controller's goal and homing from it.
"""

from importlib import import_module

_MODULES = {
    "MazeConfig": "env",
    "MazeEnv": "env",
    "MazeLayout": "layout",
    "MazePhysics": "physics",
    "SimulationError": "physics",
}
__all__ = list(_MODULES)


def __getattr__(name: str):
    if name in _MODULES:
        return getattr(import_module(f"bresa_sim.maze.{_MODULES[name]}"), name)
    raise AttributeError(f"module 'bresa_sim.maze' has no attribute {name!r}")
