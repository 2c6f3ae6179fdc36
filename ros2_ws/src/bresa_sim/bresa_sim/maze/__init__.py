"""The contact-rich maze exploration task (Sec. IV-A.2, IV-B.2) in MuJoCo."""
from bresa_sim.maze.env import MazeConfig, MazeEnv
from bresa_sim.maze.layout import MazeLayout
from bresa_sim.maze.physics import MazePhysics, SimulationError

__all__ = ["MazeConfig", "MazeEnv", "MazeLayout", "MazePhysics", "SimulationError"]
