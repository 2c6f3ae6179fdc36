"""Cartesian variable-impedance control of the peg tip (Sec. III-D, Eq. 2; gains of Sec. IV-B.2).

    w   = K x~ + D x~dot,       x~ = [p_d - p, log3(R_d R^T)],   x~dot = [v_d - v, -omega]
    tau = J^T w + N^T (k_ns (q_posture - q) - d_ns dq) + C(q, dq) dq

All Cartesian quantities are in the world frame (``LOCAL_WORLD_ALIGNED``: the peg tip's origin, world
axes). Gravity is left to the robot (the Franka driver) or the simulation: the Pinocchio model of
``robot_model.load_pinocchio()`` has zero gravity, so ``nonLinearEffects`` is the Coriolis term alone.
The damping D follows the Cartesian inertia Lambda by Ott's double diagonalization, so every mode is
damped with ratio ``zeta``. Pure numpy + Pinocchio, no ROS; ``CartesianImpedance`` runs at 1 kHz.
"""
from __future__ import annotations

import math
from dataclasses import dataclass, field

import eigenpy
import numpy as np
import pinocchio as pin

from bresa_controller.robot_model import HOME_POSTURE, TORQUE_LIMITS, TORQUE_RATE_LIMIT
from bresa_controller.stiffness import ROUNDOFF, cartesian_stiffness, symmetric_psd

_ZERO3 = np.zeros(3)
_REGULARIZATION = 1e-11
"""Added to the diagonal of J M^-1 J^T (far below ``inverse_inertia_floor``) so that its Cholesky, inside the
generalized eigensolver, exists even at an exact singularity, where the floored path then takes over."""


def _saturate(tau: np.ndarray, tau_prev: np.ndarray, lower: np.ndarray, upper: np.ndarray,
              max_delta: np.ndarray) -> np.ndarray:
    """Arrays only: a Python scalar costs a conversion in each ufunc call."""
    rate_limited = np.maximum(np.minimum(tau, tau_prev + max_delta), tau_prev - max_delta)
    return np.maximum(np.minimum(rate_limited, upper), lower)


def saturate_torque(tau, tau_prev, limits=TORQUE_LIMITS, max_delta: float = TORQUE_RATE_LIMIT * 0.001) -> np.ndarray:
    """tau rate-limited to tau_prev +/- max_delta (Nm per tick; 1 Nm at 1 kHz), then clipped to +/- limits.

    Shapes (n,). NaN propagates: the caller checks the state and the command for finiteness."""
    tau, limits = np.asarray(tau, dtype=float), np.asarray(limits, dtype=float)
    return _saturate(tau, np.asarray(tau_prev, dtype=float), -limits, limits, np.full(tau.shape, float(max_delta)))


def _float_tuple(config: object, name: str, length: int | None = None, minimum: float = 0.0,
                 strict: bool = False) -> None:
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
        half of a new target's 109 us here, and the controller makes one at every action start and hold)."""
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

    Double diagonalization per tick, without inverting Lambda^-1 = J M^-1 J^T: Eigen's generalized
    eigensolver (through eigenpy, installed with Pinocchio) solves K Lambda^-1 x = s x, whose eigenvectors
    W satisfy W W^T = Lambda and W diag(s) W^T = K, i.e. Q = W^T and K0 = diag(s); then
    D = W diag(2 zeta sqrt(s)) W^T, the D of ``stiffness.damping_double_diagonalization``. The fast path is taken
    when trace(Lambda) = ||W||_F^2 <= 1 / ``inverse_inertia_floor`` (so no eigenvalue of Lambda^-1 is below
    the floor); otherwise (near kinematic singularities) Lambda^-1 is diagonalized, its eigenvalues are
    floored, and K is diagonalized in the factor L = U diag(a^-1/2) of the floored Lambda.
    Properties describe the last ``forward`` / ``torque`` and are fresh arrays.
    """

    def __init__(self, model: pin.Model, data: pin.Data, frame_id: int,
                 config: ImpedanceConfig = ImpedanceConfig()) -> None:
        """``model`` from ``robot_model.load_pinocchio()`` (zero gravity); the controller owns ``data``."""
        if len(config.posture) != model.nv or model.nq != model.nv:
            raise ValueError(f"posture has {len(config.posture)} joints, the model nq={model.nq}, nv={model.nv}")
        if not 0 <= frame_id < model.nframes:
            raise ValueError(f"frame_id {frame_id} is not a frame of the model")
        self.model, self.data, self.frame_id, self.config = model, data, frame_id, config
        # per-joint arrays rather than Python scalars: a scalar costs a conversion per ufunc call
        self._k_ns = np.full(model.nv, config.nullspace_stiffness)
        self._d_ns = np.full(model.nv, config.nullspace_damping)
        self._k_posture = self._k_ns * np.array(config.posture)
        self._zero6 = np.zeros(6)
        self._upper = np.array(config.torque_limits)
        self._lower = -self._upper
        self._max_delta = np.full(model.nv, config.max_torque_delta)
        self._floor = config.inverse_inertia_floor
        self._max_trace = 1.0 / config.inverse_inertia_floor
        self._four_zeta2 = 4.0 * config.zeta**2
        self._regularization = _REGULARIZATION * np.eye(6)
        options = eigenpy.DecompositionOptions
        self._abx_lx = int(options.ComputeEigenvectors) | int(options.ABx_lx)
        self._pencil = eigenpy.GeneralizedSelfAdjointEigenSolver(6)
        self._inertia_eig = eigenpy.SelfAdjointEigenSolver(6)
        self._stiffness_eig = eigenpy.SelfAdjointEigenSolver(6)
        self._K = self._K4 = None
        self._e = np.zeros(6)
        self._e_lin, self._e_ang = self._e[:3], self._e[3:]
        self._near_singular = False
        self._has_state = self._has_torque = False

    def forward(self, q: np.ndarray, dq: np.ndarray) -> None:
        """Kinematics, Jacobian, M^-1, Coriolis and posture terms at (q (7,), dq (7,)); once per tick."""
        model, data, frame = self.model, self.data, self.frame_id
        pin.computeJointJacobians(model, data, q)  # includes forwardKinematics
        pin.updateFramePlacement(model, data, frame)
        self._J = pin.getFrameJacobian(model, data, frame, pin.LOCAL_WORLD_ALIGNED)
        placement = data.oMf[frame]
        self._p, self._R = placement.translation, placement.rotation  # views into data, until next forward
        self._twist = self._J @ dq
        pin.crba(model, data, q)
        pin.cholesky.decompose(model, data)  # sparse Cholesky of M, from its upper triangle
        self._Minv = pin.cholesky.computeMinv(model, data)
        self._c = pin.nonLinearEffects(model, data, q, dq)  # zero-gravity model: C(q, dq) dq
        self._tau0 = self._k_posture - self._k_ns * q - self._d_ns * dq  # posture torque
        self._has_state, self._has_torque = True, False

    def torque(self, target: ImpedanceTarget, tau_prev: np.ndarray | None = None,
               reference: tuple[np.ndarray, np.ndarray] | None = None) -> np.ndarray:
        """tau (7,) (Nm) toward ``target`` at the state of the last ``forward``; with ``tau_prev`` (the
        last command) rate-limited and clipped by ``saturate_torque``, without it the unsaturated law.
        ``reference`` = (position (3,), velocity (3,)) replaces the target's, unchecked: the per-tick
        reference of a trusted trajectory (``LinearTrajectory.reference``) without a new target object."""
        if not self._has_state:
            raise RuntimeError("call forward(q, dq) before torque()")
        J, K = self._J, target.stiffness
        if K is not self._K:  # targets of one action share their (read-only) stiffness
            self._K, self._K4 = K, self._four_zeta2 * K
        # x~ = [p_d - p, log3(R_d R^T)], x~dot = [v_d - v, -omega] (world frame)
        if reference is None:
            np.subtract(target.position, self._p, out=self._e_lin)
            self._edot = target._twist - self._twist
        else:
            np.subtract(reference[0], self._p, out=self._e_lin)
            self._edot = -self._twist
            self._edot[:3] += reference[1]
        self._e_ang[:] = pin.log3(target.rotation @ self._R.T)
        # Lambda^-1 = J M^-1 J^T; (4 zeta^2 K) Lambda^-1 W = W diag(g^2), W W^T = Lambda, D = W diag(g) W^T
        self._JMinv = J @ self._Minv
        inverse_inertia = self._JMinv @ J.T
        inverse_inertia += self._regularization
        pencil = self._pencil
        pencil.compute(self._K4, inverse_inertia, self._abx_lx)
        W, g2 = pencil.eigenvectors(), pencil.eigenvalues()  # views into the solver, valid until its next compute
        self._near_singular = not np.vdot(W, W) <= self._max_trace  # trace(W W^T) = trace(Lambda); NaN-safe
        if self._near_singular:
            W, g2 = self._floored_factor(inverse_inertia)
        self._W, self._g = W, np.sqrt(np.maximum(g2 - ROUNDOFF * g2[-1], self._zero6))  # eigenvalues ascending
        # w - J^+T tau0 = K x~ + W (g * W^T x~dot - W^T J M^-1 tau0)
        WT = W.T
        f = W @ (self._g * (WT @ self._edot) - WT @ (self._JMinv @ self._tau0)) + K @ self._e
        tau = J.T @ f + self._tau0 + self._c  # Eq. 2 + nullspace + Coriolis
        self._tau, self._has_torque = tau, True
        if tau_prev is None:
            return tau
        return _saturate(tau, tau_prev, self._lower, self._upper, self._max_delta)

    def _floored_factor(self, inverse_inertia: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """(W, g^2) with Lambda = (U diag(max(a, floor)) U^T)^-1 = W W^T, near singularities."""
        solver = self._inertia_eig
        solver.compute(inverse_inertia)
        U, a = solver.eigenvectors(), np.sqrt(np.maximum(solver.eigenvalues(), self._floor))
        Ua = U * a  # L^-T
        solver = self._stiffness_eig
        solver.compute(Ua.T @ self._K4 @ Ua)  # L^-1 (4 zeta^2 K) L^-T = V diag(g^2) V^T
        return (U / a) @ solver.eigenvectors(), solver.eigenvalues().copy()

    def _checked(self, torque: bool) -> None:
        if not (self._has_torque if torque else self._has_state):
            raise RuntimeError("call forward(q, dq)" + (" and torque(target)" if torque else "") + " first")

    @property
    def near_singular(self) -> bool:
        """Whether the last ``torque`` took the floored path (trace(Lambda) > 1 / floor: near a singularity)."""
        return self._near_singular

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
