"""Rotations and curves, shared by every stage: roll-pitch-yaw, rotation matrices,
quaternions, rotation vectors, slerp, and cubic Bézier curves.

Conventions (DESIGN.md):

- Roll-pitch-yaw are extrinsic X-Y-Z angles: rotate about the world x axis by roll, then
  about the world y axis by pitch, then about the world z axis by yaw, so
  ``R = Rz(yaw) @ Ry(pitch) @ Rx(roll)`` (SciPy's ``Rotation.from_euler("xyz")``, lower
  case meaning extrinsic).
- Quaternions are (w, x, y, z), as in MuJoCo; SciPy's are (x, y, z, w), and the conversion
  happens here only. Functions that return a single quaternion return the one with w >= 0.
- A rotation vector is the axis times the angle in [rad], angle in [0, pi], as UR's poses use.

Conversions go through ``scipy.spatial.transform.Rotation`` where it does the job. The
closed forms kept here are the ones SciPy lacks or does differently: ``matrix_to_rpy``'s
gimbal-lock convention (roll = 0, where SciPy zeroes yaw), and the vectorised slerp between
two quaternions and quaternion-to-matrix used on every physics step of a demonstration.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
from scipy.spatial.transform import Rotation

from .errors import GeometryError

# How far from orthonormal (max |R^T R - I|) a matrix may be and still count as a rotation.
ORTHONORMAL_TOLERANCE = 1e-6
# Above this |q0 · q1| slerp's sin(theta) is too small to divide by: interpolate linearly and
# renormalise (the two differ by under 1e-12 rad there).
SLERP_LINEAR_DOT = 1.0 - 1e-12


def _wxyz(xyzw: np.ndarray) -> np.ndarray:
    return np.concatenate([xyzw[..., 3:], xyzw[..., :3]], axis=-1)


def _xyzw(wxyz: np.ndarray) -> np.ndarray:
    return np.concatenate([wxyz[..., 1:], wxyz[..., :1]], axis=-1)


def canonical(q: np.ndarray) -> np.ndarray:
    """The one of ``q`` and ``-q`` (the same rotation) with w >= 0; works on (..., 4)."""
    q = np.asarray(q, dtype=float)
    return np.where(q[..., :1] < 0, -q, q)


def rpy_to_matrix(roll: float, pitch: float, yaw: float) -> np.ndarray:
    """Rotation matrix ``Rz(yaw) @ Ry(pitch) @ Rx(roll)`` of extrinsic X-Y-Z angles in [rad]."""
    return Rotation.from_euler("xyz", [roll, pitch, yaw]).as_matrix()


def rpy_to_quaternion(roll: float, pitch: float, yaw: float) -> np.ndarray:
    """Unit quaternion (w, x, y, z), w >= 0, of extrinsic X-Y-Z angles in [rad]."""
    return canonical(_wxyz(Rotation.from_euler("xyz", [roll, pitch, yaw]).as_quat()))


def matrix_to_rpy(R: np.ndarray) -> tuple[float, float, float]:
    """Extrinsic X-Y-Z angles in [rad] of a rotation matrix.

    Returns roll and yaw in [-pi, pi] and pitch in [-pi/2, pi/2]. At pitch = ±90° (gimbal
    lock) only roll ∓ yaw is defined; roll is then set to 0.

    Raises:
        GeometryError: ``R`` is not a 3x3 rotation matrix.
    """
    R = check_rotation_matrix(R)
    cos_pitch = math.hypot(R[0, 0], R[1, 0])
    pitch = math.atan2(-R[2, 0], cos_pitch)
    if cos_pitch > 1e-9:
        return math.atan2(R[2, 1], R[2, 2]), pitch, math.atan2(R[1, 0], R[0, 0])
    # roll = 0: the first two columns reduce to (-sin yaw, cos yaw) in R[0, 1], R[1, 1].
    return 0.0, pitch, math.atan2(-R[0, 1], R[1, 1])


def quaternion_to_matrix(q: np.ndarray) -> np.ndarray:
    """Rotation matrices (..., 3, 3) of quaternions (..., 4) (w, x, y, z), normalised first.

    Raises:
        GeometryError: A quaternion is not 4 finite numbers of non-zero norm.
    """
    w, x, y, z = np.moveaxis(normalize_quaternion(q), -1, 0)
    return np.stack([
        np.stack([1 - 2 * (y * y + z * z), 2 * (x * y - w * z), 2 * (x * z + w * y)], -1),
        np.stack([2 * (x * y + w * z), 1 - 2 * (x * x + z * z), 2 * (y * z - w * x)], -1),
        np.stack([2 * (x * z - w * y), 2 * (y * z + w * x), 1 - 2 * (x * x + y * y)], -1),
    ], -2)


def matrix_to_quaternion(R: np.ndarray) -> np.ndarray:
    """Unit quaternions (..., 4) (w, x, y, z), w >= 0, of rotation matrices (..., 3, 3).

    Raises:
        GeometryError: A matrix is not a rotation.
    """
    R = np.asarray(R, dtype=float)
    if R.ndim == 2:
        check_rotation_matrix(R)
    else:
        _check_rotation_matrices(R)
    q = _wxyz(Rotation.from_matrix(R.reshape(-1, 3, 3)).as_quat())
    return canonical(q).reshape(R.shape[:-2] + (4,))


def quaternion_to_rotation_vector(q: np.ndarray) -> np.ndarray:
    """Rotation vector (axis times angle in [rad], angle in [0, pi]) of a quaternion (w, x, y, z).

    Raises:
        GeometryError: ``q`` is not 4 finite numbers of non-zero norm.
    """
    return Rotation.from_quat(_xyzw(normalize_quaternion(q))).as_rotvec()


def rotation_angle(q0: np.ndarray, q1: np.ndarray) -> float:
    """Angle [rad], in [0, pi], of the rotation between two quaternions (w, x, y, z)."""
    dot = abs(float(normalize_quaternion(q0) @ normalize_quaternion(q1)))
    return 2.0 * math.acos(min(dot, 1.0))


def slerp(q0: np.ndarray, q1: np.ndarray, s: np.ndarray | float) -> np.ndarray:
    """Spherical linear interpolation between two quaternions along the shorter arc.

    Args:
        q0: (4,) start quaternion (w, x, y, z).
        q1: (4,) end quaternion (w, x, y, z).
        s: Fraction(s) of the way, in [0, 1], scalar or (N,).

    Returns:
        The unit quaternion(s), (4,) for a scalar ``s`` else (N, 4), a fraction ``s`` of the
        rotation angle from ``q0`` to ``q1``, in ``q0``'s hemisphere (``canonical`` gives
        w >= 0).

    Raises:
        GeometryError: ``q0`` or ``q1`` is not 4 finite numbers of non-zero norm.
    """
    q0, q1 = normalize_quaternion(q0), normalize_quaternion(q1)
    dot = float(q0 @ q1)
    if dot < 0.0:  # q and -q are the same rotation: take the shorter way round.
        q1, dot = -q1, -dot
    u = np.asarray(s, dtype=float)[..., None]
    if dot > SLERP_LINEAR_DOT:
        q = q0 + u * (q1 - q0)
    else:
        theta = math.acos(dot)
        q = (np.sin((1 - u) * theta) * q0 + np.sin(u * theta) * q1) / math.sin(theta)
    return q / np.linalg.norm(q, axis=-1, keepdims=True)


def yaw_quaternion(yaw: float) -> np.ndarray:
    """The quaternion (w, x, y, z) of a rotation by ``yaw`` [rad] about the z axis."""
    return np.array([math.cos(yaw / 2), 0.0, 0.0, math.sin(yaw / 2)])


def normalize_quaternion(q: np.ndarray) -> np.ndarray:
    """Quaternions (..., 4) scaled to unit norm.

    Raises:
        GeometryError: A quaternion is not 4 finite numbers of non-zero norm.
    """
    q = np.asarray(q, dtype=float)
    if q.ndim < 1 or q.shape[-1] != 4 or not np.all(np.isfinite(q)):
        raise GeometryError(f"a quaternion is 4 finite numbers (w, x, y, z), got {q.tolist()}")
    norm = np.linalg.norm(q, axis=-1, keepdims=True)
    if np.any(norm < 1e-12):
        raise GeometryError("a quaternion of norm 0 is no rotation")
    return q / norm


def check_rotation_matrix(R: np.ndarray) -> np.ndarray:
    """``R`` as a float array after checking it is a proper rotation matrix.

    Raises:
        GeometryError: ``R`` is not 3x3, not finite, not orthonormal, or a reflection.
    """
    R = np.asarray(R, dtype=float)
    if R.shape != (3, 3) or not np.all(np.isfinite(R)):
        raise GeometryError(f"a rotation matrix is 3x3 and finite, got shape {R.shape}")
    error = float(np.max(np.abs(R.T @ R - np.eye(3))))
    if error > ORTHONORMAL_TOLERANCE or np.linalg.det(R) < 0:
        raise GeometryError(
            f"not a rotation matrix: max |R^T R - I| = {error:.2g} (at most {ORTHONORMAL_TOLERANCE:g}), "
            f"det = {np.linalg.det(R):.3g} (must be +1)")
    return R


def _check_rotation_matrices(R: np.ndarray) -> None:
    if R.ndim < 2 or R.shape[-2:] != (3, 3) or not np.all(np.isfinite(R)):
        raise GeometryError(f"rotation matrices are (..., 3, 3) and finite, got shape {R.shape}")
    error = np.abs(np.swapaxes(R, -1, -2) @ R - np.eye(3)).max(axis=(-2, -1))
    bad = (error > ORTHONORMAL_TOLERANCE) | (np.linalg.det(R) < 0)
    if np.any(bad):
        check_rotation_matrix(R.reshape(-1, 3, 3)[int(np.flatnonzero(bad.ravel())[0])])


def bezier_points(control: np.ndarray, s: np.ndarray | float) -> np.ndarray:
    """Points of the cubic Bézier with control points P0..P3 at parameters ``s``.

    Args:
        control: (4, D) control points P0, P1, P2, P3 (positions in [m]).
        s: Parameter(s) in [0, 1].

    Returns:
        (..., D) points ``(1-s)^3 P0 + 3(1-s)^2 s P1 + 3(1-s) s^2 P2 + s^3 P3``.
    """
    P = np.asarray(control, dtype=float)
    s = np.asarray(s, dtype=float)[..., None]
    u = 1.0 - s
    return u**3 * P[0] + 3 * u**2 * s * P[1] + 3 * u * s**2 * P[2] + s**3 * P[3]


def bezier_derivative(control: np.ndarray, s: np.ndarray | float) -> np.ndarray:
    """dB/ds (..., D) of the cubic Bézier with control points ``control`` (4, D) at ``s``."""
    P = np.asarray(control, dtype=float)
    s = np.asarray(s, dtype=float)[..., None]
    u = 1.0 - s
    return 3 * u**2 * (P[1] - P[0]) + 6 * u * s * (P[2] - P[1]) + 3 * s**2 * (P[3] - P[2])


@dataclass(frozen=True)
class Bezier:
    """A cubic Bézier curve in 3-D; a straight line when its inner points lie on the chord.

    Attributes:
        points: (4, 3) control points in [m].
    """

    points: np.ndarray

    @classmethod
    def line(cls, a, b) -> Bezier:
        """The straight line from ``a`` to ``b`` [m], evenly parametrised."""
        a, b = np.asarray(a, float), np.asarray(b, float)
        return cls(np.stack([a, a + (b - a) / 3.0, a + 2.0 * (b - a) / 3.0, b]))

    def __call__(self, s: np.ndarray | float) -> np.ndarray:
        return bezier_points(self.points, s)

    def derivative(self, s: np.ndarray | float) -> np.ndarray:
        """dB/ds (..., 3) in [m] per unit parameter."""
        return bezier_derivative(self.points, s)

    def length(self, n: int = 64) -> float:
        """Arc length [m], from ``n`` chords."""
        p = self(np.linspace(0.0, 1.0, n + 1))
        return float(np.linalg.norm(np.diff(p, axis=0), axis=1).sum())
