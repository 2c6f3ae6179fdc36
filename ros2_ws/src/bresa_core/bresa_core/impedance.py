"""Cartesian variable-impedance control of the peg tip (Sec. III-D, Eq. 2; gains of Sec. IV-B.2).

    w   = K x~ + D x~dot,       x~ = [p_d - p, log3(R_d R^T)],   x~dot = [v_d - v, -omega]
    tau = J^T w + N^T (k_ns (q_posture - q) - d_ns dq) + C(q, dq) dq

All Cartesian quantities are in the world frame (``LOCAL_WORLD_ALIGNED``: the peg tip's origin, world
axes). Gravity is left to the robot (the Franka driver) or the simulation: the Pinocchio model of
``robot_model.load_pinocchio()`` has zero gravity, so ``nonLinearEffects`` is the Coriolis term alone.
The damping D follows the Cartesian inertia Lambda by Ott's double diagonalization, so every mode is
damped with ratio ``zeta``. Pinocchio for the kinematics and dynamics, then one compiled (numba) call for
the law itself (``impedance_kernels``); no ROS. ``CartesianImpedance`` runs at 1 kHz.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np
import pinocchio as pin

from bresa_core.impedance_kernels import (
    AT_E,
    AT_EDOT,
    AT_G,
    AT_TAU,
    AT_W,
    N,
    forward_tick,
    impedance_torque,
    saturate_into,
    state_size,
    state_views,
    trajectory_torque,
)
from bresa_core.robot_model import HOME_POSTURE, TORQUE_LIMITS, TORQUE_RATE_LIMIT
from bresa_core.stiffness import ROUNDOFF, cartesian_stiffness, symmetric_psd
from bresa_core.trajectory import LinearTrajectory

_ZERO3 = np.zeros(3)
_WORLD_ALIGNED = pin.LOCAL_WORLD_ALIGNED
_REGULARIZATION = 1e-11
"""Added to the diagonal of J M^-1 J^T (far below ``inverse_inertia_floor``) so that its Cholesky factor
exists even at an exact singularity, where the floored path then takes over."""


def saturate_torque(tau, tau_prev, limits=TORQUE_LIMITS, max_delta: float = TORQUE_RATE_LIMIT * 0.001) -> np.ndarray:
    """tau rate-limited to tau_prev +/- max_delta (Nm per tick; 1 Nm at 1 kHz), then clipped to +/- limits.

    Shapes (n,). NaN propagates: the caller checks the state and the command for finiteness. The same
    code saturates the law's torque inside its compiled tick."""
    tau, limits = np.array(tau, dtype=float).reshape(-1), np.array(limits, dtype=float).reshape(-1)
    tau_prev = np.array(tau_prev, dtype=float).reshape(-1)
    if not tau.shape == tau_prev.shape == limits.shape:
        raise ValueError(
            f"tau, tau_prev and limits must have one shape, got {tau.shape}, {tau_prev.shape}, {limits.shape}"
        )
    out = np.empty_like(tau)
    saturate_into(tau, tau_prev, -limits, limits, np.full(tau.shape, float(max_delta)), out)
    return out


def _float_tuple(
    config: object, name: str, length: int | None = None, minimum: float = 0.0, strict: bool = False
) -> None:
    values = tuple(float(v) for v in np.asarray(getattr(config, name), dtype=float).reshape(-1))
    if length is not None and len(values) != length:
        raise ValueError(f"{name} must have {length} values, got {len(values)}")
    if not all(math.isfinite(v) and (v > minimum if strict else v >= minimum) for v in values):
        raise ValueError(f"{name} must be finite and {'>' if strict else '>='} {minimum}, got {values}")
    object.__setattr__(config, name, values)


@dataclass(frozen=True)
class ImpedanceConfig:
    """The fixed gains and limits of the impedance law; K1, K2 come with each target (the action)."""

    Kz: float = 750.0
    """Translational stiffness along world z (N/m), Sec. IV-B.2."""
    Kr: tuple[float, float, float] = (100.0, 100.0, 0.0)
    """Rotational stiffness about world x, y, z (Nm/rad), Sec. IV-B.2: K_r = diag(100, 100, 0)."""
    zeta: float = 1.0
    """Damping ratio of every Cartesian mode (double diagonalization); 1 = critical."""
    nullspace_stiffness: float = 10.0
    """k_ns (Nm/rad) of the posture task in the nullspace; its damping is 2 sqrt(k_ns)."""
    posture: tuple[float, ...] = tuple(float(v) for v in HOME_POSTURE)
    """Nullspace posture q_posture (rad), the SRDF ``default`` state."""
    dt: float = 0.001
    """Control period (s): 1 kHz."""
    torque_limits: tuple[float, ...] = tuple(float(v) for v in TORQUE_LIMITS)
    """|tau_i| limits (Nm), Franka: 87 x 4, 12 x 3."""
    torque_rate_limit: float = TORQUE_RATE_LIMIT
    """|dtau_i/dt| limit (Nm/s), Franka: 1000, i.e. 1 Nm per tick."""
    inverse_inertia_floor: float = 1e-3
    """Floor on the eigenvalues of Lambda^-1 = J M^-1 J^T (1/kg, 1/(kg m^2)): bounds Lambda at kinematic
    singularities (the floored path runs when trace(Lambda) > 1 / floor; Panda at home: trace 19)."""

    def __post_init__(self) -> None:
        for name in ("Kz", "zeta", "nullspace_stiffness"):
            value = float(getattr(self, name))
            if not (math.isfinite(value) and value >= 0.0):
                raise ValueError(f"{name} must be finite and >= 0, got {value}")
            object.__setattr__(self, name, value)
        for name in ("dt", "torque_rate_limit", "inverse_inertia_floor"):
            value = float(getattr(self, name))
            if not (math.isfinite(value) and value > 0.0):
                raise ValueError(f"{name} must be finite and > 0, got {value}")
            object.__setattr__(self, name, value)
        _float_tuple(self, "Kr", 3)
        _float_tuple(self, "posture", minimum=-math.inf)
        _float_tuple(self, "torque_limits", len(self.posture), strict=True)

    @property
    def nullspace_damping(self) -> float:
        """d_ns = 2 sqrt(k_ns) (Nm s/rad)."""
        return 2.0 * math.sqrt(self.nullspace_stiffness)

    @property
    def max_torque_delta(self) -> float:
        """Nm per tick."""
        return self.torque_rate_limit * self.dt

    def stiffness(self, direction_xy, K1: float, K2: float) -> np.ndarray:
        """K (6, 6) for a motion along ``direction_xy`` with this config's Kz and Kr."""
        return cartesian_stiffness(direction_xy, K1, K2, self.Kz, self.Kr)


def _frozen(array: np.ndarray) -> np.ndarray:
    array.flags.writeable = False
    return array


def _finite(name: str, value, shape: tuple[int, ...]) -> np.ndarray:
    array = np.array(value, dtype=float)  # a copy: the target owns its arrays
    if array.shape != shape or not np.isfinite(array).all():
        raise ValueError(f"{name} must be finite with shape {shape}, got {np.shape(value)}")
    return _frozen(array)


@dataclass(frozen=True, eq=False)
class ImpedanceTarget:
    """What the impedance law tracks; immutable (read-only arrays), swapped whole into the tick."""

    position: np.ndarray
    """p_d (3,), world frame (m): the trajectory's reference."""
    rotation: np.ndarray
    """R_d (3, 3), world frame: the fixed orientation target."""
    velocity: np.ndarray
    """v_d (3,), world frame (m/s): the trajectory's reference velocity."""
    stiffness: np.ndarray
    """K (6, 6), world frame, symmetric PSD ([N/m] block, then [Nm/rad] block)."""
    _twist: np.ndarray = field(init=False, repr=False)
    """[v_d, 0] (6,): the desired twist."""

    def __post_init__(self) -> None:
        object.__setattr__(self, "position", _finite("position", self.position, (3,)))
        rotation = _finite("rotation", self.rotation, (3, 3))
        if not np.allclose(rotation @ rotation.T, np.eye(3), atol=1e-6) or np.linalg.det(rotation) <= 0.0:
            raise ValueError("rotation must be a rotation matrix")
        object.__setattr__(self, "rotation", rotation)
        object.__setattr__(self, "velocity", _finite("velocity", self.velocity, (3,)))
        object.__setattr__(self, "stiffness", _frozen(symmetric_psd("stiffness", self.stiffness, 6).copy()))
        object.__setattr__(self, "_twist", _frozen(np.concatenate([self.velocity, _ZERO3])))

    def with_reference(self, position, velocity) -> "ImpedanceTarget":
        """The same target (rotation, stiffness) at a new reference: the per-tick update, checks shapes
        and finiteness only."""
        new = object.__new__(ImpedanceTarget)
        object.__setattr__(new, "position", _finite("position", position, (3,)))
        object.__setattr__(new, "rotation", self.rotation)
        object.__setattr__(new, "velocity", _finite("velocity", velocity, (3,)))
        object.__setattr__(new, "stiffness", self.stiffness)
        object.__setattr__(new, "_twist", _frozen(np.concatenate([new.velocity, _ZERO3])))
        return new

    def at_rest(self, position, stiffness: np.ndarray) -> "ImpedanceTarget":
        """This target's rotation at a new position, at rest (v_d = 0), with a new stiffness: an action's
        target. ``stiffness`` (6, 6) must come from ``cartesian_stiffness``, symmetric PSD by construction:
        it is symmetrized as a checked target's is (the same numbers) but not checked again (the check is
        half of a new target's cost, and the controller makes one at every action start and hold)."""
        new = object.__new__(ImpedanceTarget)
        object.__setattr__(new, "position", _finite("position", position, (3,)))
        object.__setattr__(new, "rotation", self.rotation)
        object.__setattr__(new, "velocity", _frozen(np.zeros(3)))
        if np.shape(stiffness) != (6, 6):
            raise ValueError(f"stiffness must have shape (6, 6), got {np.shape(stiffness)}")
        K = np.asarray(stiffness, dtype=float)
        object.__setattr__(new, "stiffness", _frozen(0.5 * (K + K.T)))
        object.__setattr__(new, "_twist", _frozen(np.zeros(6)))
        return new


class CartesianImpedance:
    """The impedance law of Eq. 2 on a Pinocchio model; ``forward(q, dq)`` then ``torque(target)`` per tick.

    The nullspace projector uses the dynamically consistent pseudo-inverse J^+ = M^-1 J^T Lambda, so
    N^T = I - J^T Lambda J M^-1 and the posture torque makes no task-space acceleration (J^+T tau_ns = 0).

    Double diagonalization per tick, without inverting Lambda^-1 = J M^-1 J^T: with its Cholesky factor
    Lambda^-1 = L L^T, the symmetric eigenproblem (L^T K L) V = V diag(s) (Jacobi) gives W = L^-T V, so that
    W W^T = Lambda and W diag(s) W^T = K, i.e. Q = W^T and K0 = diag(s) (the pencil K Lambda^-1 x = s x);
    then D = W diag(2 zeta sqrt(s)) W^T, the D of ``stiffness.damping_double_diagonalization``. The fast
    path is taken when trace(Lambda) = ||W||_F^2 <= 1 / ``inverse_inertia_floor`` (so no eigenvalue of
    Lambda^-1 is below the floor); otherwise (near kinematic singularities) Lambda^-1 is diagonalized, its
    eigenvalues are floored, and K is diagonalized in the factor L = U diag(a^-1/2) of the floored Lambda.
    Properties describe the last ``forward`` / ``torque`` and are fresh arrays.
    """

    def __init__(
        self, model: pin.Model, data: pin.Data, frame_id: int, config: ImpedanceConfig = ImpedanceConfig()
    ) -> None:
        """``model`` from ``robot_model.load_pinocchio()`` (zero gravity); the controller owns ``data``."""
        if len(config.posture) != model.nv or model.nq != model.nv:
            raise ValueError(f"posture has {len(config.posture)} joints, the model nq={model.nq}, nv={model.nv}")
        if not 0 <= frame_id < model.nframes:
            raise ValueError(f"frame_id {frame_id} is not a frame of the model")
        self.model, self.data, self.frame_id, self.config = model, data, frame_id, config
        k_ns = np.full(model.nv, config.nullspace_stiffness)
        self._gains = np.concatenate(
            [k_ns * np.array(config.posture), k_ns, np.full(model.nv, config.nullspace_damping)]
        )
        """k_ns q_posture, k_ns and d_ns per joint (``impedance_kernels.forward_tick``'s gains)."""
        self._four_zeta2 = 4.0 * config.zeta**2
        upper = np.array(config.torque_limits)
        self._consts = np.concatenate(
            [
                [_REGULARIZATION, 1.0 / config.inverse_inertia_floor, config.inverse_inertia_floor, ROUNDOFF],
                -upper,
                upper,
                np.full(model.nv, config.max_torque_delta),
            ]
        )
        """The kernel's constants: regularization, max trace(Lambda), floor on eig(Lambda^-1), roundoff, then
        the lower and upper torque limits and the rate limit per tick (``impedance_kernels.LIMITS``)."""
        self._K = self._K4 = None
        self._work = np.zeros(AT_TAU + model.nv)
        w = self._work  # views of the kernel's results (``AT_E``..``AT_TAU``)
        self._e, self._edot, self._g = w[AT_E : AT_E + N], w[AT_EDOT : AT_EDOT + N], w[AT_G : AT_G + N]
        self._W, self._tau = w[AT_W : AT_W + N * N].reshape(N, N), w[AT_TAU:]
        self._forward_work = np.zeros(2 * model.nv**2 + 3 * model.nv * N)
        self._tick = np.zeros(state_size(model.nv))
        """The tick's state: Pinocchio's results, q, dq, the forward terms and the reference, copied there by
        the kernels (one compiled type for any caller's arrays, read-only or views)."""
        (self._J, self._JMinv, self._tau0, self._c, _, _, self._p, self._R, self._twist, p_d, v_d) = state_views(
            self._tick, model.nv
        )
        self._reference = p_d, v_d
        """p_d, v_d of the tick, copied from the target or the trajectory."""
        self._out, self._tau_prev = np.zeros(model.nv), np.zeros(model.nv)
        self._no_state = np.zeros(0)
        self._near_singular = False
        self._has_state = self._has_torque = False

    def forward(
        self, q: np.ndarray, dq: np.ndarray, wrench: np.ndarray | None = None, state: np.ndarray | None = None
    ) -> None:
        """Kinematics, Jacobian, J M^-1, Coriolis and posture terms at (q (7,), dq (7,)); once per tick.
        With ``state`` (6 + len(wrench),): state <- [p, v, ``wrench``] of the peg tip (world frame), the
        controller's s_hat, in the same compiled call."""
        model, data, frame = self.model, self.data, self.frame_id
        pin.computeJointJacobians(model, data, q)  # includes forwardKinematics
        placement = pin.updateFramePlacement(model, data, frame)  # data.oMf[frame]
        J = pin.getFrameJacobian(model, data, frame, _WORLD_ALIGNED)
        pin.crba(model, data, q)  # M, upper triangle
        c = pin.nonLinearEffects(model, data, q, dq)  # zero-gravity model: C(q, dq) dq
        none = self._no_state
        forward_tick(
            J,
            data.M,
            c,
            placement.translation,
            placement.rotation,
            q,
            dq,
            none if wrench is None else wrench,
            self._gains,
            self._tick,
            self._forward_work,
            none if state is None else state,
        )
        self._has_state, self._has_torque = True, False

    def torque(
        self,
        target: ImpedanceTarget,
        tau_prev: np.ndarray | None = None,
        reference: tuple[np.ndarray, np.ndarray] | None = None,
    ) -> np.ndarray:
        """tau (7,) (Nm) toward ``target`` at the state of the last ``forward``; with ``tau_prev`` (the
        last command) rate-limited and clipped by ``saturate_torque``, without it the unsaturated law.
        ``reference`` = (position (3,), velocity (3,)) replaces the target's, unchecked: the per-tick
        reference of a trusted trajectory (``LinearTrajectory.reference``) without a new target object."""
        if not self._has_state:
            raise RuntimeError("call forward(q, dq) before torque()")
        K = target.stiffness
        if K is not self._K:  # targets of one action share their (read-only) stiffness
            self._K, self._K4 = K, self._four_zeta2 * K
        p_d, v_d = self._reference
        p_d[:], v_d[:] = (target.position, target.velocity) if reference is None else reference
        saturate = tau_prev is not None
        self._near_singular = impedance_torque(
            self._J,
            self._JMinv,
            self._tau0,
            self._c,
            self._p,
            self._R,
            self._twist,
            p_d,
            v_d,
            target.rotation,
            K,
            self._K4,
            self._tau_prev if tau_prev is None else tau_prev,
            self._consts,
            saturate,
            self._work,
            self._out,
        )
        self._has_torque = True
        return self._out.copy() if saturate else self._tau.copy()

    def trajectory_torque(
        self, target: ImpedanceTarget, tau_prev: np.ndarray, trajectory: LinearTrajectory, k: int
    ) -> np.ndarray:
        """``torque(target, tau_prev, trajectory.reference(k))``, the same numbers in one compiled call:
        the trajectory controller's tick."""
        if not self._has_state:
            raise RuntimeError("call forward(q, dq) before torque()")
        K = target.stiffness
        if K is not self._K:
            self._K, self._K4 = K, self._four_zeta2 * K
        self._near_singular = trajectory_torque(
            trajectory.params,
            k,
            self._tick,
            target.rotation,
            K,
            self._K4,
            tau_prev,
            self._consts,
            self._work,
            self._out,
        )
        self._has_torque = True
        return self._out.copy()

    def _checked(self, torque: bool) -> None:
        if not (self._has_torque if torque else self._has_state):
            raise RuntimeError("call forward(q, dq)" + (" and torque(target)" if torque else "") + " first")

    @property
    def near_singular(self) -> bool:
        """Whether the last ``torque`` took the floored path (trace(Lambda) > 1 / floor: near a singularity)."""
        return self._near_singular

    def tip_state(self, out: np.ndarray) -> None:
        """out[:3] <- p, out[3:6] <- v of the peg tip (world frame) at the last ``forward``: the tick's
        state without the copies of ``position`` and ``twist``."""
        self._checked(False)
        out[:3] = self._p
        out[3:6] = self._twist[:3]

    @property
    def position(self) -> np.ndarray:
        """p (3,) of the peg tip, world frame (m)."""
        self._checked(False)
        return self._p.copy()

    @property
    def rotation(self) -> np.ndarray:
        """R (3, 3) of the peg tip, world frame."""
        self._checked(False)
        return self._R.copy()

    @property
    def twist(self) -> np.ndarray:
        """[v, omega] (6,) of the peg tip, world axes (m/s, rad/s)."""
        self._checked(False)
        return self._twist.copy()

    @property
    def jacobian(self) -> np.ndarray:
        """J (6, 7), LOCAL_WORLD_ALIGNED at the peg tip."""
        self._checked(False)
        return self._J.copy()

    @property
    def coriolis(self) -> np.ndarray:
        """C(q, dq) dq (7,) (Nm)."""
        self._checked(False)
        return self._c.copy()

    @property
    def mass_matrix(self) -> np.ndarray:
        """M (7, 7), symmetrized from the upper triangle of the CRBA."""
        self._checked(False)
        upper = np.triu(self.data.M)
        return upper + np.triu(upper, 1).T

    @property
    def pose_error(self) -> np.ndarray:
        """x~ (6,): [p_d - p (m), log3(R_d R^T) (rad)], world frame."""
        self._checked(True)
        return self._e.copy()

    @property
    def velocity_error(self) -> np.ndarray:
        """x~dot (6,): [v_d - v, -omega], world frame."""
        self._checked(True)
        return self._edot.copy()

    @property
    def cartesian_inertia(self) -> np.ndarray:
        """Lambda (6, 6), the (floored) inverse of J M^-1 J^T."""
        self._checked(True)
        return self._W @ self._W.T

    @property
    def damping(self) -> np.ndarray:
        """D (6, 6), the double diagonalization of (K, Lambda)."""
        self._checked(True)
        return (self._W * self._g) @ self._W.T

    @property
    def wrench(self) -> np.ndarray:
        """w = K x~ + D x~dot (6,) (N, Nm), world frame."""
        return self.damping @ self._edot + self._K @ self._e

    @property
    def nullspace_torque(self) -> np.ndarray:
        """N^T tau0 (7,) (Nm): the posture torque projected by the dynamically consistent N^T."""
        self._checked(True)
        return self._tau0 - self._J.T @ (self._W @ (self._W.T @ (self._JMinv @ self._tau0)))

    @property
    def unsaturated_torque(self) -> np.ndarray:
        """tau (7,) of the last ``torque`` before ``saturate_torque``."""
        self._checked(True)
        return self._tau.copy()


def warm_up(model: pin.Model, frame_id: int, config: ImpedanceConfig = ImpedanceConfig()) -> None:
    """Compile the tick's kernels now (numba; from ``__pycache__`` when it holds them) by running the law
    once at the config's posture, with a target's own reference and with a trajectory's: a process that
    ticks at 1 kHz must not compile in its first tick (about 10 s on a cold cache)."""
    law = CartesianImpedance(model, model.createData(), frame_id, config)
    for read_only in (False, True):  # (read-only arrays, a joint state's or the simulation's views, compile apart)
        q, dq, wrench = np.array(config.posture), np.zeros(model.nv), np.zeros(6)
        for a in (q, dq):
            a.flags.writeable = not read_only
        law.forward(q, dq)
        for wrench_read_only in (False, True):
            wrench.flags.writeable = not wrench_read_only
            law.forward(q, dq, wrench, np.zeros(12))
    target = ImpedanceTarget(law.position, law.rotation, np.zeros(3), 500.0 * np.eye(6))
    law.torque(target)
    law.torque(target, np.zeros(model.nv), (law.position, np.zeros(3)))
    law.trajectory_torque(target, np.zeros(model.nv), LinearTrajectory(law.position, law.position, 0.1), 1)
