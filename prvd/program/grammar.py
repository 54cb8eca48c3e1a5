r"""The ``*.prvd`` robot program format: its grammar, its rules, and the parser.

A program is plain UTF-8 text with one command per line. Example::

    # pick a part and place it 20 cm further along y
    PROGRAM pick_place
    SPEED 0.2                       # tool speed [m/s] of the motions that follow
    OPEN 0.08                       # gripper opening [m]
    MOVE 0.4 0 0.3 180 0 90         # joint motion to x y z [m], roll pitch yaw [deg]
    MOVES 0.4 0 0.2 180 0 90        # straight down 10 cm
    CLOSE 0.02
    DELAY 0.5                       # [s]
    MOVES 0.4 0 0.3 180 0 90
    CURVE 0.4 0 0.4 0.4 0.2 0.4 0.4 0.2 0.3 180 0 90   # arch through two control points
    ROTATE 180 0 0                  # turn the tool at the current position
    OPEN 0.08

Grammar (EBNF; ``{ }`` repeats, ``[ ]`` is optional, ``|`` separates choices)::

    program   = { line } ;
    line      = [ blank ] [ statement [ blank ] ] [ comment ] end of line ;
    comment   = "#" { any character but end of line } ;  (* kept with a command statement *)
    statement = "PROGRAM" blank name
              | "SPEED" blank number                 (* v [m/s] *)
              | "OPEN" blank number                  (* aperture [m] *)
              | "CLOSE" blank number                 (* aperture [m] *)
              | "MOVE" blank pose
              | "MOVES" blank pose
              | "CURVE" blank point blank point blank pose
              | "ROTATE" blank angles
              | "DELAY" blank number ;               (* t [s] *)
    pose      = point blank angles ;
    point     = number blank number blank number ;   (* x y z [m], world frame *)
    angles    = number blank number blank number ;   (* roll pitch yaw [deg] *)
    name      = ( letter | "_" ) { letter | digit | "_" } ;
    number    = [ "+" | "-" ] ( digits [ "." [ digits ] ] | "." digits )
                [ ( "e" | "E" ) [ "+" | "-" ] digits ] ;
    digits    = digit { digit } ;
    blank     = white { white } ;                    (* white: space, tab, other whitespace *)

Comments never change what a program does, and any text may follow ``#``. A comment on a
command's line belongs to that command: its text after the first ``#``, stripped of
surrounding whitespace, is kept in ``Program.comments`` and written back as
``COMMAND numbers  # comment`` (``program_from_path`` puts each command's sub-task there:
``MOVES ...  # grasp``). A comment alone on its line, or after the PROGRAM line, is dropped,
so the writer's header comes back unchanged. (The parser used to drop every comment; a text
that parsed then parses to the same commands now.)

Keywords are ASCII letters, case-insensitive (``move`` is ``MOVE``; ``ſpeed``, whose long s
Python's ``str.upper()`` turns into an S, is no keyword); the writer uses upper case. A line
ends at ``\n``; a ``\r`` before it is dropped; a byte-order mark at the start of a file is
ignored. Letters and digits are ASCII; ``nan``, ``inf`` and ``1_000`` are not numbers.

Meaning:

- Poses are of the tool (TCP) in the world frame, z up. Roll, pitch and yaw are extrinsic
  X-Y-Z angles: ``R = Rz(yaw) Ry(pitch) Rx(roll)``.
- ``PROGRAM name`` names the program; it is optional and, if present, the first command.
- ``SPEED v`` sets the tool speed of the motions that follow; before the first SPEED it is
  0.25 m/s (``commands.DEFAULT_SPEED``).
- ``OPEN a`` and ``CLOSE a`` drive the gripper to an opening ``a``.
- ``MOVE`` is a joint-interpolated motion to a pose (only its end is defined); ``MOVES`` a
  straight-line motion; ``CURVE x1 y1 z1 x2 y2 z2 x y z roll pitch yaw`` a cubic Bézier
  from the current position through the control points (x1, y1, z1) and (x2, y2, z2) to
  the end pose; ``ROTATE roll pitch yaw`` turns the tool at the current position. Along
  MOVES and CURVE the orientation turns from the current one to the target's (slerp).
- Every motion ends at rest at its target. ``DELAY t`` waits ``t`` seconds.

Rules, each reported with its line (:class:`~prvd.program.errors.ProgramSyntaxError`):

- Every number is bounded (``prvd.program.commands``, each bound beside its reason):
  ``0.0001 <= v <= 10`` m/s (0.0001 m/s is the resolution of speeds: a slower speed would
  be written 0, and v = 0 never arrives); ``0 <= a <= 1`` m; ``0 <= t <= 600`` s (ten
  minutes: longer is almost surely milliseconds, and a simulated wait is stepped every
  2 ms); every coordinate within ±10 m and every angle within ±360° (larger values are
  almost always millimetres or typos). A parsed program's numbers are therefore finite and
  small enough that every exporter writes them as finite numbers, no speed as 0.
- Numbers are finite; each command has exactly its count of numbers.
- PROGRAM at most once, before every other command, with a valid name.
- MOVES, CURVE and ROTATE start from the current pose, which is unknown until the first
  MOVE: they cannot come before it.

The writer (:mod:`prvd.program.writer`) gives each program one canonical text, its numbers
rounded to a resolution set by their unit (0.01 mm for positions and apertures, 0.001° for
angles, 0.1 mm/s for speeds, 1 ms for times: :mod:`prvd.program.numbers`), which parses back
to the program so rounded (``p.rounded()``), comments included.
"""

from __future__ import annotations

import difflib
import math
import os
from dataclasses import replace
from pathlib import Path

from .commands import COMMANDS, Command, count_message, sequence_message
from .errors import ProgramFileError, ProgramSyntaxError, ProgramValueError
from .numbers import describe_bad_number, is_number
from .program import NAME, NAME_RULE, Program

KEYWORDS = ("PROGRAM", *COMMANDS)
# Words of URScript, RAPID and everyday speech that a user may reach for, and our keyword.
_OTHER_LANGUAGES = {
    "MOVEJ": "MOVE", "MOVEL": "MOVES", "MOVEP": "MOVES", "MOVEC": "CURVE", "SLEEP": "DELAY",
    "WAIT": "DELAY", "WAITTIME": "DELAY", "GRIP": "CLOSE", "GRASP": "CLOSE", "RELEASE": "OPEN",
    "VELOCITY": "SPEED",
}


# Commands a program may hold: a learned program has tens and a hand-written one hundreds;
# `prvd execute` plans and simulates each in turn, at about 20 ms of CPU time for a 5 cm MOVE,
# so 10,000 run for minutes, and a million lines (hours) is a generated file gone wrong.
MAX_COMMANDS = 10_000


def parse_program(text: str, path: str | os.PathLike[str] = "<string>") -> Program:
    """Parses ``*.prvd`` text.

    Args:
        text: The program text.
        path: Where the text came from, for error messages.

    Returns:
        The program (``source`` is None; :func:`load_program` sets it).

    Raises:
        ProgramSyntaxError: The first line that breaks the grammar or a rule, with a message
            that says what would be valid.
    """
    name: str | None = None
    name_line = 0
    commands: list[Command] = []
    have_move = False
    comments: list[str | None] = []
    lines: list[int] = []
    for number, raw in enumerate(text.removeprefix("\ufeff").split("\n"), start=1):
        code, _, comment = raw.partition("#")
        tokens = code.split()
        if not tokens:
            continue
        keyword = tokens[0].upper()
        try:
            if not tokens[0].isascii():
                # str.upper() maps some non-ASCII letters onto ASCII ones ("ſpeed" -> "SPEED").
                raise _Error(_non_ascii_message(tokens[0]))
            if keyword == "PROGRAM":
                if name is not None:
                    raise _Error(f"PROGRAM given twice; the program is already named {name!r} "
                                 f"on line {name_line}")
                if commands:
                    raise _Error(f"PROGRAM must come before every other command; "
                                 f"{commands[0].keyword} comes first")
                name, name_line = _parse_name(tokens[1:]), number
                continue
            cls = COMMANDS.get(keyword)
            if cls is None:
                raise _Error(_unknown_message(tokens[0]))
            if cls.starts_at_current_pose and not have_move:
                raise _Error(sequence_message(keyword))
            command = cls.from_args(_parse_numbers(cls, tokens[1:]))
        except (_Error, ProgramValueError) as exc:
            raise ProgramSyntaxError(path, number, str(exc)) from None
        if len(commands) == MAX_COMMANDS:
            raise ProgramSyntaxError(path, number, f"more than {MAX_COMMANDS} commands; a program holds at "
                                     f"most {MAX_COMMANDS} (a learned one has tens; each is planned and "
                                     "simulated in turn): split it")
        have_move = have_move or keyword == "MOVE"
        commands.append(command)
        comments.append(comment.strip() or None)
        lines.append(number)
    return Program(name, tuple(commands), comments=tuple(comments), lines=tuple(lines))


def load_program(path: str | os.PathLike[str]) -> Program:
    """Reads and parses a ``*.prvd`` file.

    Args:
        path: The file.

    Returns:
        The program, with ``source`` set to ``path``.

    Raises:
        ProgramFileError: The file cannot be read.
        ProgramSyntaxError: The text is not UTF-8 or breaks the grammar.
    """
    path = Path(path)
    try:
        data = path.read_bytes()
    except OSError as exc:
        raise ProgramFileError(f"cannot read program {path}: {exc.strerror or exc}") from None
    try:
        text = data.decode("utf-8-sig")
    except UnicodeDecodeError as exc:
        line = data[:exc.start].count(b"\n") + 1
        raise ProgramSyntaxError(path, line, f"not UTF-8 text (byte 0x{data[exc.start]:02x}); "
                                 "a program is plain UTF-8 text") from None
    return replace(parse_program(text, path), source=path)


class _Error(Exception):
    """A rule broken on the line being parsed; becomes a ProgramSyntaxError with the line."""


def _parse_name(args: list[str]) -> str:
    if not args:
        raise _Error(f"PROGRAM needs a name; {NAME_RULE}")
    if not NAME.fullmatch(args[0]):
        raise _Error(f"bad program name {args[0]!r}; {NAME_RULE}")
    if len(args) > 1:
        raise _Error(f"unexpected {args[1]!r} after the program name; a name has no spaces "
                     f"(write {'_'.join(args)!r} for one name), comments start with #")
    return args[0]


def _parse_numbers(cls: type[Command], args: list[str]) -> list[float]:
    n = len(cls.arg_names)
    values = []
    for k, token in enumerate(args):
        if not is_number(token):
            if k >= n:
                raise _Error(f"unexpected {token!r} after the {n} number{'s' if n != 1 else ''} of "
                             f"{cls.keyword}; comments start with #")
            raise _Error(f"{cls.keyword} {cls.arg_names[k]} must be a number in {cls.arg_units[k]}, "
                         f"got {token!r}: {describe_bad_number(token)}")
        value = float(token)
        if not math.isfinite(value):  # a literal such as 1e999
            raise _Error(f"{cls.keyword} {cls.arg_names[min(k, n - 1)]} = {token} overflows to "
                         "infinity; numbers must be finite")
        values.append(value)
    if len(values) != n:
        raise _Error(count_message(cls, len(values)))
    return values


def _non_ascii_message(word: str) -> str:
    char = next(c for c in word if not c.isascii())
    return (f"unknown command {word!r}: {char!r} (U+{ord(char):04X}) is not an ASCII letter; keywords "
            f"are ASCII, in any case: {', '.join(sorted(KEYWORDS))}")


def _unknown_message(word: str) -> str:
    close = [_OTHER_LANGUAGES[word.upper()]] if word.upper() in _OTHER_LANGUAGES else (
        difflib.get_close_matches(word.upper(), KEYWORDS, n=1))
    hint = f" (did you mean {close[0]}?)" if close else ""
    return f"unknown command {word!r}{hint}; valid: {', '.join(sorted(KEYWORDS))}"
