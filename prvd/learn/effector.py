"""The two-finger gripper a robot would use, read off the glove's markers.

Per frame, from the thumb, index and wrist markers:

- TCP: the midpoint of the thumb and index markers, where a parallel gripper's jaws meet;
- aperture: the gap between the gripper's pads [m]: the distance between the thumb and index
  markers less the glove's grip standoff (``markers.json``'s ``grip``, :class:`prvd.Grip`);
- orientation: a right-handed frame at the TCP whose
  y axis is the closing direction, from the thumb to the index marker;
  x axis is the approach direction, from the wrist towards the TCP, made orthogonal to y;
  z axis is x × y (the back of the hand for a right hand pinching palm down).

Quaternions are (w, x, y, z) with signs kept continuous along the sequence.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from ..errors import PrvdError
from ..geometry import matrix_to_quaternion
from ..markers import Grip
from ..tracks import LOST, Tracks


def continuous_quats(q: np.ndarray) -> np.ndarray:
    """Flips signs so that consecutive quaternions (N, 4) lie in the same hemisphere."""
    q = np.array(q, dtype=float)
    for k in range(1, len(q)):
        if np.dot(q[k], q[k - 1]) < 0:
            q[k] = -q[k]
    return q


@dataclass(frozen=True)
class EffectorTrajectory:
    """The gripper's path in one demonstration.

    Attributes:
        time: (F,) in [s].
        position: (F, 3) TCP in the world [m].
        quat: (F, 4) orientation (w, x, y, z).
        aperture: (F,) gap between the gripper's pads [m].
        valid: (F,) frames where all three markers had an estimate.
    """

    time: np.ndarray
    position: np.ndarray
    quat: np.ndarray
    aperture: np.ndarray
    valid: np.ndarray

    def valid_only(self) -> EffectorTrajectory:
        v = self.valid
        return EffectorTrajectory(self.time[v], self.position[v], self.quat[v], self.aperture[v],
                                  self.valid[v])


def effector_from_markers(
    time: np.ndarray, positions: np.ndarray, names, where: str = "", grip: Grip | None = None
) -> EffectorTrajectory:
    """The gripper trajectory from marker positions (F, M, 3) named ``names``.

    Args:
        time: (F,) frame times [s].
        positions: (F, M, 3) marker centres in the world [m]; NaN where unknown.
        names: The M marker names.
        where: Name of the source in error messages.
        grip: The glove's grip: which markers are the jaws and their standoff; thumb and
            index with no standoff when None.

    Raises:
        PrvdError: A required marker (the grip's two and the wrist) is missing from ``names``.
    """
    grip = grip or Grip()
    required = (*grip.markers, "wrist")
    names = [str(n) for n in names]
    missing = [n for n in required if n not in names]
    if missing:
        raise PrvdError(f"{where or 'markers'}: the gripper needs markers {', '.join(required)}; "
                        f"missing {', '.join(missing)} (have {', '.join(names)})")
    thumb, index, wrist = (positions[:, names.index(n)] for n in required)
    tcp = 0.5 * (thumb + index)
    closing = index - thumb
    distance = np.linalg.norm(closing, axis=1)
    aperture = grip.pad_gap(distance)
    valid = np.isfinite(tcp).all(axis=1) & np.isfinite(wrist).all(axis=1) & (distance > 1e-6)
    y = closing / np.where(distance > 0, distance, 1.0)[:, None]
    a = tcp - wrist
    x = a - (a * y).sum(axis=1, keepdims=True) * y
    nx = np.linalg.norm(x, axis=1)
    valid &= nx > 1e-6
    x = x / np.where(nx > 0, nx, 1.0)[:, None]
    z = np.cross(x, y)
    R = np.stack([x, y, z], axis=2)  # columns: the frame's axes in the world
    quat = np.full((len(time), 4), np.nan)
    if valid.any():
        quat[valid] = continuous_quats(matrix_to_quaternion(R[valid]))
    return EffectorTrajectory(np.asarray(time, float), tcp, quat, aperture, valid)


def effector_from_tracks(tracks: Tracks, where: str = "", grip: Grip | None = None) -> EffectorTrajectory:
    """The gripper trajectory from ``tracks.npz``; frames with a lost marker are invalid."""
    pos = np.where((tracks.status == LOST)[..., None], np.nan, tracks.position)
    return effector_from_markers(tracks.time, pos, tracks.marker_names, where, grip)


def effector_from_truth(truth: dict, where: str = "", grip: Grip | None = None) -> EffectorTrajectory:
    """The gripper trajectory from ``truth.npz`` marker centres."""
    return effector_from_markers(truth["time"], truth["markers"], truth["marker_names"], where, grip)
