"""Writing programs: the canonical ``*.prvd`` text, and the JSON list of ``prvd check --json``.

The canonical text is the header comment (:data:`HEADER`), the PROGRAM line if the program
has a name, then one command per line: the upper-case keyword and its numbers, separated by
single spaces, each number rounded to the resolution of its unit and trailing zeros trimmed
(:func:`prvd.program.numbers.format_value`: 0.01 mm, 0.001°, 0.1 mm/s, 1 ms), then, if the
command has a comment, two spaces, ``# `` and the comment. So
``write_program(parse_program(write_program(p))) == write_program(p)`` exactly, and
``parse_program(write_program(p)) == p.rounded()`` (equal to ``p`` if ``p`` was parsed).
"""

from __future__ import annotations

import os
from pathlib import Path
from typing import Any

from .errors import ProgramFileError
from .numbers import format_value, round_value
from .program import Program

# The parser drops comment-only lines, so the header comes back unchanged on every rewrite.
HEADER = ("# prvd program: x y z [m], roll pitch yaw [deg] (R = Rz(yaw) Ry(pitch) Rx(roll)), "
          "SPEED [m/s], OPEN/CLOSE [m], DELAY [s]\n"
          "# written to 0.01 mm (positions, apertures), 0.001 deg, 0.1 mm/s and 1 ms; "
          "a comment after a command stays with it")


def write_program(program: Program) -> str:
    """The canonical text of ``program``, ending with a newline."""
    lines = [HEADER]
    if program.name is not None:
        lines.append(f"PROGRAM {program.name}")
    for command, comment in program.annotated():
        line = " ".join([command.keyword, *map(format_value, command.args(), command.arg_units)])
        lines.append(line if comment is None else f"{line}  # {comment}")
    return "\n".join(lines) + "\n"


def save_program(program: Program, path: str | os.PathLike[str]) -> Path:
    """Writes the canonical text of ``program`` to ``path``, atomically.

    Returns:
        The path written.

    Raises:
        ProgramFileError: The file cannot be written (nothing is left behind).
    """
    path = Path(path)
    write_text_atomic(path, write_program(program))
    return path


def program_to_json(program: Program) -> list[dict[str, Any]]:
    """The program as a JSON-ready list, one object per command line of its text.

    Each object has ``"command"`` (the keyword), the command's numbers under their names,
    in the text's units (m, deg, m/s, s), rounded as the text writes them, and
    ``"comment"`` if the command has one: ``{"command": "MOVE", "x": 0.4, "y": 0.0, "z": 0.3,
    "roll": 180.0, "pitch": 0.0, "yaw": 90.0, "comment": "reach"}``. A named program starts
    with ``{"command": "PROGRAM", "name": ...}``.
    """
    out: list[dict[str, Any]] = []
    if program.name is not None:
        out.append({"command": "PROGRAM", "name": program.name})
    for command, comment in program.annotated():
        entry: dict[str, Any] = {"command": command.keyword}
        entry.update(zip(command.arg_names, map(round_value, command.args(), command.arg_units)))
        if comment is not None:
            entry["comment"] = comment
        out.append(entry)
    return out


def write_text_atomic(path: Path, text: str) -> None:
    """Writes ``text`` to ``path`` through a temporary file in the same folder and a rename.

    Raises:
        ProgramFileError: The folder does not exist or cannot be written; nothing is left behind.
    """
    # open() creates the file with the usual permissions (0666 less the umask); mkstemp's are 0600.
    tmp = path.with_name(f".{path.name}.partial")
    try:
        with open(tmp, "w", encoding="utf-8", newline="\n") as f:
            f.write(text)
        os.replace(tmp, path)
    except OSError as exc:
        tmp.unlink(missing_ok=True)
        raise ProgramFileError(f"cannot write {path}: {exc.strerror or exc}") from None
    except BaseException:
        tmp.unlink(missing_ok=True)
        raise
