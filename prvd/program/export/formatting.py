"""Number formatting shared by the exporters."""

from __future__ import annotations

import math

from ..commands import MAX_POSITION
from ..errors import ExportError
from ..numbers import format_number
from ..pose import Pose


def fixed(value: float, decimals: int) -> str:
    """``value`` with ``decimals`` decimals, trailing zeros dropped: ``400``, ``0.707107``, ``-0.2``.

    Negative zero (``-0.0`` or a value that rounds to it) is written ``0``.

    Raises:
        ExportError: ``value`` is not finite: no exported text holds ``inf`` or ``nan``.
    """
    if not math.isfinite(value):
        raise ExportError(f"cannot export the number {value}: every number of exported code is finite "
                          "(a --base or a program built in code out of the format's bounds?)")
    text = f"{value:.{decimals}f}"
    if "." in text:
        text = text.rstrip("0").rstrip(".")
    return "0" if text in ("-0", "") else text


def world_pose_text(pose: Pose) -> str:
    """``x y z roll pitch yaw (m, deg)``, the numbers as the ``*.prvd`` text writes a pose."""
    values = (*pose.position, *(math.degrees(a) for a in pose.rpy))
    return " ".join(format_number(v) for v in values) + " (m, deg)"


def check_base(base_in_world: Pose | None) -> None:
    """Refuses a robot base outside the ±10 m a program's positions may span.

    The targets are then within 20 m of the base, so the exporters' numbers stay finite
    (a base at 1e308 m would put ``-inf`` into RAPID's millimetres).

    Args:
        base_in_world: Pose of the robot base in the world (position in [m]), or None.

    Raises:
        ExportError: A coordinate of the base is outside [-10, 10] m or the base is no Pose.
    """
    if base_in_world is None:
        return
    if not isinstance(base_in_world, Pose):
        raise ExportError(f"base_in_world must be a Pose or None, got {type(base_in_world).__name__}")
    for name, value in zip(("x", "y", "z"), base_in_world.position):
        if not (math.isfinite(value) and abs(value) <= MAX_POSITION):
            raise ExportError(
                f"base {name} = {format_number(value)} m is outside [-{format_number(MAX_POSITION)}, "
                f"{format_number(MAX_POSITION)}] m, the span of a program's positions; the base is "
                "in metres in the world frame")
