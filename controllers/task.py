"""Task-space helpers: pose X = [p, theta u], task errors, the generalized inverse of J.

X (6) = end-effector position p [m] and orientation as a rotation vector theta*u [rad] (world
frame); X_dot = J(q) q_dot with J the LOCAL_WORLD_ALIGNED Jacobian (linear velocity, angular
velocity). The orientation error is e_o = log(R_d R^T), the rotation from R to R_d in world
axes, so e_x = [p_d - p, e_o] and, for small errors, e_x_dot = X_dot_d - X_dot.
"""
from __future__ import annotations

from typing import Any

import numpy as np
import pinocchio as pin


def pose_vector(T: np.ndarray) -> np.ndarray:
    """X = [p, log(R)] of a 4x4 pose."""
    return np.concatenate([T[:3, 3], pin.log3(T[:3, :3])])


def task_error(X_d: np.ndarray, T: np.ndarray) -> np.ndarray:
    """e_x = [p_d - p, log(R_d R^T)] (6)."""
    R_d = pin.exp3(X_d[3:])
    return np.concatenate([X_d[:3] - T[:3, 3], pin.log3(R_d @ T[:3, :3].T)])


def generalized_inverse(J: np.ndarray, damping: float = 1e-4) -> np.ndarray:
    """Damped least-squares inverse J^T (J J^T + lambda^2 I)^-1 = (J^T J + lambda^2 I)^-1 J^T:
    J^+ away from singularities, bounded near them (a generalized inverse as the chapter asks for
    singular or redundant arms). The smaller Gram matrix is solved: for an arm of fewer joints
    than the task's 6 coordinates J J^T is rank-deficient and its solve loses digits that the
    n x n form keeps."""
    m, n = J.shape
    if n < m:
        return np.linalg.solve(J.T @ J + damping ** 2 * np.eye(n), J.T)
    return J.T @ np.linalg.solve(J @ J.T + damping ** 2 * np.eye(m), np.eye(m))


def inverse_geometry(model: Any, X_d: np.ndarray, q0: np.ndarray, q_rest: np.ndarray, iters: int = 50,
                     tol: float = 1e-12, damping: float = 1e-6) -> np.ndarray:
    """q_d = g(X_d) [14.18] by damped Newton iterations from q0; for a redundant arm the
    null-space motion goes toward q_rest."""
    q = q0.copy()
    for _ in range(iters):
        e = task_error(X_d, model.ee_pose(q))
        J = model.jacobian(q)
        Jp = generalized_inverse(J, damping)
        step = Jp @ e + (np.eye(model.n) - Jp @ J) @ (0.1 * (q_rest - q))
        q = q + step
        if e @ e < tol:
            break
    return q
