"""What a task is: its objects, their layout, where the manipulated one must end, and how
success is judged.

The demonstrator (``prvd.sim``) scripts a person doing a task in this world; the robot
(``prvd.robot``) runs a program in the same world and is scored by the same criterion.
"""

from __future__ import annotations

from collections.abc import Callable, Sequence
from dataclasses import dataclass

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


BLOCK = (0.035, 0.035, 0.04)  # [m] full size of scenes/objects/block.xml


def _pick_place_layout() -> TaskLayout:
    return TaskLayout(
        objects=(ObjectPlacement("block", "block", (-0.12, -0.03, BLOCK[2] / 2)),),
        targets=(("goal", (0.13, 0.07, 0.0)),),
        manipulated="block",
        object_size=BLOCK,
        goal=(0.13, 0.07, 0.0),
    )


def _stack_layout() -> TaskLayout:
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
    """A task: its name, what it asks for, and its layout."""

    name: str
    description: str
    layout: Callable[[], TaskLayout]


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
