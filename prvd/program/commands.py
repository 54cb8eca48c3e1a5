"""The commands of a robot program (the paper's OPEN, ROTATE, MOVE, MOVES, CURVE, and more).

Each command is a frozen dataclass holding SI values (metres, radians, m/s, seconds) that
checks its own values on construction, so a program built in code obeys the same rules as
a parsed one. ``args()`` and ``from_args()`` convert to and from the numbers of the text
form (degrees for angles), and ``rounded()`` is the command as the text holds it (each number
to the resolution of its unit, :data:`prvd.program.numbers.DECIMALS`); the grammar is in
:mod:`prvd.program.grammar`.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass
from typing import ClassVar

from .errors import ProgramValueError
from .numbers import RESOLUTION, format_number, round_value
from .pose import Pose

# Speed of motions before the first SPEED: the default tool speed of UR's movel and movep
# (v=0.25 m/s, URScript manual) and of ABB's v250.
DEFAULT_SPEED = 0.25
# Above 10 m/s, faster than any industrial arm's tool (ABB's largest predefined speeddata,
# v7000, is 7 m/s), a speed is almost surely mm/s written as m/s.
MAX_SPEED = 10.0
# The slowest speed the text holds: one step of its resolution (0.1 mm/s); a slower one would
# be written as SPEED 0.
MIN_SPEED = RESOLUTION["m/s"]
# A workcell is a few metres across; a coordinate beyond 10 m is almost surely millimetres.
MAX_POSITION = 10.0
# One turn either way: room for unwrapped angles, but a larger one is a slip (radians are
# never this large, so this does not catch those).
MAX_ANGLE_DEG = 360.0
# No parallel gripper opens 1 m; a larger aperture is almost surely millimetres.
MAX_APERTURE = 1.0
# Ten minutes: a demonstration's holds last seconds, so a longer DELAY is almost surely
# milliseconds written as seconds; the simulator steps the wait at its 2 ms physics step, and
# 600 s is 300 000 steps (a 1e300 s wait would never end).
MAX_DELAY = 600.0

# Slack for values that reach a limit through a degree/radian round trip.
_EPS = 1e-9


@dataclass(frozen=True)
class Command:
    """Base of all commands: the keyword and the numbers of its text form.

    Class attributes:
        keyword: The upper-case keyword of the text form.
        arg_names: Names of the numbers after the keyword, as error messages and JSON use them.
        arg_units: Unit of each number in the text.
        starts_at_current_pose: Whether the motion starts from the pose the previous one left
            (then a MOVE must come first: the start pose of the robot is unknown).
    """

    keyword: ClassVar[str] = ""
    arg_names: ClassVar[tuple[str, ...]] = ()
    arg_units: ClassVar[tuple[str, ...]] = ()
    starts_at_current_pose: ClassVar[bool] = False

    def args(self) -> tuple[float, ...]:
        """The numbers of the text form, in the text's units (m, deg, m/s, s)."""
        raise NotImplementedError

    @classmethod
    def from_args(cls, values: Sequence[float]) -> Command:
        """The command of the text-form numbers ``values`` (in m, deg, m/s, s).

        Raises:
            ProgramValueError: Wrong count, or a value the format does not allow.
        """
        raise NotImplementedError

    def rounded(self) -> Command:
        """The command as the text holds it: every number rounded to the resolution of its unit.

        ``parse_program(write_program(p))`` has the rounded commands of ``p``, exactly.
        """
        return self.from_args([round_value(v, u) for v, u in zip(self.args(), self.arg_units)])

    @classmethod
    def _check_count(cls, values: Sequence[float]) -> None:
        if len(values) != len(cls.arg_names):
            raise ProgramValueError(count_message(cls, len(values)))


@dataclass(frozen=True)
class Speed(Command):
    """SPEED v: the tool (TCP) speed of the motions that follow.

    Attributes:
        v: Tool speed in [m/s], 0.0001 <= v <= 10 (0.0001 m/s is the text's resolution).
    """

    v: float
    keyword: ClassVar[str] = "SPEED"
    arg_names: ClassVar[tuple[str, ...]] = ("v",)
    arg_units: ClassVar[tuple[str, ...]] = ("m/s",)

    def __post_init__(self) -> None:
        v = _finite(self, "v", self.v)
        object.__setattr__(self, "v", v)
        if v < 0:
            raise ProgramValueError(f"SPEED must be > 0 m/s, got {format_number(v)}: a speed is a "
                                    "magnitude, the direction comes from the target")
        if v == 0:
            raise ProgramValueError("SPEED must be > 0 m/s, got 0: at speed 0 a motion never ends; "
                                    "use DELAY to wait")
        if v < MIN_SPEED:
            raise ProgramValueError(
                f"SPEED {format_number(v)} m/s is below {format_number(MIN_SPEED)} m/s "
                f"({format_number(MIN_SPEED * 1000)} mm/s), the slowest speed a program holds: "
                "speeds are written to that resolution")
        if v > MAX_SPEED:
            raise ProgramValueError(
                f"SPEED {format_number(v)} m/s is above {format_number(MAX_SPEED)} m/s, faster than "
                f"any industrial arm; speeds are in m/s ({format_number(v)} mm/s is "
                f"{format_number(v / 1000)})")

    def args(self) -> tuple[float, ...]:
        return (self.v,)

    @classmethod
    def from_args(cls, values: Sequence[float]) -> Speed:
        cls._check_count(values)
        return cls(values[0])


@dataclass(frozen=True)
class Gripper(Command):
    """Base of OPEN and CLOSE: the gripper to a finger opening.

    Attributes:
        aperture: Opening between the fingers in [m], 0 <= aperture <= 1.
    """

    aperture: float
    arg_names: ClassVar[tuple[str, ...]] = ("aperture",)
    arg_units: ClassVar[tuple[str, ...]] = ("m",)

    def __post_init__(self) -> None:
        a = _finite(self, "aperture", self.aperture)
        object.__setattr__(self, "aperture", a)
        if a < 0:
            raise ProgramValueError(f"{self.keyword} aperture must be >= 0 m, got {format_number(a)}: "
                                    "it is the opening between the fingers (0 = closed)")
        if a > MAX_APERTURE:
            raise ProgramValueError(
                f"{self.keyword} aperture {format_number(a)} m is above {format_number(MAX_APERTURE)} m; "
                f"apertures are in metres ({format_number(a)} mm is {format_number(a / 1000)})")

    def args(self) -> tuple[float, ...]:
        return (self.aperture,)

    @classmethod
    def from_args(cls, values: Sequence[float]) -> Gripper:
        cls._check_count(values)
        return cls(values[0])


@dataclass(frozen=True)
class Open(Gripper):
    """OPEN a: open the gripper to an aperture ``a`` in [m] (release, or get ready to grasp)."""

    keyword: ClassVar[str] = "OPEN"


@dataclass(frozen=True)
class Close(Gripper):
    """CLOSE a: close the gripper to an aperture ``a`` in [m] (grasp; an object may stop it wider)."""

    keyword: ClassVar[str] = "CLOSE"


_POSE_NAMES = ("x", "y", "z", "roll", "pitch", "yaw")
_POSE_UNITS = ("m", "m", "m", "deg", "deg", "deg")


@dataclass(frozen=True)
class PoseMotion(Command):
    """Base of MOVE and MOVES: a motion to a full pose of the tool in the world.

    Attributes:
        pose: Target pose (position in [m], |x|, |y|, |z| <= 10; angles in [rad], |angle| <= 360°).
    """

    pose: Pose
    arg_names: ClassVar[tuple[str, ...]] = _POSE_NAMES
    arg_units: ClassVar[tuple[str, ...]] = _POSE_UNITS

    def __post_init__(self) -> None:
        _check_pose(self, self.pose)

    def args(self) -> tuple[float, ...]:
        return _pose_args(self.pose)

    @classmethod
    def from_args(cls, values: Sequence[float]) -> PoseMotion:
        cls._check_count(values)
        return cls(Pose.from_degrees(*values))


@dataclass(frozen=True)
class Move(PoseMotion):
    """MOVE x y z roll pitch yaw: a joint-interpolated motion to a pose; only its end is defined."""

    keyword: ClassVar[str] = "MOVE"


@dataclass(frozen=True)
class MoveS(PoseMotion):
    """MOVES x y z roll pitch yaw: a straight-line motion of the tool to a pose.

    The orientation turns from the current one to the target's along the line (slerp).
    """

    keyword: ClassVar[str] = "MOVES"
    starts_at_current_pose: ClassVar[bool] = True


@dataclass(frozen=True)
class Curve(Command):
    """CURVE x1 y1 z1 x2 y2 z2 x y z roll pitch yaw: a cubic Bézier motion to a pose.

    The path is the cubic Bézier from the current position P0 through the control points
    P1 = ``c1`` and P2 = ``c2`` to P3 = the end position; the orientation turns from the
    current one to the end pose's with the curve parameter (slerp).

    Attributes:
        c1: First control point (x1, y1, z1) in [m].
        c2: Second control point (x2, y2, z2) in [m].
        pose: End pose, as for MOVE.
    """

    c1: tuple[float, float, float]
    c2: tuple[float, float, float]
    pose: Pose
    keyword: ClassVar[str] = "CURVE"
    arg_names: ClassVar[tuple[str, ...]] = ("x1", "y1", "z1", "x2", "y2", "z2", *_POSE_NAMES)
    arg_units: ClassVar[tuple[str, ...]] = ("m",) * 6 + _POSE_UNITS
    starts_at_current_pose: ClassVar[bool] = True

    def __post_init__(self) -> None:
        for attr, names in (("c1", ("x1", "y1", "z1")), ("c2", ("x2", "y2", "z2"))):
            try:
                point = tuple(getattr(self, attr))
            except TypeError:
                point = (getattr(self, attr),)
            if len(point) != 3:
                raise ProgramValueError(f"CURVE control point {attr} is 3 numbers in m, got {point}")
            object.__setattr__(self, attr, tuple(_position(self, n, v) for n, v in zip(names, point)))
        _check_pose(self, self.pose)

    def args(self) -> tuple[float, ...]:
        return (*self.c1, *self.c2, *_pose_args(self.pose))

    @classmethod
    def from_args(cls, values: Sequence[float]) -> Curve:
        cls._check_count(values)
        return cls(tuple(values[0:3]), tuple(values[3:6]), Pose.from_degrees(*values[6:12]))


@dataclass(frozen=True)
class Rotate(Command):
    """ROTATE roll pitch yaw: turn the tool to an orientation at the current position.

    Attributes:
        roll: Rotation about world x in [rad], |roll| <= 360°.
        pitch: Rotation about world y in [rad], |pitch| <= 360°.
        yaw: Rotation about world z in [rad], |yaw| <= 360°.
    """

    roll: float
    pitch: float
    yaw: float
    keyword: ClassVar[str] = "ROTATE"
    arg_names: ClassVar[tuple[str, ...]] = ("roll", "pitch", "yaw")
    arg_units: ClassVar[tuple[str, ...]] = ("deg", "deg", "deg")
    starts_at_current_pose: ClassVar[bool] = True

    def __post_init__(self) -> None:
        for name in self.arg_names:
            object.__setattr__(self, name, _angle(self, name, getattr(self, name)))

    def args(self) -> tuple[float, ...]:
        return tuple(math.degrees(a) for a in (self.roll, self.pitch, self.yaw))

    @classmethod
    def from_args(cls, values: Sequence[float]) -> Rotate:
        cls._check_count(values)
        return cls(*(math.radians(v) for v in values))


@dataclass(frozen=True)
class Delay(Command):
    """DELAY t: wait, the robot at rest.

    Attributes:
        t: Duration in [s], 0 <= t <= 600 (``MAX_DELAY``).
    """

    t: float
    keyword: ClassVar[str] = "DELAY"
    arg_names: ClassVar[tuple[str, ...]] = ("t",)
    arg_units: ClassVar[tuple[str, ...]] = ("s",)

    def __post_init__(self) -> None:
        t = _finite(self, "t", self.t)
        object.__setattr__(self, "t", t)
        if t < 0:
            raise ProgramValueError(f"DELAY must be >= 0 s, got {format_number(t)}: "
                                    "a program cannot wait a negative time")
        if t > MAX_DELAY:
            hint = f" ({format_number(t)} ms is {format_number(t / 1000)} s)" if t / 1000 <= MAX_DELAY else ""
            raise ProgramValueError(
                f"DELAY {format_number(t)} s is above {format_number(MAX_DELAY)} s, the longest wait a "
                f"program holds; times are in seconds{hint}")

    def args(self) -> tuple[float, ...]:
        return (self.t,)

    @classmethod
    def from_args(cls, values: Sequence[float]) -> Delay:
        cls._check_count(values)
        return cls(values[0])


# The command classes by keyword, in the order the grammar lists them.
COMMANDS: dict[str, type[Command]] = {
    cls.keyword: cls for cls in (Speed, Open, Close, Move, MoveS, Curve, Rotate, Delay)
}


def count_message(cls: type[Command], got: int) -> str:
    """``MOVES needs 6 numbers (x y z roll pitch yaw), got 4``."""
    n = len(cls.arg_names)
    return f"{cls.keyword} needs {n} number{'s' if n != 1 else ''} ({' '.join(cls.arg_names)}), got {got}"


def sequence_message(keyword: str) -> str:
    """Why a motion that starts at the current pose cannot come before the first MOVE."""
    return (f"{keyword} starts from the current pose, but no MOVE comes before it; the first "
            "motion must be a MOVE (a joint motion to a full pose) because the robot's start "
            "pose is unknown")


def _finite(command: Command, name: str, value: float) -> float:
    try:
        value = float(value)
    except (TypeError, ValueError):
        raise ProgramValueError(f"{command.keyword} {name} must be a number, got {value!r}") from None
    if not math.isfinite(value):
        raise ProgramValueError(f"{command.keyword} {name} must be finite, got {value}")
    return value


def _position(command: Command, name: str, value: float) -> float:
    value = _finite(command, name, value)
    if abs(value) > MAX_POSITION + _EPS:
        raise ProgramValueError(
            f"{command.keyword} {name} = {format_number(value)} m is outside "
            f"[-{format_number(MAX_POSITION)}, {format_number(MAX_POSITION)}] m; positions are in "
            f"metres ({format_number(value)} mm is {format_number(value / 1000)} m)")
    return value


def _angle(command: Command, name: str, value: float) -> float:
    value = _finite(command, name, value)
    degrees = math.degrees(value)
    if abs(degrees) > MAX_ANGLE_DEG + _EPS:
        raise ProgramValueError(
            f"{command.keyword} {name} = {format_number(degrees)} deg is outside "
            f"[-{format_number(MAX_ANGLE_DEG)}, {format_number(MAX_ANGLE_DEG)}] deg; angles are in "
            "degrees, at most one turn either way")
    return value


def _check_pose(command: Command, pose: Pose) -> None:
    if not isinstance(pose, Pose):
        raise ProgramValueError(f"{command.keyword} needs a Pose, got {type(pose).__name__}")
    for name in ("x", "y", "z"):
        _position(command, name, getattr(pose, name))
    for name in ("roll", "pitch", "yaw"):
        _angle(command, name, getattr(pose, name))


def _pose_args(pose: Pose) -> tuple[float, ...]:
    return (pose.x, pose.y, pose.z, math.degrees(pose.roll), math.degrees(pose.pitch),
            math.degrees(pose.yaw))
