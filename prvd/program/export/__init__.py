"""Exporters of programs to robot languages: URScript (Universal Robots) and RAPID (ABB)."""

from __future__ import annotations

from collections.abc import Callable

from ...errors import UnknownNameError
from ..program import Program
from .rapid import export_rapid as export_rapid
from .urscript import export_urscript as export_urscript

# Each exporter takes the program and keyword options (base_in_world, chord_tolerance, ...).
EXPORTERS: dict[str, Callable[..., str]] = {"urscript": export_urscript, "rapid": export_rapid}


def export_program(program: Program, to: str, **options) -> str:
    """The program in the robot language ``to``.

    Args:
        program: The program.
        to: A key of ``EXPORTERS``: ``"urscript"`` or ``"rapid"``.
        **options: Keyword options of that exporter (``base_in_world``, ``chord_tolerance``).

    Returns:
        The exported text.

    Raises:
        UnknownNameError: ``to`` is no exporter; the message lists those that exist.
        ExportError: ``base_in_world`` stands outside the workcell (``formatting.check_base``).
    """
    try:
        exporter = EXPORTERS[to]
    except KeyError:
        raise UnknownNameError("exporter", to, EXPORTERS) from None
    return exporter(program, **options)

