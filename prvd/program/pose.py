"""A pose of the tool (TCP) in the world frame: position and roll-pitch-yaw orientation."""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass, fields

import numpy as np

from .. import geometry
from ..errors import GeometryError
from .errors import ProgramValueError


@dataclass(frozen=True)
class Pose:
    """Position in [m] and extrinsic X-Y-Z roll-pitch-yaw in [rad] of a frame in the world.

    ``R_world_tool = Rz(yaw) @ Ry(pitch) @ Rx(roll)`` (see :mod:`prvd.geometry`).

    Attributes:
        x: Position along world x in [m].
        y: Position along world y in [m].
        z: Position along world z (up) in [m].
        roll: Rotation about world x in [rad], applied first.
        pitch: Rotation about world y in [rad], applied second.
        yaw: Rotation about world z in [rad], applied last.

    Raises:
        ProgramValueError: A component is not a finite number.
    """

    x: float
    y: float
    z: float
    roll: float = 0.0
    pitch: float = 0.0
    yaw: float = 0.0

    def __post_init__(self) -> None:
        for f in fields(self):
            value = getattr(self, f.name)
            try:
                value = float(value)
            except (TypeError, ValueError):
                raise ProgramValueError(f"pose {f.name} must be a number, got {value!r}") from None
            if not math.isfinite(value):
                raise ProgramValueError(f"pose {f.name} must be finite, got {value}")
            object.__setattr__(self, f.name, value)  # plain floats, not numpy scalars

    @classmethod
    def from_degrees(cls, x: float, y: float, z: float, roll: float = 0.0, pitch: float = 0.0,
                     yaw: float = 0.0) -> Pose:
        """A pose from a position in [m] and roll, pitch, yaw in [deg], as the text writes it."""
        return cls(x, y, z, math.radians(roll), math.radians(pitch), math.radians(yaw))

    @classmethod
    def from_matrix(cls, position: Sequence[float], R: np.ndarray) -> Pose:
        """A pose from a position in [m] and a rotation matrix ``R_world_tool``.

        Raises:
            ProgramValueError: ``R`` is not a rotation matrix.
        """
        x, y, z = _position(position)
        try:
            rpy = geometry.matrix_to_rpy(R)
        except GeometryError as exc:
            raise ProgramValueError(str(exc)) from None
        return cls(x, y, z, *rpy)

    @classmethod
    def from_quaternion(cls, position: Sequence[float], q: Sequence[float]) -> Pose:
        """A pose from a position in [m] and a quaternion (w, x, y, z), normalised first.

        Raises:
            ProgramValueError: ``q`` is not 4 finite numbers of non-zero norm.
        """
        q = np.asarray(q, dtype=float)
        if q.shape != (4,):
            raise ProgramValueError(f"a quaternion is 4 finite numbers (w, x, y, z), got {q.tolist()}")
        try:
            R = geometry.quaternion_to_matrix(q)
        except GeometryError as exc:
            raise ProgramValueError(str(exc)) from None
        return cls.from_matrix(position, R)

    @classmethod
    def from_transform(cls, T: np.ndarray) -> Pose:
        """A pose from a 4x4 homogeneous transform ``T_world_tool``.

        Raises:
            ProgramValueError: ``T`` is not 4x4 with a rotation block and last row (0, 0, 0, 1).
        """
        T = np.asarray(T, dtype=float)
        if T.shape != (4, 4) or not np.allclose(T[3], [0.0, 0.0, 0.0, 1.0]):
            raise ProgramValueError(f"a transform is 4x4 with last row (0, 0, 0, 1), got {T.tolist()}")
        return cls.from_matrix(T[:3, 3], T[:3, :3])

    @property
    def position(self) -> np.ndarray:
        """(3,) position in [m]."""
        return np.array([self.x, self.y, self.z])

    @property
    def rpy(self) -> tuple[float, float, float]:
        """(roll, pitch, yaw) in [rad]."""
        return self.roll, self.pitch, self.yaw

    def to_matrix(self) -> np.ndarray:
        """(3, 3) rotation matrix ``R_world_tool``."""
        return geometry.rpy_to_matrix(*self.rpy)

    def to_quaternion(self) -> np.ndarray:
        """(4,) unit quaternion (w, x, y, z) with w >= 0."""
        return geometry.rpy_to_quaternion(*self.rpy)

    def to_rotation_vector(self) -> np.ndarray:
        """(3,) rotation vector (axis times angle in [rad]), as UR's ``p[x, y, z, rx, ry, rz]``."""
        return geometry.quaternion_to_rotation_vector(self.to_quaternion())

    def to_transform(self) -> np.ndarray:
        """(4, 4) homogeneous transform ``T_world_tool``."""
        T = np.eye(4)
        T[:3, :3] = self.to_matrix()
        T[:3, 3] = self.position
        return T

    def with_position(self, position: Sequence[float]) -> Pose:
        """This orientation at another position in [m]."""
        x, y, z = _position(position)
        return Pose(x, y, z, self.roll, self.pitch, self.yaw)

    def with_rpy(self, roll: float, pitch: float, yaw: float) -> Pose:
        """This position with another orientation, roll-pitch-yaw in [rad]."""
        return Pose(self.x, self.y, self.z, roll, pitch, yaw)

    def expressed_in(self, frame: Pose) -> Pose:
        """This world pose seen from ``frame`` (also a world pose): ``T_frame_tool``.

        ``T_frame_tool = inv(T_world_frame) @ T_world_tool``; exporters use it to give
        targets in a robot's base frame.
        """
        R_world_frame = frame.to_matrix()
        R = R_world_frame.T @ self.to_matrix()
        p = R_world_frame.T @ (self.position - frame.position)
        return Pose.from_matrix(p, R)


def _position(position: Sequence[float]) -> tuple[float, float, float]:
    p = np.asarray(position, dtype=float)
    if p.shape != (3,):
        raise ProgramValueError(f"a position is 3 numbers (x, y, z) in m, got {p.tolist()}")
    return float(p[0]), float(p[1]), float(p[2])
