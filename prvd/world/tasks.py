"""What a task is: its objects, their layout, where the manipulated one must end, and how
success is judged.

The demonstrator (``prvd.sim``) scripts a person doing a task in this world; the robot
(``prvd.robot``) runs a program in the same world and is scored by the same criterion. A
run is judged by the task's :class:`TaskMonitor`: made once the scene is compiled, told the
state at every scored step (:meth:`TaskMonitor.step`), and asked for the verdict once the
objects have settled (:meth:`TaskMonitor.result`).
"""

from __future__ import annotations

from collections.abc import Callable, Sequence
from dataclasses import dataclass, field

import mujoco
import numpy as np

from ..errors import UnknownNameError
from .scene import ObjectPlacement

# Success: the manipulated object's bottom face ends within GOAL_TOLERANCE of its goal, and
# it was lifted clear of the table on the way (a block pushed along the table is no pick).
GOAL_TOLERANCE = 0.015  # [m]
MIN_LIFT = 0.03  # [m]


@dataclass(frozen=True)
class TaskLayout:
    """Where the objects of a task are and where the manipulated one must end up.

    Attributes:
        objects: Objects of the scene.
        targets: Target pads drawn on the table (name, position [m]).
        manipulated: Name of the object the hand moves.
        object_size: Full size (3,) of the manipulated object in [m].
        goal: Where the centre of the manipulated object's bottom face must end [m].
        goal_tolerance: Largest distance [m] of that centre from ``goal`` that counts as a success.
        min_lift: Least height [m] the object must be lifted for a success.
    """

    objects: tuple[ObjectPlacement, ...]
    targets: tuple[tuple[str, tuple[float, float, float]], ...]
    manipulated: str
    object_size: tuple[float, float, float]
    goal: tuple[float, float, float]
    goal_tolerance: float = GOAL_TOLERANCE
    min_lift: float = MIN_LIFT

    def placement_error(self, object_position: Sequence[float]) -> float:
        """Distance [m] of the object's bottom face centre from the goal, given the position
        [m] of the object's frame (its centre)."""
        bottom = np.asarray(object_position, float) - [0.0, 0.0, self.object_size[2] / 2]
        return float(np.linalg.norm(bottom - np.asarray(self.goal, float)))

    def succeeded(self, object_position: Sequence[float], lift: float) -> bool:
        """The task's success criterion: the object at its goal, having been lifted ``lift`` [m]."""
        return self.placement_error(object_position) < self.goal_tolerance and lift > self.min_lift


@dataclass(frozen=True)
class TaskResult:
    """The verdict on one run of a task.

    Attributes:
        success: The task's criterion held.
        object_error_m: Distance [m] of the manipulated object from its goal at the end.
        object_lifted_m: Highest the manipulated object rose above its start [m].
        metrics: Further task-specific measures, units in the keys (``balls_in_bowl_fraction``,
            ``insertion_depth_mm``, ...).
    """

    success: bool
    object_error_m: float
    object_lifted_m: float
    metrics: dict[str, float] = field(default_factory=dict)


class TaskMonitor:
    """Watches a pick-and-place run: how high the manipulated object went, where it ended.

    Args:
        layout: The task's layout.
        model: The compiled scene (demonstrator's or robot's) holding the layout's objects.
    """

    def __init__(self, layout: TaskLayout, model: mujoco.MjModel):
        self.layout = layout
        self.body = model.body(f"{layout.manipulated}/").id
        self.z0: float | None = None
        self.lift = 0.0

    def step(self, data: mujoco.MjData) -> None:
        """Records the state at one scored step."""
        z = float(data.xpos[self.body][2])
        if self.z0 is None:
            self.z0 = z
        self.lift = max(self.lift, z - self.z0)

    def result(self, data: mujoco.MjData) -> TaskResult:
        """The verdict, from the final (settled) state."""
        position = data.xpos[self.body]
        return TaskResult(self.layout.succeeded(position, self.lift), self.layout.placement_error(position),
                          self.lift)


BLOCK = (0.035, 0.035, 0.04)  # [m] full size of scenes/objects/block.xml


def _pick_place_layout(rng: np.random.Generator | None = None) -> TaskLayout:
    return TaskLayout(
        objects=(ObjectPlacement("block", "block", (-0.12, -0.03, BLOCK[2] / 2)),),
        targets=(("goal", (0.13, 0.07, 0.0)),),
        manipulated="block",
        object_size=BLOCK,
        goal=(0.13, 0.07, 0.0),
    )


def _stack_layout(rng: np.random.Generator | None = None) -> TaskLayout:
    base = (0.11, 0.05, 0.02)  # centre of scenes/objects/base_block.xml, 40 mm tall
    return TaskLayout(
        objects=(
            ObjectPlacement("block", "block", (-0.11, -0.05, BLOCK[2] / 2)),
            ObjectPlacement("base", "base_block", base),
        ),
        targets=(),
        manipulated="block",
        object_size=BLOCK,
        goal=(base[0], base[1], 0.04),
    )


@dataclass(frozen=True)
class Task:
    """A task: its name, what it asks for, its layout and how a run of it is judged.

    Attributes:
        name: The task's name.
        description: What it asks for, in a phrase.
        layout: The layout: the nominal one for None, else one drawn with the generator.
        monitor: Makes the monitor that judges a run in a compiled scene.
    """

    name: str
    description: str
    layout: Callable[[np.random.Generator | None], TaskLayout]
    monitor: Callable[[TaskLayout, mujoco.MjModel], TaskMonitor] = TaskMonitor


TASKS: dict[str, Task] = {
    "pick_place": Task("pick_place", "pick the block up and put it on the target pad", _pick_place_layout),
    "stack": Task("stack", "pick the small block up and stack it on the base block", _stack_layout),
}


def get_task(name: str) -> Task:
    """The task called ``name``; raises :class:`UnknownNameError` listing the valid ones."""
    try:
        return TASKS[name]
    except KeyError:
        raise UnknownNameError("task", name, TASKS) from None
