"""The marker-gloved hand: kinematic wrist, actuated fingers, grasp synergies.

The wrist follows a mocap target through a stiff weld (a few millimetres of lag at full
speed); the recorded wrist pose is the simulated palm's. Each finger joint
has a stiff position actuator; fingers therefore stop where they touch an object and squeeze
it with a force set by the actuator gain, and the object is held by friction alone.

A grasp is a one-parameter synergy: ``closure`` 0 is the open preshape of that grasp and 1 its
fully closed pose, joint angles interpolated linearly in between. The *aperture* is the
distance between the centres of the thumb and index markers, what a camera can measure;
the *pad gap* is the distance between the thumb and index finger pads, what touches the
object.
"""

from __future__ import annotations

from dataclasses import dataclass

import mujoco
import numpy as np

from ..errors import UnknownNameError
from ..markers import Grip, Marker, MarkerSet
from ..world import scenes_dir
from .scene import HAND_PREFIX, HAND_TARGET

# Pad gap [m] at which the grip's standoff is measured: the 35 mm blocks of the tasks.
GRIP_CALIBRATION_GAP = 0.035

FINGERS = ("index", "middle", "ring", "little")
FINGER_JOINTS = ("mcp", "pip", "dip")
THUMB_JOINTS = ("thumb_cmc_abd", "thumb_cmc_flex", "thumb_mcp", "thumb_ip")
JOINTS = tuple(f"{f}_{j}" for f in FINGERS for j in FINGER_JOINTS) + THUMB_JOINTS

# Marker geoms of the glove, in the label order of markers.json. Colours: Fig. 3 of the paper.
MARKER_GEOMS = {
    "thumb": "thumb_marker",
    "index": "index_marker",
    "middle": "middle_marker",
    "ring": "ring_marker",
    "wrist": "wrist_marker",
}


def _pose(index, middle, ring, little, thumb) -> np.ndarray:
    return np.array([*index, *middle, *ring, *little, *thumb], dtype=float)


# Key poses of the synergies, joint angles in [rad] in the order of JOINTS. The closed pinch
# puts the thumb pad on the index pad; it was found by least squares on the hand's kinematics.
RELAXED = _pose((0.35, 0.45, 0.3), (0.38, 0.45, 0.3), (0.45, 0.5, 0.35), (0.5, 0.5, 0.35),
                (0.0, 0.15, 0.1, 0.1))
GRIPS: dict[str, tuple[np.ndarray, np.ndarray]] = {
    # Precision pinch: thumb against index and middle fingertips; ring and little tucked.
    "pinch": (
        _pose((0.2, 0.3, 0.15), (0.25, 0.3, 0.15), (0.3, 0.4, 0.25), (0.45, 0.5, 0.35),
              (0.0, -0.35, 0.0, 0.0)),
        _pose((0.6, 0.7, 0.4), (0.65, 0.7, 0.4), (0.4, 0.5, 0.3), (0.6, 0.7, 0.5),
              (0.129, 0.586, -0.054, -0.3)),
    ),
    # Power wrap: every finger closes around the object.
    "wrap": (
        _pose((0.1, 0.15, 0.1), (0.1, 0.15, 0.1), (0.1, 0.15, 0.1), (0.1, 0.15, 0.1),
              (-0.5, -0.1, 0.0, 0.0)),
        _pose((1.3, 1.5, 1.1), (1.3, 1.5, 1.1), (1.3, 1.5, 1.1), (1.3, 1.5, 1.1),
              (0.1, 0.8, 0.6, 0.6)),
    ),
}


def grip_pose(grip: str, closure: float) -> np.ndarray:
    """Joint angles (16,) in [rad] of ``grip`` at ``closure`` in [0, 1]."""
    return grip_poses(grip, np.array([closure]))[0]


def grip_poses(grip: str, closures: np.ndarray) -> np.ndarray:
    """Joint angles (N, 16) in [rad] of ``grip`` at each closure (N,) in [0, 1]."""
    try:
        open_q, closed_q = GRIPS[grip]
    except KeyError:
        raise UnknownNameError("grip", grip, GRIPS) from None
    c = np.clip(np.asarray(closures, dtype=float), 0.0, 1.0)[:, None]
    return (1.0 - c) * open_q + c * closed_q


def glove_markers() -> MarkerSet:
    """The glove's marker set, read from ``scenes/hand/hand.xml``: colour and radius of each
    marker, and the grip's standoff.

    The standoff (thumb–index marker distance minus pad gap) grows from 33 mm with the hand
    wide open to 41 mm near a full pinch; it is taken where the pads are
    ``GRIP_CALIBRATION_GAP`` apart, the width of the blocks the tasks grasp, so that a learned
    aperture is right where the grasp happens.
    """
    model = mujoco.MjSpec.from_file(str(scenes_dir() / "hand" / "hand.xml")).compile()
    markers = []
    for name, geom in MARKER_GEOMS.items():
        g = model.geom(geom)
        rgba = model.mat_rgba[g.matid[0]] if g.matid[0] >= 0 else g.rgba
        markers.append(Marker(name, tuple(int(round(255 * c)) for c in rgba[:3]), float(g.size[0])))
    data = mujoco.MjData(model)
    joint_qpos = np.array([model.joint(j).qposadr[0] for j in JOINTS])
    marker_ids = [model.geom(MARKER_GEOMS[n]).id for n in ("thumb", "index")]
    tip_ids = [model.site(n).id for n in ("thumb_tip", "index_tip")]
    distances, gaps = [], []
    for c in np.linspace(0.0, 1.0, 201):
        data.qpos[joint_qpos] = grip_pose("pinch", c)
        mujoco.mj_kinematics(model, data)
        distances.append(np.linalg.norm(np.subtract(*data.geom_xpos[marker_ids])))
        gaps.append(np.linalg.norm(np.subtract(*data.site_xpos[tip_ids])))
    distances, gaps = np.array(distances), np.array(gaps)
    order = np.argsort(gaps)
    standoff = float(np.interp(GRIP_CALIBRATION_GAP, gaps[order], (distances - gaps)[order]))
    return MarkerSet(tuple(markers), Grip(("thumb", "index"), round(standoff, 5)))


@dataclass(frozen=True)
class HandPose:
    """Wrist pose and finger joint angles of the hand at one instant.

    Attributes:
        wrist_pos: (3,) wrist position in the world in [m].
        wrist_quat: (4,) wrist orientation (w, x, y, z).
        joints: (16,) finger joint targets in [rad], ordered as ``JOINTS``.
    """

    wrist_pos: np.ndarray
    wrist_quat: np.ndarray
    joints: np.ndarray


class GlovedHand:
    """Handle on the hand inside a compiled scene.

    Args:
        model: A model composed by :func:`prvd.sim.scene.compose_demo_scene`.
        data: Its data.
    """

    def __init__(self, model: mujoco.MjModel, data: mujoco.MjData):
        self.model, self.data = model, data
        self.mocap_id = int(model.body(HAND_TARGET).mocapid[0])
        self.palm_id = model.body(HAND_PREFIX + "palm").id
        self.free_qpos = model.joint(HAND_PREFIX + "free/").qposadr[0]
        self.joint_qpos = np.array([model.joint(HAND_PREFIX + j).qposadr[0] for j in JOINTS])
        self.actuator_ids = np.array([model.actuator(HAND_PREFIX + j).id for j in JOINTS])
        self.marker_geom_ids = np.array(
            [model.geom(HAND_PREFIX + g).id for g in MARKER_GEOMS.values()]
        )
        self.thumb_tip = model.site(HAND_PREFIX + "thumb_tip").id
        self.index_tip = model.site(HAND_PREFIX + "index_tip").id
        self._tables: dict[str, tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]] = {}

    # Commands.
    def set_wrist_pose(self, pos: np.ndarray, quat: np.ndarray) -> None:
        """Places the wrist (mocap) at ``pos`` [m] with orientation ``quat`` (w, x, y, z)."""
        self.data.mocap_pos[self.mocap_id] = pos
        self.data.mocap_quat[self.mocap_id] = np.asarray(quat) / np.linalg.norm(quat)

    def set_joint_targets(self, joints: np.ndarray) -> None:
        """Finger joint targets (16,) in [rad] for the position actuators."""
        self.data.ctrl[self.actuator_ids] = joints

    def set_grip(self, closure: float, grip: str = "pinch") -> None:
        """Preshape or close the hand: ``closure`` in [0, 1] of the synergy ``grip``."""
        self.set_joint_targets(grip_pose(grip, closure))

    def set_aperture(self, aperture: float, grip: str = "pinch") -> None:
        """Commands the closure whose unobstructed thumb–index aperture is ``aperture`` [m]."""
        self.set_grip(self.closure_for_aperture(aperture, grip), grip)

    def apply(self, pose: HandPose) -> None:
        self.set_wrist_pose(pose.wrist_pos, pose.wrist_quat)
        self.set_joint_targets(pose.joints)

    # Measurements.
    def marker_positions(self) -> np.ndarray:
        """World positions (5, 3) of the marker centres in [m], in markers.json order."""
        return self.data.geom_xpos[self.marker_geom_ids].copy()

    def aperture(self) -> float:
        """Measured distance between the thumb and index marker centres in [m]."""
        p = self.data.geom_xpos[self.marker_geom_ids[:2]]
        return float(np.linalg.norm(p[0] - p[1]))

    def wrist_pose(self) -> np.ndarray:
        """(7,) wrist position [m] and quaternion (w, x, y, z)."""
        return np.concatenate([self.data.xpos[self.palm_id], self.data.xquat[self.palm_id]])

    def place(self, pos: np.ndarray, quat: np.ndarray) -> None:
        """Teleports both the wrist target and the simulated palm (use before the first step)."""
        self.set_wrist_pose(pos, quat)
        self.data.qpos[self.free_qpos : self.free_qpos + 3] = pos
        self.data.qpos[self.free_qpos + 3 : self.free_qpos + 7] = self.data.mocap_quat[self.mocap_id]

    # Kinematic tables of a synergy, computed once on scratch data.
    def synergy_table(self, grip: str = "pinch"):
        """(closure, aperture [m], pad gap [m], TCP in the wrist frame (n, 3) [m]) of ``grip``.

        The TCP is the midpoint of the thumb and index pads.
        """
        if grip not in self._tables:
            scratch = mujoco.MjData(self.model)
            scratch.qpos[self.free_qpos : self.free_qpos + 7] = (0, 0, 0, 1, 0, 0, 0)
            closures = np.linspace(0.0, 1.0, 201)
            apertures, gaps, tcps = [], [], []
            for c in closures:
                scratch.qpos[self.joint_qpos] = grip_pose(grip, c)
                mujoco.mj_kinematics(self.model, scratch)
                m = scratch.geom_xpos[self.marker_geom_ids[:2]]
                s = scratch.site_xpos[[self.thumb_tip, self.index_tip]]
                apertures.append(np.linalg.norm(m[0] - m[1]))
                gaps.append(np.linalg.norm(s[0] - s[1]))
                tcps.append(s.mean(axis=0))
            self._tables[grip] = (closures, np.array(apertures), np.array(gaps), np.array(tcps))
        return self._tables[grip]

    def closure_for_aperture(self, aperture: float, grip: str = "pinch") -> float:
        closures, apertures, _, _ = self.synergy_table(grip)
        order = np.argsort(apertures)
        return float(np.interp(aperture, apertures[order], closures[order]))

    def closure_for_gap(self, gap: float, grip: str = "pinch") -> float:
        """Closure at which the thumb and index pads are ``gap`` [m] apart."""
        closures, _, gaps, _ = self.synergy_table(grip)
        order = np.argsort(gaps)
        return float(np.interp(gap, gaps[order], closures[order]))

    def tcp_in_wrist(self, closure: float, grip: str = "pinch") -> np.ndarray:
        """TCP (3,) in the wrist frame [m] at ``closure``."""
        closures, _, _, tcps = self.synergy_table(grip)
        return np.array([np.interp(closure, closures, tcps[:, k]) for k in range(3)])
