"""Robot motion update: grow cell variances with the change of the robot pose covariance.

Follows ``RobotMotionMapUpdater``: the 6×6 pose covariance (x y z roll pitch yaw about the map
axes) is scaled (``covariance_scale_*`` on the diagonal), reduced to (x, y, z, yaw) with the
Euler-angle Jacobian, and the covariance of the motion since the previous update is
``Σ_rel = G⁻¹ (Σ_k − F Σ_{k−1} Fᵀ) G⁻ᵀ``. Its translation part is added to every valid cell
(z to ``variance``, x/y to the horizontal variances); its yaw part adds
``J_R Σ_yaw J_Rᵀ`` with ``J_R = −[r]× C_{M B_{k−1}}`` to the horizontal variances, where ``r``
is the cell relative to the previous robot position: the further a cell is from the robot, the
more a yaw uncertainty moves it.
"""

from __future__ import annotations

import math

import numpy as np

from gridmap.mapping.config import MotionUpdateConfig


def euler_zyx(rotation: np.ndarray) -> tuple[float, float, float]:
    """(yaw, pitch, roll) of a rotation matrix, R = Rz(yaw) Ry(pitch) Rx(roll)."""
    r = np.asarray(rotation, dtype=np.float64)
    yaw = math.atan2(r[1, 0], r[0, 0])
    pitch = math.atan2(-r[2, 0], math.hypot(r[2, 1], r[2, 2]))
    roll = math.atan2(r[2, 1], r[2, 2])
    return yaw, pitch, roll


def reduced_covariance(rotation: np.ndarray, covariance: np.ndarray) -> np.ndarray:
    """(x, y, z, yaw) 4×4 covariance from the 6×6 pose covariance (A.3–A.5)."""
    yaw, pitch, _ = euler_zyx(rotation)
    tan_pitch = math.tan(pitch)
    jac = np.zeros((4, 6))
    jac[:3, :3] = np.eye(3)
    jac[3, 3:] = (math.cos(yaw) * tan_pitch, math.sin(yaw) * tan_pitch, 1.0)
    return jac @ covariance @ jac.T


# [e_z]×: the cross product with the z axis as a matrix
_SKEW_Z = np.array([[0.0, -1.0, 0.0], [1.0, 0.0, 0.0], [0.0, 0.0, 0.0]])


def _yaw_rotation(yaw: float) -> np.ndarray:
    """Rotation about z by ``yaw``."""
    c, s = math.cos(yaw), math.sin(yaw)
    return np.array([[c, -s, 0.0], [s, c, 0.0], [0.0, 0.0, 1.0]])


def nearest_psd(matrix: np.ndarray) -> np.ndarray:
    """The symmetric positive semi-definite matrix nearest to ``matrix`` (eigenvalues ≥ 0)."""
    sym = 0.5 * (matrix + matrix.T)
    w, v = np.linalg.eigh(sym)
    return (v * np.maximum(w, 0.0)) @ v.T


class RobotMotionMapUpdater:
    """Keeps the previous pose and covariance and computes per-cell variance increments."""

    def __init__(self, config: MotionUpdateConfig | None = None) -> None:
        cfg = config or MotionUpdateConfig()
        self.scale = np.array(
            [
                cfg.covariance_scale_translation_x,
                cfg.covariance_scale_translation_y,
                cfg.covariance_scale_translation_z,
                cfg.covariance_scale_rotation_x,
                cfg.covariance_scale_rotation_y,
                cfg.covariance_scale_rotation_z,
            ]
        )
        self.previous_pose: np.ndarray | None = None
        self.previous_reduced: np.ndarray | None = None
        self.previous_stamp: int | None = None

    def reset(self) -> None:
        """Forget the previous pose (the next update only initialises)."""
        self.previous_pose = self.previous_reduced = self.previous_stamp = None

    def relative_covariance(self, pose: np.ndarray, reduced: np.ndarray) -> np.ndarray:
        """Covariance of the motion since the previous pose (A.8–A.14), projected to PSD."""
        assert self.previous_pose is not None and self.previous_reduced is not None
        yaw, _, _ = euler_zyx(pose[:3, :3])
        r_tilde = _yaw_rotation(yaw)
        prev_r = self.previous_pose[:3, :3]
        v_delta = prev_r.T @ (pose[:3, 3] - self.previous_pose[:3, 3])
        f = np.eye(4)
        f[:3, 3] = _SKEW_Z @ r_tilde @ v_delta
        g_inv = np.eye(4)
        g_inv[:3, :3] = r_tilde.T
        rel = g_inv @ (reduced - f @ self.previous_reduced @ f.T) @ g_inv.T
        # A covariance that shrank (e.g. after a localisation fix) carries no process noise.
        return nearest_psd(rel)

    def update(
        self,
        pose: np.ndarray,
        covariance: np.ndarray,
        stamp: int,
        *,
        cell_x: np.ndarray,
        cell_y: np.ndarray,
        elevation: np.ndarray,
    ) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray] | None:
        """Variance increments (variance, hvx, hvy, hvxy) for cells (any shape), or None.

        None when nothing is to be done (first call, or the same stamp as before). Cells with a
        non-finite elevation get NaN increments.
        """
        factors = np.ones((6, 6))
        np.fill_diagonal(factors, self.scale)
        scaled = covariance * factors  # the original scales the diagonal only
        reduced = reduced_covariance(pose[:3, :3], scaled)
        if self.previous_pose is None or self.previous_reduced is None:
            self.previous_pose, self.previous_reduced, self.previous_stamp = pose, reduced, stamp
            return None
        if self.previous_stamp == stamp:
            return None
        rel = self.relative_covariance(pose, reduced)
        position_cov = rel[:3, :3]
        yaw_var = rel[3, 3]
        rot = pose[:3, :3]
        translation = np.diag(rot @ position_cov @ rot.T)  # J_r = −C_MB

        prev = self.previous_pose
        c = prev[:3, 2]  # C_{M B_{k-1}} e_z
        rx = cell_x - prev[0, 3]
        ry = cell_y - prev[1, 3]
        rz = elevation.astype(np.float64) - prev[2, 3]
        # J_R e_z = −r × c
        ux = ry * c[2] - rz * c[1]
        uy = rz * c[0] - rx * c[2]
        var_inc = np.where(np.isfinite(rz), translation[2], np.nan)
        hvx = translation[0] + yaw_var * ux * ux
        hvy = translation[1] + yaw_var * uy * uy
        hvxy = yaw_var * ux * uy
        self.previous_pose, self.previous_reduced, self.previous_stamp = pose, reduced, stamp
        return var_inc, hvx, hvy, hvxy
