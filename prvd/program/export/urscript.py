"""Export to URScript, the language of Universal Robots controllers.

The result is one program, ``def prvd_<name>(): ... end`` (``prvd_program`` if the program
has no name), which a UR controller runs as sent to its script port or from a script file.
Poses are ``p[x, y, z, rx, ry, rz]``: the TCP position in [m] and its rotation vector in
[rad] in the robot's base frame. That is the world frame unless ``base_in_world`` gives the
pose of the base in the world; targets are then ``inv(T_world_base) @ T_world_tcp``.
Numbers have 6 decimals (1 µm, 1 µrad).

Command by command (the program's state, the current pose and speed, is tracked while
exporting: :func:`prvd.program.motion.resolve_motions`):

- ``PROGRAM name``: the name of the ``def``.
- ``SPEED v``: no line of its own; ``v`` is the tool speed ``v=`` of the ``movel`` and
  ``movep`` that follow (0.25 m/s before the first SPEED, UR's own default).
- ``MOVE``: ``movej(p[...], a=1.4, v=1.05)``. Given a pose, movej solves the inverse
  kinematics and moves in joint space. Its ``a`` and ``v`` are the leading joint's
  acceleration in [rad/s²] and speed in [rad/s], not tool values, so SPEED cannot apply;
  they are UR's defaults unless ``joint_acceleration`` and ``joint_speed`` are given.
- ``MOVES``: ``movel(p[...], a=1.2, v=<speed>)``; ``a`` is the tool acceleration in
  [m/s²] (UR's default, or ``linear_acceleration``).
- ``ROTATE``: ``movel`` to the current position with the new orientation.
- ``CURVE``: a comment, then ``movep(p[...], a=1.2, v=<speed>, r=<blend>)`` through points
  on the Bézier at n equal steps of its parameter, n from Wang's bound so that the chords
  stay within ``chord_tolerance`` (1 mm) of the curve
  (:func:`prvd.program.bezier.segments_for_tolerance`); the orientation is slerped by the
  parameter. movep keeps the tool speed constant through the points. The blend radius is
  ``min(5 mm, 0.4 × the shorter chord next to the point)``: blends may not overlap (UR
  skips a move whose blend overlaps its neighbour's), and 0.4 of a chord leaves a margin.
  The last point has ``r=0``: the curve ends at rest, as every motion does.
- ``OPEN a`` / ``CLOSE a``: ``prvd_gripper(a)``, a function defined at the top of the
  program. Its body is a placeholder to adapt: it sets the control box's standard analog
  output 0 to ``a / 0.1`` of its range (0.1 m of opening = full scale) and waits 0.5 s for
  the fingers. Replace it with your gripper's own function (a URCap's, say).
- ``DELAY t``: ``sleep(t)``.
"""

from __future__ import annotations

from collections import Counter

import numpy as np

from ..bezier import DEFAULT_CHORD_TOLERANCE
from ..motion import GripperMotion, JointMotion, LinearMotion, Wait, resolve_motions
from ..numbers import format_number
from ..pose import Pose
from ..program import Program
from .formatting import check_base, fixed, world_pose_text

# Defaults of movej (a=1.4 rad/s², v=1.05 rad/s) and movel/movep (a=1.2 m/s²), URScript manual.
UR_JOINT_ACCELERATION = 1.4
UR_JOINT_SPEED = 1.05
UR_LINEAR_ACCELERATION = 1.2
# Largest blend radius [m] between sampled CURVE points.
MAX_BLEND_RADIUS = 0.005
# Fraction of the shorter neighbouring chord a blend may take.
BLEND_CHORD_FRACTION = 0.4

_GRIPPER = """\
  # Gripper to an opening of aperture_m [m]. Placeholder: standard analog output 0 at
  # aperture_m / 0.1 of its range (0.1 m = full scale), then 0.5 s for the fingers.
  # Replace the body with your gripper's own function (its URCap's, say).
  def prvd_gripper(aperture_m):
    set_standard_analog_out(0, aperture_m / 0.1)
    sleep(0.5)
  end
"""


def export_urscript(program: Program, *, base_in_world: Pose | None = None,
                    chord_tolerance: float = DEFAULT_CHORD_TOLERANCE,
                    joint_speed: float = UR_JOINT_SPEED,
                    joint_acceleration: float = UR_JOINT_ACCELERATION,
                    linear_acceleration: float = UR_LINEAR_ACCELERATION) -> str:
    """The program as a URScript program (see the module docstring for the mapping).

    Args:
        program: The program.
        base_in_world: Pose of the robot base in the world; None puts it at the world origin.
        chord_tolerance: Largest distance in [m] between a sampled CURVE and the Bézier.
        joint_speed: Leading-joint speed of ``movej`` in [rad/s].
        joint_acceleration: Leading-joint acceleration of ``movej`` in [rad/s²].
        linear_acceleration: Tool acceleration of ``movel`` and ``movep`` in [m/s²].

    Returns:
        The URScript text, ending with a newline.

    Raises:
        ProgramValueError: ``chord_tolerance`` is not > 0.
        ExportError: ``base_in_world`` outside [-10, 10] m, or a number that is not finite.
    """
    check_base(base_in_world)
    name = f"prvd_{program.name or 'program'}"
    source = f"program {program.name}" if program.name else "an unnamed program"
    frame = "the world frame" if base_in_world is None else (
        "the frame of the base, at " + world_pose_text(base_in_world) + " in the world")
    lines = [
        f"def {name}():",
        f"  # Exported by prvd from {source}.",
        "  # Poses p[x, y, z, rx, ry, rz]: TCP position [m] and rotation vector [rad] in the robot",
        f"  # base frame; here {frame}.",
        "  # Set the robot's TCP to the gripper's centre between the fingers.",
        "",
        *_GRIPPER.splitlines(),
        "",
    ]
    motions = resolve_motions(program, chord_tolerance)
    per_command = Counter(m.command for m in motions)
    a_lin = fixed(linear_acceleration, 6)
    here: Pose | None = None  # where the tool is: the target of the last motion
    for k, motion in enumerate(motions):
        if isinstance(motion, JointMotion):
            lines.append(f"  movej({_pose(motion.target, base_in_world)}, a={fixed(joint_acceleration, 6)}, "
                         f"v={fixed(joint_speed, 6)})")
        elif isinstance(motion, LinearMotion) and motion.keyword != "CURVE":
            lines.append(f"  movel({_pose(motion.target, base_in_world)}, a={a_lin}, "
                         f"v={fixed(motion.speed, 6)})")
        elif isinstance(motion, LinearMotion):
            previous = motions[k - 1]
            if not (isinstance(previous, LinearMotion) and previous.via):
                chords = per_command[motion.command]
                lines.append(f"  # CURVE: cubic Bezier as {chords} chord{'s' if chords != 1 else ''} "
                             f"within {format_number(chord_tolerance * 1000)} mm")
            blend = 0.0
            if motion.via:  # the next motion is the next chord of the same curve
                blend = _blend_radius(here.position, motion.target.position, motions[k + 1].target.position)
            lines.append(f"  movep({_pose(motion.target, base_in_world)}, a={a_lin}, "
                         f"v={fixed(motion.speed, 6)}, r={fixed(blend, 6)})")
        elif isinstance(motion, GripperMotion):
            lines.append(f"  prvd_gripper({fixed(motion.aperture, 6)})")
        elif isinstance(motion, Wait):
            lines.append(f"  sleep({fixed(motion.duration, 6)})")
        if isinstance(motion, (JointMotion, LinearMotion)):
            here = motion.target
    lines.append("end")
    return "\n".join(lines) + "\n"


def _pose(pose: Pose, base_in_world: Pose | None) -> str:
    if base_in_world is not None:
        pose = pose.expressed_in(base_in_world)
    values = (*pose.position, *pose.to_rotation_vector())
    return "p[" + ", ".join(fixed(v, 6) for v in values) + "]"


def _blend_radius(start: np.ndarray, via: np.ndarray, end: np.ndarray) -> float:
    """Blend radius in [m] at ``via``, between the chords start → via and via → end."""
    shorter = min(float(np.linalg.norm(via - start)), float(np.linalg.norm(end - via)))
    return min(MAX_BLEND_RADIUS, BLEND_CHORD_FRACTION * shorter)
