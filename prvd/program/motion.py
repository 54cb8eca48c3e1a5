"""A program resolved into absolute motion primitives, the common ground of the exporters.

Commands that depend on the state the program has reached (ROTATE keeps the current
position, CURVE starts at it, SPEED sets the speed of what follows) become primitives that
carry everything they need: a full target pose and a speed. CURVE becomes straight
segments through points sampled on the Bézier (:func:`prvd.program.bezier.sample_bezier`),
with the orientation slerped from the start orientation to the end pose's by the curve
parameter. Every primitive except an interior CURVE sample ends at rest.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from .. import geometry
from .bezier import DEFAULT_CHORD_TOLERANCE, sample_bezier
from .commands import DEFAULT_SPEED, Close, Curve, Delay, Gripper, Move, MoveS, Rotate, Speed
from .errors import ProgramValueError
from .pose import Pose
from .program import Program


@dataclass(frozen=True)
class JointMotion:
    """A joint-interpolated motion to ``target`` (MOVE), ending at rest.

    Attributes:
        target: Tool pose in the world.
        speed: The SPEED in force in [m/s].
        command: Index of the command in the program.
    """

    target: Pose
    speed: float
    command: int


@dataclass(frozen=True)
class LinearMotion:
    """A straight-line tool motion to ``target`` (MOVES, ROTATE, or a segment of a CURVE).

    Attributes:
        target: Tool pose in the world.
        speed: Tool speed in [m/s].
        command: Index of the command in the program.
        keyword: The command it comes from: ``"MOVES"``, ``"ROTATE"`` or ``"CURVE"``.
        via: True for the interior samples of a CURVE, which the robot passes without
            stopping; False where the motion ends at rest.
    """

    target: Pose
    speed: float
    command: int
    keyword: str
    via: bool = False


@dataclass(frozen=True)
class GripperMotion:
    """The gripper to an opening (OPEN or CLOSE).

    Attributes:
        aperture: Opening between the fingers in [m].
        close: True for CLOSE (a grasp), False for OPEN.
        command: Index of the command in the program.
    """

    aperture: float
    close: bool
    command: int


@dataclass(frozen=True)
class Wait:
    """The robot at rest for ``duration`` in [s] (DELAY)."""

    duration: float
    command: int


Primitive = JointMotion | LinearMotion | GripperMotion | Wait


def resolve_motions(program: Program, chord_tolerance: float = DEFAULT_CHORD_TOLERANCE
                    ) -> tuple[Primitive, ...]:
    """The program as absolute primitives, in order.

    Args:
        program: The program. Its rules guarantee a MOVE before any motion that starts at
            the current pose.
        chord_tolerance: Largest distance in [m] between a sampled CURVE and the Bézier.

    Returns:
        One primitive per command, except SPEED (folded into the motions' speed) and CURVE
        (one :class:`LinearMotion` per sampled segment, all but the last with ``via=True``).

    Raises:
        ProgramValueError: ``chord_tolerance`` is not > 0.
    """
    if not chord_tolerance > 0:
        raise ProgramValueError(f"chord tolerance must be > 0 m, got {chord_tolerance}")
    out: list[Primitive] = []
    speed = DEFAULT_SPEED
    current: Pose | None = None
    for k, command in enumerate(program.commands):
        if isinstance(command, Speed):
            speed = command.v
        elif isinstance(command, Gripper):
            out.append(GripperMotion(command.aperture, isinstance(command, Close), k))
        elif isinstance(command, Delay):
            out.append(Wait(command.t, k))
        elif isinstance(command, Move):
            current = command.pose
            out.append(JointMotion(current, speed, k))
        elif isinstance(command, MoveS):
            current = command.pose
            out.append(LinearMotion(current, speed, k, "MOVES"))
        elif isinstance(command, Rotate):
            assert current is not None  # Program guarantees a MOVE first
            current = current.with_rpy(command.roll, command.pitch, command.yaw)
            out.append(LinearMotion(current, speed, k, "ROTATE"))
        elif isinstance(command, Curve):
            assert current is not None
            control = np.array([current.position, command.c1, command.c2, command.pose.position])
            q0, q1 = current.to_quaternion(), command.pose.to_quaternion()
            s, points = sample_bezier(control, chord_tolerance)
            for j, (s_j, p_j) in enumerate(zip(s, points)):
                last = j == len(s) - 1
                target = command.pose if last else Pose.from_quaternion(p_j, geometry.slerp(q0, q1, s_j))
                out.append(LinearMotion(target, speed, k, "CURVE", via=not last))
            current = command.pose
        else:  # pragma: no cover - Program admits only the commands above
            raise TypeError(f"unknown command {command!r}")
    return tuple(out)
