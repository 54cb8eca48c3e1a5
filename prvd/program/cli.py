"""The ``prvd check`` and ``prvd export`` subcommands (:class:`prvd.command.Command`), for the
``prvd`` command to list."""

from __future__ import annotations

import argparse
import json
import sys
from pathlib import Path

from ..command import Bounded, Command
from ..errors import PrvdError, UnknownNameError
from .bezier import DEFAULT_CHORD_TOLERANCE
from .commands import MAX_ANGLE_DEG, MAX_POSITION
from .export import EXPORTERS, export_program
from .grammar import load_program
from .pose import Pose
from .writer import program_to_json, write_text_atomic

# Bounds of the numeric options (README, "Bounds of the options"). A chord tolerance is no
# finer than the 0.01 mm positions are written to, and no coarser than 0.1 m, at which a
# curve across a workcell would be one chord.
CHORD_TOLERANCE = Bounded(float, 1e-5, 0.1, "m", "from the text's 0.01 mm to a chord across a workcell")
# Each --base number is a finite number here; its own range (that of a program's poses:
# ±10 m, ±360 deg) is checked by _base, which names the component.
BASE_NUMBER = Bounded(float)
_BASE_NAMES = (("X", "m", MAX_POSITION), ("Y", "m", MAX_POSITION), ("Z", "m", MAX_POSITION),
               ("ROLL", "deg", MAX_ANGLE_DEG), ("PITCH", "deg", MAX_ANGLE_DEG), ("YAW", "deg", MAX_ANGLE_DEG))


def _check_arguments(check: argparse.ArgumentParser) -> None:
    check.add_argument("program", help="the .prvd file")
    check.add_argument("--json", action="store_true",
                       help="print the commands as a JSON list instead (numbers in m, deg, m/s, s)")


def _export_arguments(export: argparse.ArgumentParser) -> None:
    export.add_argument("program", help="the .prvd file")
    export.add_argument("--to", required=True, metavar="LANGUAGE",
                        help=f"target language: {' or '.join(sorted(EXPORTERS))}")
    export.add_argument("--out", help="file to write (default: print to stdout)")
    export.add_argument("--base", nargs=6, type=BASE_NUMBER, metavar=("X", "Y", "Z", "ROLL", "PITCH", "YAW"),
                        help="pose of the robot base in the world, in m and deg, within the range of a "
                        f"program's poses (X, Y, Z in [-{MAX_POSITION:g}, {MAX_POSITION:g}] m, angles in "
                        f"[-{MAX_ANGLE_DEG:g}, {MAX_ANGLE_DEG:g}] deg); targets are given relative to it "
                        "(default: the base is the world frame)")
    export.add_argument("--chord-tolerance", type=CHORD_TOLERANCE, default=DEFAULT_CHORD_TOLERANCE,
                        metavar="M",
                        help=CHORD_TOLERANCE.help("largest distance between a sampled CURVE and the Bezier",
                                                  f"{DEFAULT_CHORD_TOLERANCE:g}"))


def program_commands() -> list[Command]:
    """``prvd check`` and ``prvd export``, for the ``prvd`` command (:mod:`prvd.cli`)."""
    return [
        Command(
            "check", "validate a .prvd robot program",
            "Parse a .prvd robot program and check every rule of the format: command names, "
            "counts of numbers, ranges (SPEED > 0 m/s, apertures >= 0 m, angles within 360 deg, ...), "
            "PROGRAM first, a MOVE before any MOVES, CURVE or ROTATE. Prints 'PROGRAM: N commands, ok', "
            "or the first error as 'prvd check: error: FILE:LINE: message' on stderr with exit code 2.",
            _check_arguments, lambda args, console: run_check(args), quiet=False,
        ),
        Command(
            "export", "translate a .prvd program to a robot language",
            "Translate a .prvd robot program to URScript (Universal Robots: a def with movej, "
            "movel, movep) or ABB RAPID (a MODULE with MoveJ and MoveL to robtargets). CURVE is "
            "sampled into chords within --chord-tolerance of the Bezier; OPEN and CLOSE call a "
            "placeholder gripper routine at the top of the output, to adapt to your gripper.",
            _export_arguments, lambda args, console: run_export(args), quiet=False,
            inputs=lambda a: [a.program], outputs=lambda a: [a.out],
        ),
    ]


def run_check(args: argparse.Namespace) -> int:
    """``prvd check PROGRAM [--json]``: 0 if the program is valid.

    Raises:
        ProgramFileError: The file cannot be read.
        ProgramSyntaxError: The program breaks the grammar (``prvd check: error: FILE:LINE: ...``,
            exit 2, like every command's errors).
    """
    program = load_program(args.program)
    if args.json:
        print(json.dumps(program_to_json(program), indent=2))
    else:
        n = len(program.commands)
        print(f"{args.program}: {n} command{'s' if n != 1 else ''}, ok")
    return 0


def run_export(args: argparse.Namespace) -> int:
    """``prvd export PROGRAM --to LANGUAGE [--out FILE]``: prints or writes the exported text.

    Raises:
        UnknownNameError: An unknown ``--to``.
        ProgramSyntaxError: The program is malformed (nothing is written).
        PrvdError: A bad ``--base`` or ``--chord-tolerance``.
    """
    if args.to not in EXPORTERS:
        raise UnknownNameError("exporter", args.to, EXPORTERS)
    program = load_program(args.program)
    base = _base(args.base)
    text = export_program(program, args.to, base_in_world=base, chord_tolerance=args.chord_tolerance)
    if args.out is None:
        sys.stdout.write(text)
    else:
        write_text_atomic(Path(args.out), text)
    return 0


def _base(values: list[float] | None) -> Pose | None:
    """The ``--base`` pose, each number checked against the range of a program's poses.

    Raises:
        PrvdError: A number outside its range, named with its metavar.
    """
    if values is None:
        return None
    for value, (name, unit, limit) in zip(values, _BASE_NAMES):
        if abs(value) > limit:
            raise PrvdError(f"--base {name} = {value:g} {unit} is outside [-{limit:g}, {limit:g}] {unit}, "
                            f"the range of a program's {'positions' if unit == 'm' else 'angles'} "
                            f"(the base is in {'metres' if unit == 'm' else 'degrees'} in the world frame)")
    return Pose.from_degrees(*values)
