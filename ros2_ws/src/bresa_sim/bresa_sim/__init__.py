"""Bresa's simulated CMDP tasks: 2-D navigation (Sec. IV-A.1) and the MuJoCo maze (Sec. IV-A.2).

Importing the package registers them with Gymnasium as ``Bresa/Nav-v0`` and ``Bresa/Maze-v0``
(``bresa_sim.gym_registration``)."""

from bresa_sim.gym_registration import register_envs

register_envs()
