"""The workcell every task happens in: the table, its workspace, where a robot stands, and
the fixed view a person films an execution from.

The table's geometry is read from ``scenes/workcell/workcell.xml``, so the robot's IK
avoids the table that the physics simulates.
"""

from __future__ import annotations

from dataclasses import dataclass
from functools import lru_cache

import mujoco
import numpy as np

from ..errors import SceneError, UnknownNameError
from .scene import scenes_dir

# The workspace a camera rig must see whole: the central 0.6 m x 0.4 m of the table and
# 0.3 m above it, in the world frame [m].
WORKSPACE_MIN = np.array([-0.30, -0.20, 0.0])
WORKSPACE_MAX = np.array([0.30, 0.20, 0.30])

TABLETOP_GEOM = "tabletop"


def workspace_corners() -> np.ndarray:
    """The 8 corners (8, 3) of the workspace box in [m]."""
    idx = np.array([[i, j, k] for i in (0, 1) for j in (0, 1) for k in (0, 1)])
    return np.where(idx == 0, WORKSPACE_MIN, WORKSPACE_MAX)


@dataclass(frozen=True)
class Box:
    """An axis-aligned box: centre ``pos`` and half-sizes ``size`` in [m]."""

    pos: tuple[float, float, float]
    size: tuple[float, float, float]


@lru_cache(maxsize=1)
def tabletop() -> Box:
    """The table top's box as the workcell model has it."""
    model = mujoco.MjModel.from_xml_path(str(scenes_dir() / "workcell" / "workcell.xml"))
    try:
        geom = model.geom(TABLETOP_GEOM)
    except KeyError:
        raise SceneError(f"the workcell has no geom {TABLETOP_GEOM!r}") from None
    if geom.type[0] != mujoco.mjtGeom.mjGEOM_BOX:
        raise SceneError(f"the workcell's {TABLETOP_GEOM!r} is not a box")
    return Box(tuple(float(v) for v in geom.pos), tuple(float(v) for v in geom.size))


@dataclass(frozen=True)
class RobotBase:
    """Where an arm stands in the workcell.

    Attributes:
        position: Origin of the arm's base frame in the world [m].
        yaw: Rotation of the base about the world z axis [rad].
    """

    position: tuple[float, float, float]
    yaw: float

    @property
    def T_world_base(self) -> np.ndarray:
        """The (4, 4) transform of the base frame in the world."""
        c, s = np.cos(self.yaw), np.sin(self.yaw)
        T = np.eye(4)
        T[:3, :3] = [[c, -s, 0.0], [s, c, 0.0], [0.0, 0.0, 1.0]]
        T[:3, 3] = self.position
        return T


PLACEMENTS: dict[str, dict[str, RobotBase]] = {
    # On the table's edge at the demonstrator's side, facing the objects. The PUMA 560's
    # shoulder stands 0.67 m above its base, so its base is 0.30 m below the table top.
    "default": {
        "ur5e": RobotBase((0.0, -0.45, 0.0), -np.pi / 2),
        "puma560": RobotBase((0.0, -0.55, -0.30), np.pi / 2),
    },
    # A placement that brings the learned pick_place path close to a singularity of the arm:
    # the UR5e 15 cm nearer the objects, where reaching over the block nearly lines up its
    # wrist (smallest singular value about 0.04 against 0.14 at the default base).
    "singular": {
        "ur5e": RobotBase((0.05, -0.30, 0.0), -np.pi / 2),
    },
}


def robot_base(robot: str, placement: str = "default") -> RobotBase:
    """Where ``robot`` stands under ``placement`` ("default" or "singular").

    Raises:
        UnknownNameError: No such placement, or none defined for that robot.
    """
    if placement not in PLACEMENTS:
        raise UnknownNameError("placement", placement, PLACEMENTS)
    bases = PLACEMENTS[placement]
    if robot not in bases:
        raise UnknownNameError(f"robot for placement {placement!r}", robot, bases)
    return bases[robot]


# The fixed view an execution is filmed from: beside the demonstrator's stereo rig, looking at
# the workspace centre.
VIEW_CAMERA = "view"
VIEW_EYE = (-0.302, 0.486, 0.85)  # [m], where the default rig's left camera is
VIEW_TARGET = (0.0, -0.02, 0.06)  # [m]
VIEW_FOVY_DEG = 48.0


def as_base(base: RobotBase | tuple | None, robot: str) -> RobotBase:
    """``base`` as a :class:`RobotBase`: None is the robot's default placement, a tuple is
    (position [m], yaw [rad])."""
    if base is None:
        return robot_base(robot)
    if isinstance(base, RobotBase):
        return base
    position, yaw = base
    return RobotBase(tuple(float(v) for v in position), float(yaw))
