"""Errors of the execution stage: poses the arm cannot reach, motions that cannot be timed."""

from __future__ import annotations

import math
from collections.abc import Sequence

import numpy as np

from ..errors import PrvdError
from ..geometry import matrix_to_rpy


class RobotError(PrvdError):
    """The arm cannot do what was asked: bad input to IK or timing, or a library failure."""


def location_prefix(where: str | None, line: int | None) -> str:
    """``"program.prvd:7: "``, ``"line 7: "``, ``"program.prvd: "`` or ``""``: where a failure comes from.

    Args:
        where: The program file (or any other source name), or None.
        line: 1-based program line, or None.
    """
    if where is not None and line is not None:
        return f"{where}:{line}: "
    if line is not None:
        return f"line {line}: "
    if where is not None:
        return f"{where}: "
    return ""


class UnreachablePose(RobotError):
    """A TCP pose the arm's inverse kinematics cannot reach within tolerance.

    ``str(error)`` reads like a compiler's message::

        program.prvd:7: pose (0.90, 0.00, 0.30 m; 0.0, 180.0, 0.0 deg) is out of reach of ur5e:
        IK stopped 0.142 m and 3.1 deg from it

    Attributes:
        pose: The pose as given: ``(position [m], rpy [deg])`` or a 4x4 ``T_world_tool``.
        position: Position of the pose in the world in [m], shape (3,).
        rpy_deg: Extrinsic X-Y-Z roll, pitch, yaw of the pose in [deg], shape (3,), as
            ``*.prvd`` text writes them (:mod:`prvd.geometry`).
        reason: Why it is out of reach, without the location (``"IK stopped ..."``).
        robot: Name of the arm.
        where: Program file (or other source) the pose came from, or None.
        line: 1-based program line the pose came from, or None.
    """

    def __init__(self, pose: tuple[Sequence[float], Sequence[float]] | np.ndarray, reason: str, *,
                 robot: str = "the arm", where: str | None = None, line: int | None = None):
        self.pose = pose
        self.reason = reason
        self.robot = robot
        self.where = where
        self.line = line
        if isinstance(pose, np.ndarray) and pose.shape == (4, 4):
            self.position = np.array(pose[:3, 3], dtype=float)
            self.rpy_deg = np.degrees(matrix_to_rpy(pose[:3, :3]))
        else:
            position, rpy_deg = pose
            self.position = np.array(position, dtype=float).reshape(3)
            self.rpy_deg = np.array(rpy_deg, dtype=float).reshape(3)
        x, y, z = self.position
        roll, pitch, yaw = (0.0 if math.isclose(a, 0.0, abs_tol=5e-2) else a for a in self.rpy_deg)
        super().__init__(
            f"{location_prefix(where, line)}pose ({x:.2f}, {y:.2f}, {z:.2f} m; "
            f"{roll:.1f}, {pitch:.1f}, {yaw:.1f} deg) is out of reach of {robot}: {reason}")

    def __reduce__(self):  # keep the attributes through pickling (multiprocessing).
        return (_rebuild_unreachable, (self.pose, self.reason, self.robot, self.where, self.line))


def _rebuild_unreachable(pose, reason, robot, where, line) -> UnreachablePose:
    return UnreachablePose(pose, reason, robot=robot, where=where, line=line)
