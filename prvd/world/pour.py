"""The ``pour`` task: grasp a cup of balls, pour them into a bowl, set the cup down upright.

The world is a square plastic cup (``scenes/objects/cup.xml``) holding ``N_BALLS`` glass
beads (``ball.xml``, each on its own free joint, laid out in a grid on the cup's bottom) and a
wide ceramic bowl (``bowl.xml``). The demonstrator lifts the cup, carries it over the bowl,
tilts it by more than 90° so that the beads roll out, turns it back and puts it down where it
stood. The cup's start and the bowl's place are fixed: :func:`pour_layout` gives the nominal
layout for any generator.

:class:`PourMonitor` judges a run from the final state: a ball is in the bowl when its centre
lies inside the bowl's ``interior`` site (the cylinder inside the walls, read from the
compiled model); the cup is upright when its axis is within ``UPRIGHT_TOLERANCE`` of the
vertical and it stands on the table (its bottom within ``SET_DOWN_HEIGHT`` of it). Success is
at least ``MIN_BALLS_FRACTION`` of the balls in the bowl and the cup upright on the table;
where it was set down is reported (``object_error_m``) but not judged. It also records the
largest tilt the cup reached, in [deg]. A call to :meth:`PourMonitor.step` costs a few
microseconds.
"""

from __future__ import annotations

import mujoco
import numpy as np

from .scene import ObjectPlacement
from .tasks import TaskLayout, TaskMonitor, TaskResult

CUP = (0.05, 0.05, 0.06)  # [m] full size of scenes/objects/cup.xml
CUP_BOTTOM = 0.003  # [m] thickness of the cup's bottom (cup.xml)
BALL_RADIUS = 0.005  # [m] scenes/objects/ball.xml
BOWL_HEIGHT = 0.048  # [m] full height of scenes/objects/bowl.xml
# A dozen beads in a 4 x 3 grid on the cup's 45 mm square floor, 11 mm apart (1 mm between
# neighbours and at least 1 mm from the walls): the task asks for at least ten.
BALL_GRID = (4, 3)
BALL_PITCH = 0.011  # [m]
N_BALLS = BALL_GRID[0] * BALL_GRID[1]

CUP_START = (0.10, -0.04)  # [m] world (x, y) of the cup's centre; it is set down there again
CUP_YAW = np.radians(-50.0)  # [rad]
BOWL_CENTRE = (-0.05, 0.07)  # [m] world (x, y) of the bowl

# Success: at least 3 of 4 balls in the bowl (9 of 12: a pour, not a lucky spill), and the cup
# upright on the table.
MIN_BALLS_FRACTION = 0.75
UPRIGHT_TOLERANCE = np.radians(10.0)  # [rad] largest angle of the cup's axis from vertical
SET_DOWN_HEIGHT = 0.005  # [m] largest height of the cup's bottom above the table


def ball_names(n: int = N_BALLS) -> tuple[str, ...]:
    """Names of the balls in the scene: ``ball_00``, ``ball_01``, ..."""
    return tuple(f"ball_{k:02d}" for k in range(n))


def pour_layout(rng: np.random.Generator | None = None) -> TaskLayout:
    """The pour task's layout (the nominal one whatever ``rng``): the cup with its balls, the
    bowl, and the cup's start as its goal."""
    cx, cy = CUP_START
    nx, ny = BALL_GRID
    c, s = np.cos(CUP_YAW), np.sin(CUP_YAW)
    balls = []
    for k, name in enumerate(ball_names()):
        # The grid in the cup's frame, turned with the cup.
        u, v = (k % nx - (nx - 1) / 2) * BALL_PITCH, (k // nx - (ny - 1) / 2) * BALL_PITCH
        x, y = float(cx + c * u - s * v), float(cy + s * u + c * v)
        # Resting on the cup's floor, 0.5 mm above it so that nothing starts in contact.
        balls.append(ObjectPlacement(name, "ball", (x, y, CUP_BOTTOM + BALL_RADIUS + 0.0005)))
    return TaskLayout(
        objects=(
            ObjectPlacement("cup", "cup", (cx, cy, CUP[2] / 2), yaw=CUP_YAW),
            ObjectPlacement("bowl", "bowl", (*BOWL_CENTRE, BOWL_HEIGHT / 2)),
            *balls,
        ),
        targets=(),
        manipulated="cup",
        object_size=CUP,
        goal=(cx, cy, 0.0),
    )


def bowl_of(layout: TaskLayout) -> ObjectPlacement:
    """The bowl of a pour layout (the object made from ``bowl.xml``)."""
    return next(o for o in layout.objects if o.model == "bowl")


def balls_of(layout: TaskLayout) -> tuple[ObjectPlacement, ...]:
    """The balls of a pour layout (the objects made from ``ball.xml``)."""
    return tuple(o for o in layout.objects if o.model == "ball")


def tilt_angle(xmat: np.ndarray) -> float:
    """Angle [rad] between a body's z axis and the world's vertical, from its (9,) ``xmat``."""
    return float(np.arccos(np.clip(np.asarray(xmat).reshape(3, 3)[2, 2], -1.0, 1.0)))


class PourMonitor(TaskMonitor):
    """Judges a pour: the balls in the bowl, the cup upright on the table.

    Args:
        layout: A pour layout (:func:`pour_layout`).
        model: The compiled scene holding its objects.
    """

    def __init__(self, layout: TaskLayout, model: mujoco.MjModel):
        super().__init__(layout, model)
        self.balls = np.array([model.body(f"{b.name}/").id for b in balls_of(layout)])
        self.interior = model.site(f"{bowl_of(layout).name}/interior").id
        self.radius, self.half_height = (float(v) for v in model.site_size[self.interior][:2])
        self.cup_interior = model.site(f"{layout.manipulated}/interior").id
        self.cup_half = np.asarray(model.site_size[self.cup_interior], float).copy()
        self.max_tilt = 0.0

    def step(self, data: mujoco.MjData) -> None:
        """Records the lift and the tilt of the cup at one scored step."""
        super().step(data)
        self.max_tilt = max(self.max_tilt, tilt_angle(data.xmat[self.body]))

    def balls_in_bowl(self, data: mujoco.MjData) -> np.ndarray:
        """(N,) bool: which balls have their centre inside the bowl's interior."""
        p = data.xpos[self.balls] - data.site_xpos[self.interior]
        local = p @ data.site_xmat[self.interior].reshape(3, 3)  # in the site's frame
        radial = np.linalg.norm(local[:, :2], axis=1)
        return (radial <= self.radius) & (np.abs(local[:, 2]) <= self.half_height)

    def balls_in_cup(self, data: mujoco.MjData) -> np.ndarray:
        """(N,) bool: which balls have their centre inside the cup's interior."""
        p = data.xpos[self.balls] - data.site_xpos[self.cup_interior]
        local = p @ data.site_xmat[self.cup_interior].reshape(3, 3)
        return np.all(np.abs(local) <= self.cup_half, axis=1)

    def result(self, data: mujoco.MjData) -> TaskResult:
        """The verdict from the final state: fraction of balls in the bowl, cup upright."""
        inside = self.balls_in_bowl(data)
        in_cup = self.balls_in_cup(data)
        fraction = float(inside.mean()) if len(inside) else 0.0
        cup = data.xpos[self.body]
        tilt = tilt_angle(data.xmat[self.body])
        # The lowest point of the cup's bottom face above the table.
        R = data.xmat[self.body].reshape(3, 3)
        half = np.asarray(self.layout.object_size) / 2
        corners = np.array([[sx * half[0], sy * half[1], -half[2]] for sx in (-1, 1) for sy in (-1, 1)])
        bottom = float((cup + corners @ R.T)[:, 2].min())
        upright = bool(tilt <= UPRIGHT_TOLERANCE and bottom <= SET_DOWN_HEIGHT)
        success = bool(fraction >= MIN_BALLS_FRACTION and upright)
        metrics = {
            "balls": float(len(inside)),
            "balls_in_bowl": float(inside.sum()),
            "balls_in_bowl_fraction": fraction,
            "balls_in_cup": float(in_cup.sum()),
            "balls_spilled": float(len(inside) - inside.sum() - in_cup.sum()),
            "cup_upright": float(upright),
            "cup_final_tilt_deg": float(np.degrees(tilt)),
            "cup_max_tilt_deg": float(np.degrees(self.max_tilt)),
            "cup_bottom_height_mm": 1e3 * bottom,
        }
        return TaskResult(success, self.layout.placement_error(cup), self.lift, metrics)
