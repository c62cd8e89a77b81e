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
from dataclasses import dataclass

import numba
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

    def step(self, pose: np.ndarray, covariance: np.ndarray, stamp: int) -> MotionIncrement | None:
        """The motion since the previous call as a :class:`MotionIncrement`, or None.

        None when nothing is to be done (first call, or the same stamp as before).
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
        rot = pose[:3, :3]
        prev = self.previous_pose
        increment = MotionIncrement(
            translation=np.diag(rot @ rel[:3, :3] @ rot.T),  # J_r = −C_MB
            yaw_variance=float(rel[3, 3]),
            previous_position=prev[:3, 3].copy(),
            previous_z_axis=prev[:3, 2].copy(),  # C_{M B_{k-1}} e_z
        )
        self.previous_pose, self.previous_reduced, self.previous_stamp = pose, reduced, stamp
        return increment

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
        increment = self.step(pose, covariance, stamp)
        return None if increment is None else increment.for_cells(cell_x, cell_y, elevation)


@dataclass
class MotionIncrement:
    """The variance growth of one motion step: translation part and yaw part."""

    translation: np.ndarray  # (3,) variance added along map x, y, z
    yaw_variance: float
    previous_position: np.ndarray  # (3,) robot position at the previous step
    previous_z_axis: np.ndarray  # (3,) the previous robot z axis in the map frame

    def for_cells(
        self, cell_x: np.ndarray, cell_y: np.ndarray, elevation: np.ndarray
    ) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
        """Increments (variance, hvx, hvy, hvxy) for cells at (x, y, elevation), any shape."""
        t = self.translation
        p = self.previous_position
        c = self.previous_z_axis
        rx = cell_x - p[0]
        ry = cell_y - p[1]
        rz = elevation.astype(np.float64) - p[2]
        # J_R e_z = −r × c
        ux = ry * c[2] - rz * c[1]
        uy = rz * c[0] - rx * c[2]
        var_inc = np.where(np.isfinite(rz), t[2], np.nan)
        hvx = t[0] + self.yaw_variance * ux * ux
        hvy = t[1] + self.yaw_variance * uy * uy
        hvxy = self.yaw_variance * ux * uy
        return var_inc, hvx, hvy, hvxy

    def apply(self, layers: dict[str, np.ndarray], cell_x: np.ndarray, cell_y: np.ndarray) -> None:
        """Add the increments in place to the valid cells of 2-D raw-map layers.

        ``cell_x`` (rows) and ``cell_y`` (columns): the cell centres of the buffer's rows and
        columns (``GridMap.cell_axes``). A cell is valid with a finite elevation and variance;
        the others are left alone. The same arithmetic as :meth:`for_cells`, one compiled pass.
        """
        _apply_increment(
            layers["elevation"],
            layers["variance"],
            layers["horizontal_variance_x"],
            layers["horizontal_variance_y"],
            layers["horizontal_variance_xy"],
            np.ascontiguousarray(cell_x, dtype=np.float64),
            np.ascontiguousarray(cell_y, dtype=np.float64),
            *(float(v) for v in self.translation),
            self.yaw_variance,
            *(float(v) for v in self.previous_position),
            *(float(v) for v in self.previous_z_axis),
        )


@numba.njit(cache=True, nogil=True, error_model="numpy")
def _apply_increment(  # noqa: PLR0917 - compiled kernel, flat arguments
    elevation, variance, hvx, hvy, hvxy, cell_x, cell_y, tx, ty, tz, yaw, px, py, pz, cx, cy, cz
):
    n0, n1 = elevation.shape
    var_inc = np.float32(tz)
    for i in range(n0):
        rx = cell_x[i] - px
        for j in range(n1):
            h = elevation[i, j]
            if not (np.isfinite(h) and np.isfinite(variance[i, j])):
                continue
            ry = cell_y[j] - py
            rz = np.float64(h) - pz
            ux = ry * cz - rz * cy
            uy = rz * cx - rx * cz
            variance[i, j] += var_inc
            hvx[i, j] += np.float32(tx + yaw * ux * ux)
            hvy[i, j] += np.float32(ty + yaw * uy * uy)
            hvxy[i, j] += np.float32(yaw * ux * uy)
