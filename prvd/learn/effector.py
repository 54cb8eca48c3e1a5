"""The two-finger gripper a robot would use, read off the glove's markers.

Per frame:

- TCP: the midpoint of the grip's markers (thumb and index), where a parallel gripper's jaws
  meet;
- aperture: the gap between the gripper's pads [m]: the distance between the thumb and index
  markers less the glove's grip standoff (``markers.json``'s ``grip``, :class:`prvd.Grip`);
- orientation: a right-handed frame at the TCP, x the approach, y the closing direction and
  z = x × y (the back of the hand for a right hand pinching palm down), that turns with the
  hand and not with its fingers.

The closing direction itself, thumb to index, turns in the hand as the pinch opens and
closes: thumb and index swing towards each other in the hand's flexion plane. On the
default set (``prvd generate`` defaults, 5 demos, truth markers against the truth palm pose)
a frame with y along thumb → index and x along wrist → TCP turns by 12–13° in the hand
between the open preshape and the closed pinch: 5.2° RMS, 6.9° at most about the best
constant offset. The orientation is therefore taken from the three marked points that stay
put in the hand while the fingers move (:func:`hand_frame`):

- the wrist marker, on the back of the palm;
- the TCP: thumb and index close on each other, so their midpoint stays within about 3 mm
  of its mean place in the hand (the thumb marker moves by 12 mm, the index by 8 mm);
- the ring marker: the pinch leaves the ring finger tucked, so it too stays within about 3 mm.

That frame has x from the wrist to the TCP and y along the component of ring → TCP
across x; it follows the hand to 1.4° RMS, 3.1° at most, on the same set. It is then turned
by one constant rotation per demonstration onto the closing direction of the closed pinch
(:func:`pinch_offset`): the chordal mean (:func:`chordal_mean`) of the rotation from the hand
frame to the thumb → index frame over the frames where the grip is closed (marker distance at
most its median: at rest and holding the object). So the program's y is the direction the
demonstrator closed the pinch on the object, and the frame does not turn as the fingers open
and close. The learned path built from it follows the hand to 1.3° RMS from truth markers and
1.4° from vision tracks on that set (``learn.json``'s ``orientation_against_truth``).
Without a ``ring`` marker (a glove with only thumb, index and wrist) the orientation is the
thumb → index frame.

Quaternions are (w, x, y, z) with signs kept continuous along the sequence.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from ..errors import PrvdError
from ..geometry import matrix_to_quaternion
from ..markers import Grip
from ..tracks import LOST, Tracks

# The marker that, with the wrist and the TCP, gives the hand's orientation: the ring finger
# stays tucked in the pinch (within about 3 mm of its place in the hand on the default set).
HAND_MARKER = "ring"
# Shorter than this [m], a direction between markers is taken as undefined.
_MIN_LENGTH = 1e-6


def continuous_quats(q: np.ndarray) -> np.ndarray:
    """Flips signs so that consecutive quaternions (N, 4) lie in the same hemisphere."""
    q = np.array(q, dtype=float)
    for k in range(1, len(q)):
        if np.dot(q[k], q[k - 1]) < 0:
            q[k] = -q[k]
    return q


def chordal_mean(R: np.ndarray) -> np.ndarray:
    """The chordal L2 mean (3, 3) of rotation matrices (N, 3, 3).

    The rotation nearest, in the Frobenius norm, to the sum of the matrices: the SVD
    projection of ``sum(R)`` onto SO(3) (Hartley, Trumpf, Dai & Li, "Rotation averaging",
    IJCV 103(3), 2013, Sec. 5.3). It minimises the sum of squared chordal distances
    ‖R_i − M‖_F, which for small spreads is the least-squares mean of the angles.
    """
    U, _, Vt = np.linalg.svd(np.sum(np.asarray(R, dtype=float), axis=0))
    D = np.diag([1.0, 1.0, np.sign(np.linalg.det(U @ Vt))])
    return U @ D @ Vt


def _unit(v: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Unit vectors of (N, 3) and where they are defined (N,)."""
    n = np.linalg.norm(v, axis=1)
    ok = np.isfinite(n) & (n > _MIN_LENGTH)
    return v / np.where(ok, n, 1.0)[:, None], ok


def _frame(x_dir: np.ndarray, y_dir: np.ndarray, keep: str) -> tuple[np.ndarray, np.ndarray]:
    """Right-handed frames (N, 3, 3), columns x, y, z = x × y, from two directions (N, 3).

    ``keep`` ("x" or "y") is the axis taken as given; the other is made orthogonal to it.
    Returns the frames and where they are defined (N,).
    """
    if keep == "x":
        x, ok = _unit(x_dir)
        y, ok2 = _unit(y_dir - (y_dir * x).sum(axis=1, keepdims=True) * x)
    else:
        y, ok = _unit(y_dir)
        x, ok2 = _unit(x_dir - (x_dir * y).sum(axis=1, keepdims=True) * y)
    return np.stack([x, y, np.cross(x, y)], axis=2), ok & ok2


def pinch_frame(thumb: np.ndarray, index: np.ndarray, wrist: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """The frame (N, 3, 3) of the pinch: y thumb → index, x wrist → TCP made orthogonal to y.

    Args:
        thumb: (N, 3) thumb marker [m].
        index: (N, 3) index marker [m].
        wrist: (N, 3) wrist marker [m].

    Returns:
        The frames (columns: the axes in the world) and where they are defined (N,).
    """
    return _frame(0.5 * (thumb + index) - wrist, index - thumb, keep="y")


def hand_frame(tcp: np.ndarray, wrist: np.ndarray, ring: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """The frame (N, 3, 3) of the hand: x wrist → TCP, y the part of ring → TCP across x.

    Args:
        tcp: (N, 3) TCP, the midpoint of the thumb and index markers [m].
        wrist: (N, 3) wrist marker [m].
        ring: (N, 3) ring marker [m].

    Returns:
        The frames (columns: the axes in the world) and where they are defined (N,).
    """
    return _frame(tcp - wrist, tcp - ring, keep="x")


def pinch_offset(R_hand: np.ndarray, R_pinch: np.ndarray, marker_distance: np.ndarray) -> np.ndarray:
    """The constant rotation (3, 3) from the hand frame to the closed pinch's frame.

    Args:
        R_hand: (N, 3, 3) hand frames, all defined.
        R_pinch: (N, 3, 3) pinch frames of the same frames.
        marker_distance: (N,) distance between the grip's markers [m].

    Returns:
        The chordal mean of ``R_hand^T R_pinch`` over the frames whose marker distance is at
        most its median (the closed grip).
    """
    closed = marker_distance <= np.median(marker_distance)
    return chordal_mean(np.einsum("nji,njk->nik", R_hand[closed], R_pinch[closed]))


@dataclass(frozen=True)
class EffectorTrajectory:
    """The gripper's path in one demonstration.

    Attributes:
        time: (F,) in [s].
        position: (F, 3) TCP in the world [m].
        quat: (F, 4) orientation (w, x, y, z).
        aperture: (F,) gap between the gripper's pads [m].
        valid: (F,) frames where the grip's markers and the wrist had an estimate.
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


def _interpolate_quats(
    time: np.ndarray, quat: np.ndarray, known: np.ndarray, wanted: np.ndarray
) -> np.ndarray:
    """``quat`` (F, 4) with the ``wanted`` frames not ``known`` interpolated from the known ones
    (componentwise on a sign-continuous sequence, then normalised)."""
    q = quat.copy()
    fill = wanted & ~known
    if fill.any():
        q[fill] = np.stack([np.interp(time[fill], time[known], quat[known, k]) for k in range(4)], axis=1)
        q[fill] /= np.linalg.norm(q[fill], axis=1, keepdims=True)
    return q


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

    Returns:
        The trajectory. A frame is valid where the grip's markers and the wrist are known;
        where only the ``ring`` marker is missing, the orientation is interpolated from the
        neighbouring frames.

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
    time = np.asarray(time, dtype=float)
    thumb, index, wrist = (positions[:, names.index(n)] for n in required)
    tcp = 0.5 * (thumb + index)
    distance = np.linalg.norm(index - thumb, axis=1)
    aperture = grip.pad_gap(distance)
    R_pinch, valid = pinch_frame(thumb, index, wrist)
    R, oriented = R_pinch, valid
    if HAND_MARKER in names and HAND_MARKER not in required:
        R_hand, hand_ok = hand_frame(tcp, wrist, positions[:, names.index(HAND_MARKER)])
        hand_ok &= valid
        if hand_ok.sum() >= 2:
            R = R_hand @ pinch_offset(R_hand[hand_ok], R_pinch[hand_ok], distance[hand_ok])
            oriented = hand_ok
    quat = np.full((len(time), 4), np.nan)
    if oriented.any():
        quat[oriented] = continuous_quats(matrix_to_quaternion(R[oriented]))
        quat = _interpolate_quats(time, quat, oriented, valid)
    return EffectorTrajectory(time, tcp, quat, aperture, valid)


def effector_from_tracks(tracks: Tracks, where: str = "", grip: Grip | None = None) -> EffectorTrajectory:
    """The gripper trajectory from ``tracks.npz``; frames with a lost marker are invalid."""
    pos = np.where((tracks.status == LOST)[..., None], np.nan, tracks.position)
    return effector_from_markers(tracks.time, pos, tracks.marker_names, where, grip)


def effector_from_truth(truth: dict, where: str = "", grip: Grip | None = None) -> EffectorTrajectory:
    """The gripper trajectory from ``truth.npz`` marker centres."""
    return effector_from_markers(truth["time"], truth["markers"], truth["marker_names"], where, grip)
