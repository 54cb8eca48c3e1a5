"""What a task is: its objects, their layout, where the manipulated one must end, and how
success is judged.

The demonstrator (``prvd.sim``) scripts a person doing a task in this world; the robot
(``prvd.robot``) runs a program in the same world and is scored by the same criterion. A
run is judged by the task's :class:`TaskMonitor`: made once the scene is compiled, told the
state at every scored step (:meth:`TaskMonitor.step`), and asked for the verdict once the
objects have settled (:meth:`TaskMonitor.result`).

Layouts. ``Task.layout(None)`` is the task's nominal layout; ``Task.layout(rng)`` draws one
from a generator (``prvd generate --layout-seed N`` seeds it), for ``pick_place`` and
``stack`` within these regions of the table, world (x, y) in [m]:

- the block starts in ``PICK_REGION`` x ∈ [-0.20, -0.05], y ∈ [-0.10, 0.06];
- the goal (the target pad's centre, or the base block's for ``stack``) lies in
  ``PLACE_REGION`` x ∈ [0.05, 0.20], y ∈ [-0.06, 0.12], at least ``MIN_TRAVEL`` = 0.15 m
  from the start;
- the block is square in plan, ``BLOCK_WIDTH_RANGE`` 30–40 mm wide and
  ``BLOCK_HEIGHT_RANGE`` 36–46 mm tall (the nominal 35 x 35 x 40 mm lies inside): the glove
  opens its pads 28 mm wider than the block, at most 68 mm, well inside its 133 mm reach,
  and so does the gripper inside its 85 mm stroke; the script grasps 22 mm above the bottom,
  below the top of the lowest block;
- the block's colour (and the base block's) is drawn in sRGB and kept at least
  ``MARKER_COLOUR_DISTANCE`` = 100 levels (Euclidean, 0–255, the space the vision stage
  clusters in) from every glove marker colour of ``scenes/hand/hand.xml``: the nominal wooden
  block is 107 from the nearest, the red marker.

Both regions lie inside the workspace every rig is aimed at (``WORKSPACE_MIN``/``MAX`` of
:mod:`prvd.world.workcell`); the hand comes from the demonstrator's edge (-y) and carries
from left (-x) to right (+x), as in the nominal layouts. Their corners are reached with the
tool pointing down, at grasp height and 15 cm above, by both arms at their default
placements (``tests/test_layout.py``). A layout goes into each demo's ``meta.json`` as
:meth:`TaskLayout.to_json`, so the robot can execute in the layout it was shown.
"""

from __future__ import annotations

import math
from collections.abc import Callable, Sequence
from dataclasses import MISSING, dataclass, field, fields
from functools import lru_cache

import mujoco
import numpy as np

from ..errors import SceneError, UnknownNameError
from .scene import ObjectPlacement, scenes_dir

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

    def to_json(self) -> dict:
        """The layout as a JSON-able dict (lengths in [m], angles in [rad], colours in [0, 1]);
        :meth:`from_json` reads it back exactly."""
        doc: dict = {}
        for f in fields(self):
            value = getattr(self, f.name)
            if f.name == "objects":
                value = [{"name": o.name, "model": o.model, "pos": list(o.pos), "yaw": o.yaw,
                          "size": None if o.size is None else list(o.size),
                          "rgba": None if o.rgba is None else list(o.rgba)} for o in value]
            elif f.name == "targets":
                value = [{"name": name, "pos": list(pos)} for name, pos in value]
            doc[f.name] = _jsonable(value)
        return doc

    @classmethod
    def from_json(cls, doc: dict, where: str = "layout") -> TaskLayout:
        """A layout from :meth:`to_json`'s dict.

        Args:
            doc: The dict.
            where: Where it comes from (``demo_000/meta.json: layout``), for error messages.

        Raises:
            SceneError: A key is unknown or missing, or a value has the wrong shape or type;
                the message names the key.
        """
        if not isinstance(doc, dict):
            raise SceneError(f"{where}: a layout is a JSON object, got {type(doc).__name__}")
        known = {f.name: f for f in fields(cls)}
        unknown = sorted(set(doc) - set(known))
        if unknown:
            raise SceneError(f"{where}: unknown layout keys {unknown}; valid: {', '.join(known)}")
        kwargs = {}
        for name, f in known.items():
            if name not in doc:
                if f.default is MISSING and f.default_factory is MISSING:
                    raise SceneError(f"{where}: the layout has no {name!r}")
                continue
            value, at = doc[name], f"{where}: {name}"
            if name == "objects":
                items = enumerate(_list(value, at))
                kwargs[name] = tuple(_object_from_json(o, f"{at}[{i}]") for i, o in items)
            elif name == "targets":
                items = enumerate(_list(value, at))
                kwargs[name] = tuple(_target_from_json(t, f"{at}[{i}]") for i, t in items)
            elif name == "manipulated":
                kwargs[name] = _string(value, at)
            elif name in ("object_size", "goal"):
                kwargs[name] = _vector(value, 3, at)
            elif name in ("goal_tolerance", "min_lift"):
                kwargs[name] = _number(value, at)
            else:  # a field a subclass adds: JSON lists come back as tuples
                kwargs[name] = _tuples(value)
        layout = cls(**kwargs)
        if layout.manipulated not in [o.name for o in layout.objects]:
            raise SceneError(f"{where}: manipulated object {layout.manipulated!r} is not among the objects "
                             f"{[o.name for o in layout.objects]}")
        return layout



def _jsonable(value):
    if isinstance(value, (tuple, list)):
        return [_jsonable(v) for v in value]
    if isinstance(value, dict):
        return {k: _jsonable(v) for k, v in value.items()}
    if isinstance(value, (np.floating, np.integer)):
        return value.item()
    return value


def _tuples(value):
    if isinstance(value, list):
        return tuple(_tuples(v) for v in value)
    if isinstance(value, dict):
        return {k: _tuples(v) for k, v in value.items()}
    return value


def _list(value, at: str) -> list:
    if not isinstance(value, list):
        raise SceneError(f"{at}: expected a list, got {value!r}")
    return value


def _string(value, at: str) -> str:
    if not isinstance(value, str) or not value:
        raise SceneError(f"{at}: expected a name, got {value!r}")
    return value


def _number(value, at: str) -> float:
    if isinstance(value, bool) or not isinstance(value, (int, float)) or not math.isfinite(value):
        raise SceneError(f"{at}: expected a finite number, got {value!r}")
    return float(value)


def _vector(value, n: int, at: str) -> tuple[float, ...]:
    if not isinstance(value, list) or len(value) != n:
        raise SceneError(f"{at}: expected a list of {n} numbers, got {value!r}")
    return tuple(_number(v, f"{at}[{i}]") for i, v in enumerate(value))


def _object_from_json(doc, at: str) -> ObjectPlacement:
    keys = ("name", "model", "pos", "yaw", "size", "rgba")
    if not isinstance(doc, dict) or not {"name", "model", "pos"} <= set(doc) or set(doc) - set(keys):
        raise SceneError(f"{at}: an object is {{name, model, pos, yaw, size, rgba}} (yaw, size and rgba "
                         f"optional), got {doc!r}")
    size, rgba = doc.get("size"), doc.get("rgba")
    try:
        return ObjectPlacement(
            _string(doc["name"], f"{at}.name"), _string(doc["model"], f"{at}.model"),
            _vector(doc["pos"], 3, f"{at}.pos"), _number(doc.get("yaw", 0.0), f"{at}.yaw"),
            None if size is None else _vector(size, 3, f"{at}.size"),
            None if rgba is None else _vector(rgba, 4, f"{at}.rgba"),
        )
    except SceneError as exc:
        if str(exc).startswith(at):
            raise
        raise SceneError(f"{at}: {exc}") from None


def _target_from_json(doc, at: str) -> tuple[str, tuple[float, float, float]]:
    if not isinstance(doc, dict) or set(doc) != {"name", "pos"}:
        raise SceneError(f"{at}: a target is {{name, pos}}, got {doc!r}")
    return _string(doc["name"], f"{at}.name"), _vector(doc["pos"], 3, f"{at}.pos")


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
BASE_BLOCK_HEIGHT = 0.04  # [m] height of scenes/objects/base_block.xml

# Regions of drawn layouts, ((x_min, y_min), (x_max, y_max)) in the world [m]; see the module
# docstring for why they are where they are.
PICK_REGION = ((-0.20, -0.10), (-0.05, 0.06))
PLACE_REGION = ((0.05, -0.06), (0.20, 0.12))
# Least start-to-goal distance [m]: four block widths, so the carry is a real transport phase
# and the base block never stands where the hand grasps.
MIN_TRAVEL = 0.15
BLOCK_WIDTH_RANGE = (0.030, 0.040)  # [m] full width (x = y) of a drawn block
BLOCK_HEIGHT_RANGE = (0.036, 0.046)  # [m] full height of a drawn block
# Least sRGB distance (0-255, Euclidean) of a drawn object colour from any marker colour.
MARKER_COLOUR_DISTANCE = 100.0
# Drawn colours keep away from the darkest and lightest levels [0-255]: a near-black block
# would vanish against the charcoal glove, a near-white one under the lights.
COLOUR_LEVELS = (25.0, 230.0)


@lru_cache(maxsize=1)
def marker_colours() -> np.ndarray:
    """(M, 3) sRGB colours (0-255) of the glove's markers, from the ``marker_*`` materials of
    ``scenes/hand/hand.xml`` (the file ``prvd.sim.hand.glove_markers`` reads them from)."""
    spec = mujoco.MjSpec.from_file(str(scenes_dir() / "hand" / "hand.xml"))
    colours = [np.asarray(m.rgba[:3]) * 255.0 for m in spec.materials if m.name.startswith("marker_")]
    if not colours:
        raise SceneError("scenes/hand/hand.xml has no marker_* materials")
    return np.round(np.array(colours))


def colour_distance(rgb: Sequence[float], others: np.ndarray | None = None) -> float:
    """Smallest Euclidean distance in sRGB levels (0-255) of ``rgb`` from ``others`` (the
    marker colours when None)."""
    others = marker_colours() if others is None else np.asarray(others, float)
    return float(np.min(np.linalg.norm(others - np.asarray(rgb, float), axis=1)))


def draw_colour(rng: np.random.Generator, min_distance: float = MARKER_COLOUR_DISTANCE
                ) -> tuple[float, float, float, float]:
    """An opaque colour (r, g, b, a) in [0, 1], uniform in the sRGB cube within
    ``COLOUR_LEVELS`` and at least ``min_distance`` levels from every marker colour."""
    for _ in range(10000):
        rgb = rng.uniform(*COLOUR_LEVELS, 3)
        if colour_distance(rgb) >= min_distance:
            return (*(float(c) for c in np.round(rgb) / 255.0), 1.0)
    raise SceneError(f"no colour {min_distance} sRGB levels from every marker colour")  # pragma: no cover


def _uniform(rng: np.random.Generator, region) -> np.ndarray:
    (x0, y0), (x1, y1) = region
    return np.array([rng.uniform(x0, x1), rng.uniform(y0, y1)])


def draw_start_and_goal(rng: np.random.Generator) -> tuple[np.ndarray, np.ndarray]:
    """(x, y) [m] of a start in ``PICK_REGION`` and a goal in ``PLACE_REGION`` at least
    ``MIN_TRAVEL`` apart."""
    while True:  # the regions are 0.10 m apart, so most draws are at least 0.15 m apart
        start, goal = _uniform(rng, PICK_REGION), _uniform(rng, PLACE_REGION)
        if np.linalg.norm(goal - start) >= MIN_TRAVEL:
            return np.round(start, 4), np.round(goal, 4)


def draw_block_size(rng: np.random.Generator) -> tuple[float, float, float]:
    """Full size (width, width, height) [m] of a block, rounded to 0.1 mm."""
    width = round(float(rng.uniform(*BLOCK_WIDTH_RANGE)), 4)
    return (width, width, round(float(rng.uniform(*BLOCK_HEIGHT_RANGE)), 4))


def _pick_place_layout(rng: np.random.Generator | None = None) -> TaskLayout:
    if rng is None:
        return TaskLayout(
            objects=(ObjectPlacement("block", "block", (-0.12, -0.03, BLOCK[2] / 2)),),
            targets=(("goal", (0.13, 0.07, 0.0)),),
            manipulated="block",
            object_size=BLOCK,
            goal=(0.13, 0.07, 0.0),
        )
    start, goal = draw_start_and_goal(rng)
    size = draw_block_size(rng)
    goal3 = (float(goal[0]), float(goal[1]), 0.0)
    return TaskLayout(
        objects=(ObjectPlacement("block", "block", (float(start[0]), float(start[1]), size[2] / 2),
                                 size=size, rgba=draw_colour(rng)),),
        targets=(("goal", goal3),),
        manipulated="block",
        object_size=size,
        goal=goal3,
    )


def _stack_layout(rng: np.random.Generator | None = None) -> TaskLayout:
    if rng is None:
        base = (0.11, 0.05, BASE_BLOCK_HEIGHT / 2)  # centre of scenes/objects/base_block.xml
        return TaskLayout(
            objects=(
                ObjectPlacement("block", "block", (-0.11, -0.05, BLOCK[2] / 2)),
                ObjectPlacement("base", "base_block", base),
            ),
            targets=(),
            manipulated="block",
            object_size=BLOCK,
            goal=(base[0], base[1], BASE_BLOCK_HEIGHT),
        )
    start, goal = draw_start_and_goal(rng)
    size = draw_block_size(rng)
    block_rgba, base_rgba = draw_colour(rng), draw_colour(rng)
    base = (float(goal[0]), float(goal[1]), BASE_BLOCK_HEIGHT / 2)
    return TaskLayout(
        objects=(
            ObjectPlacement("block", "block", (float(start[0]), float(start[1]), size[2] / 2), size=size,
                            rgba=block_rgba),
            ObjectPlacement("base", "base_block", base, rgba=base_rgba),
        ),
        targets=(),
        manipulated="block",
        object_size=size,
        goal=(base[0], base[1], BASE_BLOCK_HEIGHT),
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


# Tasks with their own module (layout and monitor); imported here, below the classes they use.
from .insert import InsertMonitor, insert_layout  # noqa: E402
from .pour import PourMonitor, pour_layout  # noqa: E402

TASKS: dict[str, Task] = {
    "pick_place": Task("pick_place", "pick the block up and put it on the target pad", _pick_place_layout),
    "stack": Task("stack", "pick the small block up and stack it on the base block", _stack_layout),
    "pour": Task("pour", "pour the balls from the cup into the bowl, then set the cup down upright",
                 pour_layout, PourMonitor),
    "insert": Task("insert", "insert the square peg into the square hole turned 45 deg from it",
                   insert_layout, InsertMonitor),
}


def recorded_layout(meta: dict, where: str = "meta.json") -> tuple[str, TaskLayout]:
    """The task and the layout a demonstration was recorded in, from its ``meta.json`` dict.

    Args:
        meta: The demo's ``meta.json``: ``task`` and ``layout`` (:meth:`TaskLayout.to_json`).
        where: The file it was read from, for error messages.

    Raises:
        UnknownNameError: The demo's task is not one of :data:`TASKS`.
        SceneError: It records no layout (a demo made before prvd wrote layouts, or real
            footage), or a malformed one.
    """
    task = get_task(str(meta.get("task"))).name
    if "layout" not in meta:
        raise SceneError(f"{where}: records no layout (written before prvd recorded layouts, or not "
                         "synthetic); run without the demo to use the task's nominal layout")
    return task, TaskLayout.from_json(meta["layout"], f"{where}: layout")


def get_task(name: str) -> Task:
    """The task called ``name``; raises :class:`UnknownNameError` listing the valid ones."""
    try:
        return TASKS[name]
    except KeyError:
        raise UnknownNameError("task", name, TASKS) from None
