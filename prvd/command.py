"""The one shape of a ``prvd`` subcommand, and the rule that keeps a user's files safe.

Every subcommand is a :class:`Command`: its arguments, the files it reads, the files it
writes, and the work. :func:`run_command` runs any of them the same way:

1. parse the arguments (argparse; a usage error exits 2);
2. check the outputs before any work (:func:`check_outputs`): a command never writes over
   a file it reads, and no two of its outputs are the same file;
3. run the work with a progress bar on stderr unless ``--quiet`` (:meth:`Console.progress`);
   outputs are written atomically, to a hidden temporary file renamed into place
   (:func:`write_atomic`), so an error or Ctrl-C leaves no half-written file;
4. map errors to exit codes: a :class:`PrvdError` prints ``prvd CMD: error: …`` and exits 2,
   Ctrl-C exits 130.
"""

from __future__ import annotations

import argparse
import contextlib
import os
import sys
from collections.abc import Callable, Iterable, Iterator
from dataclasses import dataclass
from pathlib import Path

from .errors import OutputExistsError, PrvdError


@dataclass(frozen=True)
class Command:
    """A ``prvd`` subcommand.

    Attributes:
        name: The subcommand (``prvd NAME``).
        help: One line for ``prvd --help``.
        description: The paragraph of ``prvd NAME --help``.
        arguments: Adds the subcommand's arguments to its parser.
        run: The work: takes the parsed arguments and a :class:`Console`, returns the exit code.
        inputs: The files and folders the command reads, from the parsed arguments.
        outputs: The files and folders the command writes, from the parsed arguments.
        quiet: Whether the command has ``-q``/``--quiet``.
    """

    name: str
    help: str
    description: str
    arguments: Callable[[argparse.ArgumentParser], None]
    run: Callable[[argparse.Namespace, Console], int]
    inputs: Callable[[argparse.Namespace], Iterable[str | os.PathLike | None]] = lambda args: ()
    outputs: Callable[[argparse.Namespace], Iterable[str | os.PathLike | None]] = lambda args: ()
    quiet: bool = True


@dataclass
class Console:
    """What a command says: summaries on stdout, progress on stderr; silent when quiet."""

    quiet: bool = False

    def say(self, text: str) -> None:
        """Prints ``text`` unless quiet."""
        if not self.quiet:
            print(text)

    @contextlib.contextmanager
    def progress(self, total: int, unit: str, desc: str) -> Iterator[Callable[[int], None]]:
        """A progress bar over ``total`` ``unit``s; yields ``advance(n=1)``. Nothing when quiet."""
        if self.quiet:
            yield lambda n=1: None
            return
        from tqdm import tqdm

        bar = tqdm(total=total, unit=unit, desc=desc, dynamic_ncols=True)
        try:
            yield bar.update
        finally:
            bar.close()


def _same_file(a: Path, b: Path) -> bool:
    if a.exists() and b.exists():
        return os.path.samefile(a, b)
    return a.resolve() == b.resolve()


def _contains(folder: Path, path: Path) -> bool:
    folder, path = folder.resolve(), path.resolve()
    return path == folder or folder in path.parents


def check_outputs(
    command: str, inputs: Iterable[str | os.PathLike | None], outputs: Iterable[str | os.PathLike | None]
) -> None:
    """Refuses outputs that would write over an input, or over each other.

    An output file may not be an input file; an output folder may not be or hold an input
    that the command reads as a file (a folder of results may sit inside the demo set it was
    learned from, but not replace its ``rig.json``).

    Raises:
        OutputExistsError: An output is an input, or two outputs are the same file.
    """
    ins = [Path(p) for p in inputs if p is not None]
    outs = [Path(p) for p in outputs if p is not None]
    for out in outs:
        for src in ins:
            if _same_file(out, src) or (out.is_dir() and src.is_file() and _contains(out, src)):
                raise OutputExistsError(f"{command}: output {out} would overwrite the input {src}; "
                                        "choose another output")
    for i, a in enumerate(outs):
        for b in outs[i + 1:]:
            if _same_file(a, b):
                raise OutputExistsError(f"{command}: two outputs are the same file {a}; "
                                        "choose another output name")


@contextlib.contextmanager
def write_atomic(path: str | os.PathLike) -> Iterator[Path]:
    """Yields a hidden temporary path beside ``path``; renames it to ``path`` on success and
    removes it on any error, so ``path`` is never half-written."""
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    tmp = path.with_name(f".{path.name}.partial{path.suffix}")
    try:
        yield tmp
        os.replace(tmp, path)
    finally:
        if tmp.exists():
            tmp.unlink()


@dataclass(frozen=True)
class Bounded:
    """An argparse ``type=`` for a numeric option: a finite number within ``[low, high]``.

    Every numeric option of every command uses one, so that no NaN, infinity or absurd
    value reaches the work: argparse reports a value outside the bounds as
    ``prvd CMD: error: argument --fps: 1e+06 is above 240 Hz; valid: a number in [1, 240] Hz
    (REASON)`` and exits 2 before anything is written, and :meth:`help` puts the same range
    into ``--help``.

    Attributes:
        kind: ``int`` or ``float``.
        low: Smallest valid value, in ``unit``.
        high: Largest valid value, in ``unit``; ``inf`` for a finite number with no upper bound.
        unit: Unit of the value, for messages (``"Hz"``, ``"px"``, ``"m"``; ``""`` for a count).
        reason: Why the bounds are where they are, in a few words, for the error message.
    """

    kind: type = float
    low: float = -float("inf")
    high: float = float("inf")
    unit: str = ""
    reason: str = ""

    def __call__(self, text: str) -> int | float:
        try:
            value = self.kind(text)
        except ValueError:
            raise argparse.ArgumentTypeError(f"{text!r} is not {self._article()}; "
                                             f"valid: {self.range}") from None
        if value != value or value in (float("inf"), -float("inf")):
            raise argparse.ArgumentTypeError(f"{text} is not a finite number; valid: {self.range}")
        if value < self.low or value > self.high:
            side = (f"below {self._number(self.low)}" if value < self.low
                    else f"above {self._number(self.high)}")
            why = f" ({self.reason})" if self.reason else ""
            raise argparse.ArgumentTypeError(f"{text} is {side}{self._unit()}; valid: {self.range}{why}")
        return value

    def _article(self) -> str:
        return "an integer" if self.kind is int else "a number"

    def _unit(self) -> str:
        return f" {self.unit}" if self.unit else ""

    @staticmethod
    def _number(value: float) -> str:
        return f"{value:g}" if abs(value) < 1e6 or float(value) != int(value) else f"{int(value)}"

    @property
    def range(self) -> str:
        """``a number in [1, 240] Hz``, ``an integer >= 0``."""
        if self.high == float("inf"):
            text = f"{self._article()} >= {self._number(self.low)}" if self.low > -float("inf") else (
                f"a finite {self._article()[2:].lstrip()}")
            return text + self._unit()
        return f"{self._article()} in [{self._number(self.low)}, {self._number(self.high)}]{self._unit()}"

    def help(self, text: str, default: object = None) -> str:
        """``text`` with the range and the default: ``frame rate (a number in [1, 240] Hz; default: 30)``."""
        tail = f"; default: {default}" if default is not None else ""
        return f"{text} ({self.range}{tail})"


def add_commands(subparsers: argparse._SubParsersAction, commands: Iterable[Command]) -> None:
    """Adds each command's parser, with ``-q``/``--quiet`` where it has one."""
    for command in commands:
        parser = subparsers.add_parser(command.name, help=command.help, description=command.description)
        command.arguments(parser)
        if command.quiet:
            parser.add_argument("-q", "--quiet", action="store_true", help="no progress bars or summary")
        parser.set_defaults(_command=command)


def run_command(command: Command, args: argparse.Namespace) -> int:
    """Runs ``command`` on parsed ``args`` in the one shape; returns the exit code."""
    try:
        check_outputs(command.name, command.inputs(args), command.outputs(args))
        return command.run(args, Console(quiet=bool(getattr(args, "quiet", False))))
    except PrvdError as exc:
        print(f"prvd {command.name}: error: {exc}", file=sys.stderr)
        return 2
    except KeyboardInterrupt:
        print(f"prvd {command.name}: interrupted; no partial output was kept", file=sys.stderr)
        return 130
