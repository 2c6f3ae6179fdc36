"""Inverse kinematics of the peg tip (damped least squares on Pinocchio), for home poses and resets."""

from __future__ import annotations

import numpy as np


def solve_ik(
    model,
    data,
    frame_id: int,
    position: np.ndarray,
    rotation: np.ndarray,
    q0: np.ndarray,
    tol: float = 1e-6,
    max_iters: int = 1000,
    damping: float = 1e-6,
    posture_gain: float = 0.05,
) -> np.ndarray:
    """Joint angles that put ``frame_id`` at (``position``, ``rotation``) in the world, starting at ``q0``.

    Damped least squares on the 6-D error [p_d - p, log3(R_d R^T)]; the nullspace pulls gently
    toward ``q0`` so that the solution stays near that posture. Raises ValueError when the pose is not
    reached within ``tol`` (unreachable or at a joint limit)."""
    import pinocchio as pin

    q = np.array(q0, dtype=np.float64)
    low, high = model.lowerPositionLimit, model.upperPositionLimit
    eye = np.eye(model.nv)
    err = np.zeros(6)
    for _ in range(max_iters):
        pin.forwardKinematics(model, data, q)
        pose = pin.updateFramePlacement(model, data, frame_id)
        err[:3] = position - pose.translation
        err[3:] = pin.log3(rotation @ pose.rotation.T)
        if np.linalg.norm(err) < tol:
            return q
        jac = pin.computeFrameJacobian(model, data, q, frame_id, pin.LOCAL_WORLD_ALIGNED)
        jjt = jac @ jac.T + damping * np.eye(6)
        pinv = jac.T @ np.linalg.solve(jjt, np.eye(6))
        dq = pinv @ err + (eye - pinv @ jac) @ (posture_gain * (q0 - q))
        q = np.clip(q + dq, low, high)
    raise ValueError(f"IK did not reach the pose {np.round(position, 4).tolist()} (error {np.linalg.norm(err):.2e})")
