"""A robot program: an optional name, a sequence of commands, and a comment on each.

The comments sit beside the commands, not in them: ``program.commands`` is the plain tuple
of commands that the motions and the exporters read, and two commands are equal whatever
their comments. A program's equality does include its comments, since they are part of its
text (``parse_program(write_program(p)) == p.rounded()``).
"""

from __future__ import annotations

import re
from collections.abc import Iterator
from dataclasses import dataclass, field
from pathlib import Path

from .commands import COMMANDS, Command, Move, sequence_message
from .errors import ProgramValueError

NAME = re.compile(r"[A-Za-z_][A-Za-z0-9_]*", re.ASCII)
NAME_RULE = "a name starts with a letter or _ and goes on with letters, digits or _ ([A-Za-z_][A-Za-z0-9_]*)"


@dataclass(frozen=True)
class Program:
    """A robot program, the in-memory form of a ``*.prvd`` file.

    Attributes:
        name: The name of its PROGRAM line, or None if it has none.
        commands: The commands in order (a tuple; any iterable is converted).
        source: The file it was loaded from, if any; not part of equality.
        comments: The comment after each command, or None: one per command, or empty for
            none at all (then it becomes None for each). The writer prints it after the
            command, ``MOVES ...  # grasp``; :func:`prvd.program.program_from_path` puts
            each command's sub-task there. Stored stripped; a blank one becomes None.
        lines: The 1-based line of each command in ``source`` (the parser sets them), or
            empty when the program was built in code; not part of equality.

    Raises:
        ProgramValueError: A bad name, an element that is not a command, a MOVES, CURVE
            or ROTATE before the first MOVE, or comments that do not match the commands
            (another count, not a string, a line break inside).
    """

    name: str | None = None
    commands: tuple[Command, ...] = ()
    source: Path | None = field(default=None, compare=False)
    comments: tuple[str | None, ...] = ()
    lines: tuple[int, ...] = field(default=(), compare=False)

    def __post_init__(self) -> None:
        if self.name is not None and not (isinstance(self.name, str) and NAME.fullmatch(self.name)):
            raise ProgramValueError(f"bad program name {self.name!r}: {NAME_RULE}")
        commands = tuple(self.commands)
        object.__setattr__(self, "commands", commands)
        if self.source is not None:
            object.__setattr__(self, "source", Path(self.source))
        for k, command in enumerate(commands):
            if COMMANDS.get(getattr(command, "keyword", None)) is not type(command):
                raise ProgramValueError(f"command {k} is not a prvd command: {command!r}")
        k = first_sequence_error(commands)
        if k is not None:
            raise ProgramValueError(f"command {k}: {sequence_message(commands[k].keyword)}")
        object.__setattr__(self, "comments", _check_comments(self.comments, len(commands)))
        lines = tuple(self.lines)
        if lines and (len(lines) != len(commands) or not all(isinstance(n, int) and n >= 1 for n in lines)):
            raise ProgramValueError(f"lines {lines!r}: give one line number >= 1 per command "
                                    f"({len(commands)}) or none")
        object.__setattr__(self, "lines", lines)

    def location(self, k: int) -> str:
        """Where command ``k`` (0-based) is written: ``program.prvd:7``, ``line 7`` or ``command 8``."""
        if not self.lines:
            return f"command {k + 1}"
        return f"{self.source}:{self.lines[k]}" if self.source is not None else f"line {self.lines[k]}"

    def annotated(self) -> Iterator[tuple[Command, str | None]]:
        """Each command with its comment (None if it has none)."""
        return zip(self.commands, self.comments)

    def rounded(self) -> Program:
        """The program as its text holds it: every number rounded to the text's resolution.

        ``parse_program(write_program(p)) == p.rounded()`` exactly (see
        :mod:`prvd.program.numbers` for the resolutions).
        """
        return Program(name=self.name, commands=tuple(c.rounded() for c in self.commands),
                       source=self.source, comments=self.comments, lines=self.lines)

    def to_text(self) -> str:
        """The canonical ``*.prvd`` text (see :func:`prvd.program.write_program`)."""
        from .writer import write_program

        return write_program(self)


def first_sequence_error(commands: tuple[Command, ...]) -> int | None:
    """Index of the first command that starts at the current pose before any MOVE, or None."""
    for k, command in enumerate(commands):
        if isinstance(command, Move):
            return None
        if command.starts_at_current_pose:
            return k
    return None


def _check_comments(comments, n: int) -> tuple[str | None, ...]:
    """The comments of ``n`` commands, stripped, blank ones None; () means none at all."""
    comments = tuple(comments)
    if not comments:
        return (None,) * n
    if len(comments) != n:
        raise ProgramValueError(f"{len(comments)} comments for {n} commands; give one per command "
                                "(None for none) or none at all")
    out: list[str | None] = []
    for k, comment in enumerate(comments):
        if comment is not None:
            if not isinstance(comment, str):
                raise ProgramValueError(f"comment {k} must be a string or None, got {comment!r}")
            if "\n" in comment:
                raise ProgramValueError(f"comment {k} has a line break: {comment!r}; a comment "
                                        "ends its command's line")
            comment = comment.strip() or None
        out.append(comment)
    return tuple(out)
