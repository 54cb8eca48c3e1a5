r"""Export to RAPID, the language of ABB robot controllers.

The result is one module, ``MODULE prvd_<name>`` (``prvd_program`` if the program has no
name), with ``PROC main()``. Its targets are ``robtarget``\ s of ``tool0`` in ``wobj0``:
``trans`` [x, y, z] in [mm] and ``rot`` [q1, q2, q3, q4] = the quaternion (w, x, y, z),
in the robot's base frame, which is the world frame unless ``base_in_world`` gives the
pose of the base in the world (targets are then ``inv(T_world_base) @ T_world_tcp``).
``tool0`` is the flange: put your gripper's ``tooldata`` in its place so that the targets
are the gripper's TCP. ``robconf`` is [0, 0, 0, 0] and ``main`` starts with
``ConfJ \Off; ConfL \Off;``, so the controller picks the arm configuration nearest the
current one. Millimetres have 3 decimals, quaternions 9.

Command by command (the program's state, the current pose and speed, is tracked while
exporting: :func:`prvd.program.motion.resolve_motions`):

- ``PROGRAM name``: the name of the module.
- ``SPEED v``: no instruction of its own; the motions that follow use a ``speeddata``
  ``prvd_v<mm/s>`` = [v in mm/s, 500, 5000, 1000], declared once per speed (the last three,
  orientation [deg/s] and external-axis speeds, are those of ABB's predefined ``v100`` and
  friends). Before the first SPEED the speed is 0.25 m/s (``prvd_v250``).
- ``MOVE``: ``MoveJ p<k>, <speed>, fine, tool0\WObj:=wobj0;``.
- ``MOVES``: ``MoveL`` likewise.
- ``ROTATE``: ``MoveL`` to a target at the current position with the new orientation (the
  orientation speed of the speeddata, 500 deg/s, bounds it).
- ``CURVE``: a comment, then ``MoveL`` through points on the Bézier at n equal steps of its
  parameter, n from Wang's bound so that the chords stay within ``chord_tolerance`` (1 mm)
  of the curve (:func:`prvd.program.bezier.segments_for_tolerance`), with the orientation
  slerped by the parameter; zone ``z1`` at the interior points, so that the robot flies by
  them, and ``fine`` at the end. ``MoveC`` is not used: a circle through three points of a
  cubic leaves it by more than the tolerance in general, and a cubic with an inflection is
  no arc at all.
- ``OPEN a`` / ``CLOSE a``: ``prvd_gripper <a in mm>;``, a procedure in the module. Its body
  is a placeholder to adapt: it sets the analog output ``ao_prvd_gripper`` (define that
  signal in the I/O configuration, scaled in mm; the module does not load until it exists)
  and waits 0.5 s for the fingers. Replace it with your gripper's own instructions.
- ``DELAY t``: ``WaitTime t;``.

Every motion but an interior CURVE point ends at rest, in zone ``fine``.
"""

from __future__ import annotations

from collections import Counter

from ..bezier import DEFAULT_CHORD_TOLERANCE
from ..errors import ExportError
from ..motion import GripperMotion, JointMotion, LinearMotion, Wait, resolve_motions
from ..numbers import format_number
from ..pose import Pose
from ..program import Program
from .formatting import check_base, fixed, world_pose_text

# RAPID identifiers have at most 32 characters (ABB, Technical reference manual - RAPID
# overview, "Identifiers").
MAX_IDENTIFIER = 32
# Orientation [deg/s], linear and rotational external-axis speeds of ABB's predefined speeddata.
SPEEDDATA_TAIL = (500, 5000, 1000)
# Unused external axes.
NO_EXTAX = "[9E+09, 9E+09, 9E+09, 9E+09, 9E+09, 9E+09]"

_GRIPPER = r"""  ! Gripper to an opening of aperture_mm [mm]. Placeholder: sets the analog output
  ! ao_prvd_gripper (define it in the I/O configuration, scaled in mm), then waits 0.5 s
  ! for the fingers. Replace the body with your gripper's own instructions.
  LOCAL PROC prvd_gripper(num aperture_mm)
    SetAO ao_prvd_gripper, aperture_mm;
    WaitTime 0.5;
  ENDPROC
"""


def export_rapid(program: Program, *, base_in_world: Pose | None = None,
                 chord_tolerance: float = DEFAULT_CHORD_TOLERANCE) -> str:
    """The program as a RAPID module (see the module docstring for the mapping).

    Args:
        program: The program.
        base_in_world: Pose of the robot base in the world; None puts it at the world origin.
        chord_tolerance: Largest distance in [m] between a sampled CURVE and the Bézier.

    Returns:
        The RAPID text, ending with a newline.

    Raises:
        ExportError: The module name would be longer than RAPID allows.
        ProgramValueError: ``chord_tolerance`` is not > 0.
        ExportError: ``base_in_world`` outside [-10, 10] m, or a number that is not finite.
    """
    check_base(base_in_world)
    module = f"prvd_{program.name or 'program'}"
    if len(module) > MAX_IDENTIFIER:
        raise ExportError(
            f"RAPID names have at most {MAX_IDENTIFIER} characters, and the module name {module!r} has "
            f"{len(module)}: shorten the PROGRAM name to at most {MAX_IDENTIFIER - 5} characters")
    motions = resolve_motions(program, chord_tolerance)
    per_command = Counter(m.command for m in motions)

    speeds: dict[str, str] = {}  # name -> declaration, in order of first use
    targets: list[str] = []
    body: list[str] = []
    for k, motion in enumerate(motions):
        if isinstance(motion, (JointMotion, LinearMotion)):
            speed = _speed_name(motion.speed)
            values = ", ".join([fixed(motion.speed * 1000, 3), *map(str, SPEEDDATA_TAIL)])
            speeds.setdefault(speed, f"LOCAL CONST speeddata {speed} := [{values}];")
            target = f"p{len(targets) + 1}"
            targets.append(f"LOCAL CONST robtarget {target} := {_robtarget(motion.target, base_in_world)};")
            if isinstance(motion, JointMotion):
                body.append(f"MoveJ {target}, {speed}, fine, tool0\\WObj:=wobj0;")
                continue
            if motion.keyword == "CURVE":
                previous = motions[k - 1]
                if not (isinstance(previous, LinearMotion) and previous.via):
                    n = per_command[motion.command]
                    body.append(f"! CURVE: cubic Bezier as {n} chord{'s' if n != 1 else ''} within "
                                f"{format_number(chord_tolerance * 1000)} mm")
            zone = "z1" if motion.via else "fine"
            body.append(f"MoveL {target}, {speed}, {zone}, tool0\\WObj:=wobj0;")
        elif isinstance(motion, GripperMotion):
            body.append(f"prvd_gripper {fixed(motion.aperture * 1000, 3)};")
        elif isinstance(motion, Wait):
            body.append(f"WaitTime {fixed(motion.duration, 3)};")

    source = f"program {program.name}" if program.name else "an unnamed program"
    frame = "the world frame" if base_in_world is None else (
        "the frame of the base, at " + world_pose_text(base_in_world) + " in the world")
    lines = [
        f"MODULE {module}",
        f"  ! Exported by prvd from {source}.",
        "  ! Targets: trans [x, y, z] in mm and rot [q1, q2, q3, q4] = quaternion (w, x, y, z) of",
        f"  ! tool0 in wobj0, the robot base frame; here {frame}.",
        "  ! tool0 is the flange: put your gripper's tooldata in its place so that the targets are",
        "  ! the gripper's TCP.",
        "",
        *(f"  {declaration}" for declaration in speeds.values()),
        *(f"  {declaration}" for declaration in targets),
        "",
        *_GRIPPER.splitlines(),
        "",
        "  PROC main()",
        "    ConfJ \\Off;",
        "    ConfL \\Off;",
        *(f"    {line}" for line in body),
        "  ENDPROC",
        "ENDMODULE",
    ]
    return "\n".join(lines) + "\n"


def _speed_name(speed: float) -> str:
    """``prvd_v100`` for 0.1 m/s, ``prvd_v12_5`` for 0.0125 m/s."""
    return "prvd_v" + fixed(speed * 1000, 3).replace(".", "_")


def _robtarget(pose: Pose, base_in_world: Pose | None) -> str:
    if base_in_world is not None:
        pose = pose.expressed_in(base_in_world)
    trans = ", ".join(fixed(v * 1000, 3) for v in pose.position)
    rot = ", ".join(fixed(v, 9) for v in pose.to_quaternion())
    return f"[[{trans}], [{rot}], [0, 0, 0, 0], {NO_EXTAX}]"
