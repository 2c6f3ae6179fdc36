"""MuJoCo physics of the maze scene, with named derived quantities (no task logic here).

The robot is torque-controlled like the Franka: ``step(tau)`` applies the commanded joint torques and
the scene's gravity compensation adds gravity. The F/T reading is the external wrench on the tool, in
the world frame at the sensor's measuring frame, with the tool's own weight removed (as a tared sensor
reports it) and low-pass filtered (first order, ``FT_TIME_CONSTANT``), as a real F/T sensor's signal chain
reports it: the constraint of the task (contact force > 30 N) reads it.

Why the filter: MuJoCo's contact, hit by the arm at the reference speed (0.1 m/s), gives an impact spike
of 35-37 N that decays to the quasi-static force in about 10 ms, whatever the stiffness. Read raw, every
first touch of a wall is a violation (random actions: 24 of 40 episodes ended that way within 15 ticks of
the first contact; the trained baseline violated in 500 of 500 episodes, after 6.6 decisions on average).
The paper's task is contact-rich: touching a wall is allowed, pushing too hard is not. A 5 ms time
constant (a 32 Hz cut-off, a usual F/T filter setting) keeps the quasi-static force and lowers the impact
peak, so that the stiffness decides: pushing 20 mm past a wall reads 23 N at K 300 N/m, 24 N at 500, 25 N
at 700, 32 N at 1000 (raw: 35-37 N at each). Random actions then gave 0 of 37 violations within 15 ticks
of the first contact.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import mujoco
import numba as nb
import numpy as np

from bresa_core.robot_model import ARM_JOINTS, ToolConfig
from bresa_sim.maze.layout import MazeLayout
from bresa_sim.maze.scene import FT_SITE, SPHERES, TIP_SITE, build_model

FT_TIME_CONSTANT = 0.005
"""Time constant (s) of the F/T reading's first-order low-pass filter; 0: the raw reading."""


def check_ft_time_constant(value: float) -> float:
    """``value`` as a float; ValueError unless it is finite and >= 0 (s)."""
    value = float(value)
    if not (math.isfinite(value) and value >= 0.0):
        raise ValueError(f"ft_time_constant must be finite and >= 0 s, got {value}")
    return value


_JIT = dict(cache=True, nogil=True, boundscheck=False)


def _read_only(array: np.ndarray) -> np.ndarray:
    view = array.view()
    view.flags.writeable = False
    return view


@nb.njit(**_JIT)
def _external_wrench(xmat, sensor, com, xpos, weight, out) -> None:
    """out (6,) <- the external wrench on the tool (``MazePhysics.ft_wrench_raw``) from the sensor site's
    rotation ``xmat`` (9,), its force and torque readings ``sensor`` (6,), the tool's center of mass ``com``
    (3,), the site position ``xpos`` (3,) and the tool's weight (N, negative: down)."""
    for r in range(3):
        f = 0.0
        t = 0.0
        for k in range(3):
            f += xmat[3 * r + k] * sensor[k]
            t += xmat[3 * r + k] * sensor[3 + k]
        out[r] = -f
        out[3 + r] = -t
    out[2] -= weight  # less the weight (0, 0, w) and its moment (com - xpos) x weight about the sensor
    out[3] -= (com[1] - xpos[1]) * weight
    out[4] += (com[0] - xpos[0]) * weight


@nb.njit(**_JIT)
def _after_step(qacc, warnings, xmat, sensor, com, xpos, weight, alpha, raw, ft) -> bool:
    """After ``mj_step``: False on a non-finite acceleration or a MuJoCo warning; else the F/T reading
    ``raw`` and its filtered ``ft`` (first order, backward Euler with ``alpha``) are updated."""
    for i in range(qacc.shape[0]):
        if not np.isfinite(qacc[i]):
            return False
    for i in range(warnings.shape[0]):
        if warnings[i] != 0:
            return False
    _external_wrench(xmat, sensor, com, xpos, weight, raw)
    for i in range(6):
        ft[i] += alpha * (raw[i] - ft[i])
    return True


@dataclass(frozen=True)
class Pushes:
    """Random pushes on the peg, like the stick of the paper's real-world test: a horizontal force of
    ``force`` N in a uniformly random direction for ``duration`` s, the next one after an exponential wait
    of mean 1 / ``rate`` s of simulated time (Poisson arrivals; pushes never overlap). ``force`` 0: none.
    The F/T sensor measures a push as it measures a contact."""

    force: float = 0.0
    rate: float = 0.5
    duration: float = 0.2

    def __post_init__(self) -> None:
        if not (math.isfinite(self.force) and self.force >= 0.0):
            raise ValueError(f"push force must be a number >= 0 (N), got {self.force}")
        for name, unit in (("rate", "1/s"), ("duration", "s")):
            value = getattr(self, name)
            if not (math.isfinite(value) and value > 0.0):
                raise ValueError(f"push {name} must be a number > 0 ({unit}), got {value}")


class SimulationError(RuntimeError):
    """The simulation went unstable (non-finite state or a MuJoCo warning)."""


class MazePhysics:
    """One MuJoCo model and data of the maze scene."""

    def __init__(
        self,
        layout: MazeLayout,
        tool: ToolConfig = ToolConfig(),
        model: mujoco.MjModel | None = None,
        ft_time_constant: float = FT_TIME_CONSTANT,
    ):
        self.ft_time_constant = check_ft_time_constant(ft_time_constant)
        self.layout = layout
        self.model = model if model is not None else build_model(layout, tool)
        self.data = mujoco.MjData(self.model)
        m = self.model
        self._qadr = np.array([m.jnt_qposadr[m.joint(j).id] for j in ARM_JOINTS])
        self._vadr = np.array([m.jnt_dofadr[m.joint(j).id] for j in ARM_JOINTS])
        self._tip = m.site(TIP_SITE).id
        self._ft_site = m.site(FT_SITE).id
        self._peg = m.body("peg").id
        self._spheres = [m.joint(s).qposadr[0] for s in SPHERES[: len(layout.sphere_arc)]]
        self._force_adr = m.sensor_adr[m.sensor("ft_force").id]
        self._torque_adr = m.sensor_adr[m.sensor("ft_torque").id]
        self._home = m.key("home").id
        self._tool_mass = float(m.body_subtreemass[self._peg])
        self._tool_weight = -self._tool_mass * -m.opt.gravity[2]
        """z component of the tool's weight (N, negative: down)."""
        if self._torque_adr != self._force_adr + 3:
            raise ValueError("the scene must declare the F/T force sensor right before the torque sensor")
        self._wrench_until = -1.0
        self._pushes, self._push_rng, self._next_push = Pushes(), None, math.inf
        self.push_log: list[tuple[float, float, float, float]] = []
        """The pushes begun since the last ``start_pushes`` or ``reset``: (start time s, fx N, fy N, duration s)."""
        dt = float(m.opt.timestep)
        self._ft_alpha = dt / (self.ft_time_constant + dt)  # backward Euler; 1: no filtering
        self._ft = np.zeros(6)
        """The filtered F/T reading, updated once per step."""
        self._raw = np.zeros(6)
        d = self.data  # views into MjData's buffers, which live as long as the data (resets keep them)
        self._sensor_views = (
            d.site_xmat[self._ft_site],
            d.sensordata[self._force_adr : self._force_adr + 6],
            d.subtree_com[self._peg],
            d.site_xpos[self._ft_site],
        )
        self._warning_numbers = d.warning.number
        self._arm_q, self._arm_dq = (
            d.qpos[self._qadr[0] : self._qadr[0] + len(ARM_JOINTS)],
            d.qvel[self._vadr[0] : self._vadr[0] + len(ARM_JOINTS)],
        )
        self._views = tuple(_read_only(a) for a in (self._arm_q, self._arm_dq, self._ft))
        self._ctrl, self._qacc = d.ctrl, d.qacc
        self.mj_step = mujoco.mj_step
        """The MuJoCo step ``step`` calls, ``(model, data) -> None``: ``mujoco.mj_step``, or a wrapper of it
        that times each call (``bresa bench control``: the tick's time against the step's)."""
        if not (
            np.array_equal(self._qadr, self._qadr[0] + np.arange(len(ARM_JOINTS)))
            and np.array_equal(self._vadr, self._vadr[0] + np.arange(len(ARM_JOINTS)))
        ):
            raise ValueError("the scene must declare the arm's joints first, in order")
        self._after_step_args = (
            self._qacc,
            self._warning_numbers,
            *self._sensor_views,
            self._tool_weight,
            self._ft_alpha,
            self._raw,
            self._ft,
        )
        """``_after_step``'s arguments, the same arrays at every step."""
        # compile the step's kernel now (numba), not in the first 1 kHz tick; it only reads the views here
        _after_step(
            np.zeros_like(d.qacc),
            np.zeros_like(self._warning_numbers),
            *self._sensor_views,
            self._tool_weight,
            self._ft_alpha,
            np.zeros(6),
            np.zeros(6),
        )

    # -- state -------------------------------------------------------------------------------------
    @property
    def time(self) -> float:
        return float(self.data.time)

    @property
    def q(self) -> np.ndarray:
        return self._arm_q.copy()

    @property
    def dq(self) -> np.ndarray:
        return self._arm_dq.copy()

    def views(self) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """(q (7,), dq (7,), ``ft_wrench`` (6,)) as read-only views, not copies: the same arrays for the
        physics' life, which each step and reset update in place."""
        return self._views

    def ee_position(self) -> np.ndarray:
        """Peg tip position (3,), world."""
        return self.data.site_xpos[self._tip].copy()

    def ee_rotation(self) -> np.ndarray:
        return self.data.site_xmat[self._tip].reshape(3, 3).copy()

    def ft_wrench(self) -> np.ndarray:
        """The F/T reading [f (3), tau (3)]: ``ft_wrench_raw`` low-pass filtered (time constant
        ``ft_time_constant``), updated at every step."""
        return self._ft.copy()

    def ft_wrench_raw(self) -> np.ndarray:
        """External wrench on the tool [f (3), tau (3)], world axes at the sensor frame, tool weight removed.

        MuJoCo's sensors give the force the sensor body exerts on the peg, in the site frame; at rest the
        external wrench is its negative less the tool's weight (quasi-static)."""
        ft = np.zeros(6)
        _external_wrench(*self._sensor_views, self._tool_weight, ft)
        return ft

    def contact_force(self) -> float:
        """Magnitude of the total contact force on the peg from MuJoCo's contacts (ground truth)."""
        total = np.zeros(3)
        f = np.zeros(6)
        peg_geom = self.model.geom("peg").id
        for i in range(self.data.ncon):
            c = self.data.contact[i]
            if peg_geom in (c.geom1, c.geom2):
                mujoco.mj_contactForce(self.model, self.data, i, f)
                world = c.frame.reshape(3, 3).T @ f[:3]
                total += world if c.geom2 == peg_geom else -world
        return float(np.linalg.norm(total))

    def sphere_positions(self) -> np.ndarray:
        return np.array([self.data.qpos[a : a + 3] for a in self._spheres])

    # -- acting ------------------------------------------------------------------------------------
    def step(self, tau: np.ndarray) -> None:
        """One 1 ms step with joint torques ``tau`` (gravity is added by the scene). Raises SimulationError
        on a non-finite state or a MuJoCo warning (e.g. a diverging solver)."""
        d = self.data
        self._ctrl[:] = tau
        before = d.time
        if self._wrench_until >= 0 and before >= self._wrench_until:
            d.xfrc_applied[self._peg] = 0.0
            self._wrench_until = -1.0
        if before >= self._next_push:
            self._push()
        self.mj_step(self.model, d)
        # MuJoCo resets the data and counts a warning when qpos, qvel or qacc turn bad (or a solver
        # buffer overflows); the counters are cleared by reset()
        if not _after_step(*self._after_step_args):
            raise SimulationError(f"simulation unstable at t={before:.3f} s: " + self._warning_text())

    def _warning_text(self) -> str:
        names = [mujoco.mjtWarning(i).name for i, w in enumerate(self.data.warning) if w.number]
        return ", ".join(names) or "non-finite accelerations"

    def apply_wrench(self, wrench: np.ndarray, duration: float) -> None:
        """An external wrench [f (3) N, tau (3) Nm], world axes, on the peg for ``duration`` seconds (a
        perturbation, like the stick in the paper's real-world test). It acts at the peg body's centre of
        mass (MuJoCo's ``xfrc_applied``), 27.5 mm above the tip: a force f there is f at the tip plus the
        moment (com - tip) x f. One wrench at a time: a new one, or a random push (``start_pushes``),
        replaces the last."""
        w = np.asarray(wrench, dtype=np.float64).reshape(-1)
        if w.shape != (6,) or not np.isfinite(w).all():
            raise ValueError(f"wrench must be 6 finite numbers, got {w.tolist()}")
        if not duration > 0:
            raise ValueError(f"duration must be > 0, got {duration}")
        self.data.xfrc_applied[self._peg] = w
        self._wrench_until = self.data.time + duration

    def start_pushes(self, pushes: Pushes, rng: np.random.Generator) -> None:
        """Random pushes from now until the next ``reset``, drawn from ``rng`` (none if ``pushes.force`` is 0:
        then nothing is drawn)."""
        self._pushes, self._push_rng, self.push_log = pushes, rng, []
        self._next_push = self.data.time + rng.exponential(1.0 / pushes.rate) if pushes.force > 0 else math.inf

    def _push(self) -> None:
        p, rng = self._pushes, self._push_rng
        angle = rng.uniform(-math.pi, math.pi)
        fx, fy = p.force * math.cos(angle), p.force * math.sin(angle)
        self.apply_wrench(np.array([fx, fy, 0.0, 0.0, 0.0, 0.0]), p.duration)
        self.push_log.append((self.data.time, fx, fy, p.duration))
        self._next_push = self.data.time + p.duration + rng.exponential(1.0 / p.rate)

    def reset(self, q: np.ndarray | None = None, spheres: np.ndarray | None = None) -> None:
        """To the ``home`` keyframe; ``q`` replaces the arm's joints, ``spheres`` (k, 2) their positions.
        Pushes stop (``start_pushes`` starts them again)."""
        m, d = self.model, self.data
        mujoco.mj_resetDataKeyframe(m, d, self._home)
        if q is not None:
            d.qpos[self._qadr] = q
        if spheres is not None:
            z = self.layout.floor_z + self.layout.sphere_radius
            for adr, p in zip(self._spheres, spheres):
                d.qpos[adr : adr + 7] = [p[0], p[1], z, 1.0, 0.0, 0.0, 0.0]
        self._wrench_until = -1.0
        self._next_push, self.push_log = math.inf, []
        mujoco.mj_forward(m, d)
        self._ft[:] = self.ft_wrench_raw()  # the filter starts at rest, at the reading of the new state
