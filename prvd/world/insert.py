"""The ``insert`` task: pick up a square peg and insert it into a square hole turned 45° from it.

The world is a 20 mm square wooden peg, 80 mm tall (``scenes/objects/peg.xml``), standing on
the table, and a steel block (``hole_block.xml``) with a 23 mm square through hole: 3 mm of
clearance over 28 mm of depth, below a 7 mm lead-in chamfer. The block stands turned by
``HOLE_YAW`` about the vertical, so the demonstrator turns the wrist by 45° on the way (a
square's faces repeat every 90°: 45° is the largest turn it can need). :func:`insert_layout`
gives the nominal layout for any generator.

The chamfer is wide because a robot's parallel gripper does not hold the peg as the glove did:
it closes along the line between the thumb and index *markers*, which in the glove's pinch
is turned about 14° from the line between the finger pads, and centres the peg between its
pads where the markers' midpoint lies about 6 mm from the pads' (measured on the nominal
layout, 2 demonstrations: the peg ends 7.5 mm and 14° off the hole's axis). The chamfer's
37 mm mouth takes a peg that far off and turns and centres it (the gripper's fingers give).

:class:`InsertMonitor` judges a run:

- *depth*: how far the peg's lowest point is below the hole's mouth (the lower edge of the
  chamfer, the top of the block's ``hole`` site), counted only when the centre of the peg's
  bottom face is inside the hole (within ``AXIS_TOLERANCE`` of the clearance the hole leaves
  it);
- *force*: the largest net contact force [N] the block and the table (the hole's bottom)
  exert on the peg while it is over the hole, summed over their contacts
  (:func:`mujoco.mj_contactForce`, turned into the world frame).

Success is a depth of at least ``MIN_DEPTH`` with the force never above ``FORCE_BOUND``.

The bound, 25 N, is what the robot's grasp can pass along the peg before the peg slips in
it: the fingers squeeze with their servo force, 800 N/m × 10 mm = 8 N each (``robots/*/``:
kp 800, closed to 0 on a 20 mm peg), and with the pads' friction of 1.5 hold at most
2 × 1.5 × 8 = 24 N. An insertion guided by the chamfer stays well under it (about 15 N on
the nominal layout, on both arms: centring the peg 6 mm against the fingers' 1600 N/m
sideways, down a 45° chamfer with a friction of 0.5); a force above it means the peg was
wedged: the walls pinched it sideways, or the fingers or the tool pressed it into the block
or the table. A call to :meth:`InsertMonitor.step` costs about 2 µs per contact in the scene.
"""

from __future__ import annotations

import mujoco
import numpy as np

from .scene import ObjectPlacement
from .tasks import TaskLayout, TaskMonitor, TaskResult
from .workcell import TABLETOP_GEOM

PEG = (0.020, 0.020, 0.08)  # [m] full size of scenes/objects/peg.xml
HOLE_BLOCK_HEIGHT = 0.035  # [m] scenes/objects/hole_block.xml
PEG_START = (-0.10, -0.03)  # [m] world (x, y) of the peg's centre
HOLE_CENTRE = (0.10, 0.05)  # [m] world (x, y) of the hole's axis
HOLE_YAW = np.pi / 4  # [rad] the block's yaw; the peg starts at yaw 0

MIN_DEPTH = 0.020  # [m] the task's least insertion depth below the hole's mouth
FORCE_BOUND = 25.0  # [N] largest contact force on the peg allowed (module docstring)
# The peg's axis counts as inside the hole up to this much beyond the clearance the hole
# leaves it (1.5 mm each side), for the contacts' soft penetration.
AXIS_TOLERANCE = 0.0005  # [m]


def insert_layout(rng: np.random.Generator | None = None) -> TaskLayout:
    """The insert task's layout (the nominal one whatever ``rng``): the peg, the block with
    the hole, and the hole's bottom (on the table) as the peg's goal."""
    return TaskLayout(
        objects=(
            ObjectPlacement("peg", "peg", (*PEG_START, PEG[2] / 2)),
            ObjectPlacement("hole_block", "hole_block", (*HOLE_CENTRE, HOLE_BLOCK_HEIGHT / 2), yaw=HOLE_YAW),
        ),
        targets=(),
        manipulated="peg",
        object_size=PEG,
        goal=(*HOLE_CENTRE, 0.0),
    )


def block_of(layout: TaskLayout) -> ObjectPlacement:
    """The block with the hole of an insert layout (the object made from ``hole_block.xml``)."""
    return next(o for o in layout.objects if o.model == "hole_block")


def square_yaw_error(a: float, b: float) -> float:
    """Smallest angle [rad] between two yaws of a square (faces every 90°), in [0, π/4]."""
    d = (a - b) % (np.pi / 2)
    return float(min(d, np.pi / 2 - d))


class InsertMonitor(TaskMonitor):
    """Judges an insertion: the peg's depth in the hole and the contact force on it.

    Args:
        layout: An insert layout (:func:`insert_layout`).
        model: The compiled scene holding its objects.
    """

    def __init__(self, layout: TaskLayout, model: mujoco.MjModel):
        super().__init__(layout, model)
        self.model = model
        block = model.body(f"{block_of(layout).name}/").id
        self.hole = model.site(f"{block_of(layout).name}/hole").id
        self.hole_half = np.asarray(model.site_size[self.hole], float).copy()
        roots = model.body_rootid[model.geom_bodyid]
        self.peg_geoms = {g for g in range(model.ngeom) if roots[g] == self.body}
        peg_geom = min(self.peg_geoms)
        self.peg_half = np.asarray(model.geom_size[peg_geom], float).copy()
        self.environment = {g for g in range(model.ngeom) if roots[g] == block}
        self.environment.add(model.geom(TABLETOP_GEOM).id)
        self.max_force = 0.0
        self._wrench = np.zeros(6)

    def _hole_frame(self, data: mujoco.MjData, p: np.ndarray) -> np.ndarray:
        """Points (..., 3) [m] in the hole site's frame."""
        return (p - data.site_xpos[self.hole]) @ data.site_xmat[self.hole].reshape(3, 3)

    def over_hole(self, data: mujoco.MjData) -> bool:
        """The peg's centre is within its own half-diagonal and 5 mm of the hole's footprint."""
        local = self._hole_frame(data, data.xpos[self.body])
        reach = self.hole_half[:2] + np.linalg.norm(self.peg_half[:2]) + 0.005
        return bool(np.all(np.abs(local[:2]) <= reach))

    def contact_force(self, data: mujoco.MjData) -> float:
        """Norm [N] of the net force the block and the table exert on the peg now."""
        total = np.zeros(3)
        for i in range(data.ncon):
            c = data.contact[i]
            g1, g2 = int(c.geom1), int(c.geom2)
            if g1 in self.peg_geoms and g2 in self.environment:
                sign = -1.0  # the contact force acts on geom2; the peg is geom1
            elif g2 in self.peg_geoms and g1 in self.environment:
                sign = 1.0
            else:
                continue
            mujoco.mj_contactForce(self.model, data, i, self._wrench)
            total += sign * (c.frame.reshape(3, 3).T @ self._wrench[:3])
        return float(np.linalg.norm(total))

    def step(self, data: mujoco.MjData) -> None:
        """Records the lift and, over the hole, the contact force on the peg."""
        super().step(data)
        if self.over_hole(data):
            self.max_force = max(self.max_force, self.contact_force(data))

    def depth(self, data: mujoco.MjData) -> tuple[float, float]:
        """(depth [m] of the peg's lowest point below the hole's mouth, 0 unless the centre of
        its bottom face is inside the hole; offset [m] of that centre from the hole's axis)."""
        R = data.xmat[self.body].reshape(3, 3)
        h = self.peg_half
        corners = np.array([[sx * h[0], sy * h[1], -h[2]] for sx in (-1, 1) for sy in (-1, 1)])
        lowest = float((data.xpos[self.body] + corners @ R.T)[:, 2].min())
        mouth = float(data.site_xpos[self.hole][2] + self.hole_half[2])
        # The bottom face's centre: a peg leaning in the hole (at most atan(3 / 28) = 6°) has
        # its centre, higher up, further off the axis than the hole's clearance.
        bottom = self._hole_frame(data, data.xpos[self.body] - R[:, 2] * h[2])
        offset = float(np.linalg.norm(bottom[:2]))
        inside = bool(np.all(np.abs(bottom[:2]) <= self.hole_half[:2] - h[:2] + AXIS_TOLERANCE))
        return (max(mouth - lowest, 0.0) if inside else 0.0), offset

    def result(self, data: mujoco.MjData) -> TaskResult:
        """The verdict from the final state and the force recorded on the way."""
        depth, offset = self.depth(data)
        peg_yaw = float(np.arctan2(data.xmat[self.body][3], data.xmat[self.body][0]))
        hole = data.site_xmat[self.hole]
        hole_yaw = float(np.arctan2(hole[3], hole[0]))
        success = bool(depth >= MIN_DEPTH and self.max_force <= FORCE_BOUND)
        metrics = {
            "insertion_depth_mm": 1e3 * depth,
            "min_insertion_depth_mm": 1e3 * MIN_DEPTH,
            "max_contact_force_n": self.max_force,
            "contact_force_bound_n": FORCE_BOUND,
            "peg_bottom_offset_mm": 1e3 * offset,
            "peg_yaw_error_deg": float(np.degrees(square_yaw_error(peg_yaw, hole_yaw))),
        }
        position = data.xpos[self.body]
        return TaskResult(success, self.layout.placement_error(position), self.lift, metrics)
