"""The one shape of a ``prvd`` subcommand, and the rule that keeps a user's files safe.

Every subcommand is a :class:`Command`: its arguments, the files it reads, the files it
writes, and the work. :func:`run_command` runs any of them the same way:

1. parse the arguments (argparse; a usage error exits 2);
2. check the outputs before any work (:func:`check_outputs`);
3. run the work with a progress bar on stderr unless ``--quiet`` (:meth:`Console.progress`);
   outputs are written atomically, to a hidden temporary file renamed into place
   (:func:`write_atomic`), so an error or Ctrl-C leaves no half-written file;
4. record what was written in the output folder's manifest (:func:`record_outputs`), and
   remove every folder the command created and left empty, whatever happened;
5. map errors to exit codes: a :class:`PrvdError` prints ``prvd CMD: error: …`` and exits 2,
   Ctrl-C exits 130.

The rule: a command never writes over a file that it reads, or over one that it did not
write itself, and it removes only what it wrote. What prvd wrote is what a manifest lists:
each folder prvd writes into holds ``.prvd-outputs.json`` (``prvd-outputs/1``), naming for
each entry the command, prvd's version, and for a file its size in [bytes] and SHA-256, so a
file the user edited since is no longer prvd's. A demo dir is also recognised by its own
layout (``meta.json`` with ``"format": "prvd-demo/1"``, ``rig.json``, ``markers.json``,
``truth.npz``, the views and masks, and nothing else that its own manifest does not list).
A symbolic link is never prvd's. Checking costs a directory listing and a hash of each
existing output: about 15 ms of CPU time for a ``prvd run`` folder of 1,600 files and 3.3 MB.
"""

from __future__ import annotations

import argparse
import contextlib
import hashlib
import json
import os
import re
import sys
from collections.abc import Callable, Iterable, Iterator
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from .errors import OutputExistsError, PrvdError
from .schema import dumps

MANIFEST = ".prvd-outputs.json"
MANIFEST_FORMAT = "prvd-outputs/1"
DEMO_FORMAT = "prvd-demo/1"
# The entries of a demo dir besides its views (DESIGN.md, "a demo dir").
_DEMO_FILES = frozenset({"meta.json", "rig.json", "markers.json", "truth.npz"})
_FRAME = re.compile(r"\d+\.png")
# write_atomic's and the stages' temporary names: ".NAME.partial" with an optional suffix.
_TEMP = re.compile(r"\..+\.partial(\.[A-Za-z0-9]+)?")


@dataclass(frozen=True)
class OutputFile:
    """A file a command writes.

    Attributes:
        path: The file.
        suffixes: The name endings its format allows, e.g. ``(".npz",)``; any when empty.
        what: How the user named it, for messages (``--out``, ``--video``).
        kind: What the file is, for messages (``tracks file``).
    """

    path: Path
    suffixes: tuple[str, ...] = ()
    what: str = "output"
    kind: str = "file"


@dataclass(frozen=True)
class OutputFolder:
    """A folder a command writes its results into.

    Attributes:
        path: The folder.
        overwrite: Whether the command may replace what prvd wrote there before (``--overwrite``);
            without it the folder must be missing or empty.
        what: How the user named it, for messages.
    """

    path: Path
    overwrite: bool = False
    what: str = "--out"


Output = OutputFile | OutputFolder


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
        outputs: What the command writes, from the parsed arguments: :class:`OutputFile` and
            :class:`OutputFolder` (a plain path is an :class:`OutputFile` of any format).
        quiet: Whether the command has ``-q``/``--quiet``.
    """

    name: str
    help: str
    description: str
    arguments: Callable[[argparse.ArgumentParser], None]
    run: Callable[[argparse.Namespace, Console], int]
    inputs: Callable[[argparse.Namespace], Iterable[str | os.PathLike | None]] = lambda args: ()
    outputs: Callable[[argparse.Namespace], Iterable[str | os.PathLike | Output | None]] = lambda args: ()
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


# What prvd wrote: manifests and demo dirs.


def _version() -> str:
    from . import __version__

    return __version__


def _sha256(path: Path) -> str:
    h = hashlib.sha256()
    with open(path, "rb") as f:
        for block in iter(lambda: f.read(1 << 20), b""):
            h.update(block)
    return h.hexdigest()


def _hidden(name: str) -> bool:
    """The manifest and temporary names: prvd's own, never listed."""
    return name == MANIFEST or name.startswith(MANIFEST + ".") or bool(_TEMP.fullmatch(name))


def read_manifest(folder: str | os.PathLike) -> dict[str, dict]:
    """The entries of ``folder``'s manifest by name; empty when it has none or it is not one."""
    try:
        doc = json.loads((Path(folder) / MANIFEST).read_text(encoding="utf-8"))
    except (OSError, ValueError):
        return {}
    if not isinstance(doc, dict) or doc.get("format") != MANIFEST_FORMAT:
        return {}
    if not isinstance(doc.get("entries"), dict):
        return {}
    return {k: v for k, v in doc["entries"].items() if isinstance(v, dict)}


def _write_manifest(folder: Path, entries: dict[str, dict]) -> None:
    doc = {"format": MANIFEST_FORMAT, "entries": dict(sorted(entries.items()))}
    with write_atomic(folder / MANIFEST) as tmp:
        tmp.write_text(dumps(doc, str(folder / MANIFEST)), encoding="utf-8")


def _demo_problem(folder: Path) -> str | None:
    """Why ``folder`` is not a demo dir prvd wrote, or None if it is one."""
    try:
        meta = json.loads((folder / "meta.json").read_text(encoding="utf-8"))
    except (OSError, ValueError):
        return "has no readable meta.json"
    if not isinstance(meta, dict) or meta.get("format") != DEMO_FORMAT:
        return f"has a meta.json that is not {DEMO_FORMAT}"
    cameras = meta.get("cameras")
    if not isinstance(cameras, list) or not all(isinstance(c, str) for c in cameras):
        return "has a meta.json without its list of cameras"
    manifest = read_manifest(folder)
    for entry in folder.iterdir():
        name = entry.name
        if _hidden(name):
            continue
        if entry.is_symlink():
            return f"holds {name}, a symbolic link"
        if name in _DEMO_FILES or name in {f"{c}.mp4" for c in cameras}:
            if not entry.is_file():
                return f"holds {name}, which is not a file"
            continue
        if name in cameras and _only_frames(entry):
            continue
        if name == "masks" and entry.is_dir() and all(
                p.name in cameras and _only_frames(p) for p in entry.iterdir()):
            continue
        reason = _not_ours(entry, manifest)
        if reason is not None:
            return f"holds {name}, which {reason}"
    return None


def _only_frames(folder: Path) -> bool:
    return folder.is_dir() and not folder.is_symlink() and all(
        _FRAME.fullmatch(p.name) and p.is_file() and not p.is_symlink() for p in folder.iterdir())


def _demo_digest(folder: Path) -> dict[str, str]:
    return {name: _sha256(folder / name) for name in ("meta.json", "rig.json", "markers.json")
            if (folder / name).is_file()}


def _not_ours(path: Path, manifest: dict[str, dict] | None = None) -> str | None:
    """Why ``path`` is not something prvd wrote (for a message), or None if prvd wrote it.
    What cannot be read (no permission) is not prvd's to replace."""
    try:
        return _why_not_ours(path, manifest)
    except OSError as exc:
        return f"cannot be read ({exc.strerror or exc})"


def _why_not_ours(path: Path, manifest: dict[str, dict] | None) -> str | None:
    if manifest is None:
        manifest = read_manifest(path.parent)
    entry = manifest.get(path.name)
    if path.is_symlink():
        return "is a symbolic link"
    if path.is_dir():
        demo = _demo_problem(path)
        if demo is None:
            listed = entry is not None and entry.get("kind") == "demo"
            if listed and entry.get("sha256") != _demo_digest(path):
                return "is a demo dir whose meta.json, rig.json or markers.json changed since prvd wrote it"
            return None
        if entry is None or entry.get("kind") != "folder":
            return (f"is a folder that {demo}" if (path / "meta.json").exists()
                    else "is a folder prvd did not write")
        inner = read_manifest(path)
        for child in path.iterdir():
            if not _hidden(child.name):
                reason = _not_ours(child, inner)
                if reason is not None:
                    return f"holds {child.name}, which {reason}"
        return None
    if not path.is_file():
        return "is not a regular file"
    if entry is None or entry.get("kind") != "file":
        return "was not written by prvd"
    if entry.get("size") != path.stat().st_size or entry.get("sha256") != _sha256(path):
        return "was changed since prvd wrote it"
    return None


def not_prvd_output(path: str | os.PathLike) -> str | None:
    """Why prvd did not write ``path`` (``"is a symbolic link"``, for a message), or None if it did."""
    return _not_ours(Path(path))


def is_prvd_output(path: str | os.PathLike) -> bool:
    """Whether prvd wrote ``path`` (its folder's manifest lists it unchanged, or it is a demo dir)."""
    return _not_ours(Path(path)) is None


def record_outputs(command: str, paths: Iterable[str | os.PathLike]) -> None:
    """Lists each of ``paths`` (files and folders, recursively) in its folder's manifest as
    written by ``prvd command``. An entry already listed unchanged keeps its record."""
    by_folder: dict[Path, dict[str, dict]] = {}
    for p in paths:
        _record(command, Path(p), by_folder)
    for folder, entries in by_folder.items():
        _write_manifest(folder, entries)


def _record(command: str, path: Path, by_folder: dict[Path, dict[str, dict]]) -> None:
    if path.is_symlink() or not path.exists() or _hidden(path.name):
        return
    folder = path.parent
    entries = by_folder.setdefault(folder, read_manifest(folder))
    if _not_ours(path, entries) is None and path.name in entries:
        return
    doc: dict = {"command": command, "version": _version()}
    if path.is_dir():
        if _demo_problem(path) is None:
            doc.update(kind="demo", sha256=_demo_digest(path))
        else:
            for child in path.iterdir():
                _record(command, child, by_folder)
            doc["kind"] = "folder"
    elif path.is_file():
        doc.update(kind="file", size=path.stat().st_size, sha256=_sha256(path))
    else:
        return
    entries[path.name] = doc


def forget_outputs(paths: Iterable[str | os.PathLike]) -> None:
    """Drops removed ``paths`` from their folders' manifests."""
    by_folder: dict[Path, list[str]] = {}
    for p in map(Path, paths):
        by_folder.setdefault(p.parent, []).append(p.name)
    for folder, names in by_folder.items():
        entries = read_manifest(folder)
        if any(n in entries for n in names) and folder.is_dir():
            _write_manifest(folder, {k: v for k, v in entries.items() if k not in names})


# The checks before any work.


def _as_output(out: str | os.PathLike | Output | None) -> Output | None:
    if out is None or isinstance(out, (OutputFile, OutputFolder)):
        return out
    return OutputFile(Path(out))


def _same_file(a: Path, b: Path) -> bool:
    if a.exists() and b.exists():
        return os.path.samefile(a, b)
    return a.resolve() == b.resolve()


def _contains(folder: Path, path: Path) -> bool:
    folder, path = folder.resolve(), path.resolve()
    return path == folder or folder in path.parents


def _listing(names: list[str], limit: int = 8) -> str:
    more = f" and {len(names) - limit} more" if len(names) > limit else ""
    return "; ".join(names[:limit]) + more


def check_folder(command: str, out: OutputFolder) -> list[Path]:
    """The entries of an output folder that the command may replace; refuses anything else.

    A missing or empty folder (save for prvd's manifest and temporary names) is fine. A
    non-empty one needs ``overwrite``, and then every entry must be prvd's; the message lists
    those that are not. Entries prvd wrote that the command does not replace are left alone.

    Returns:
        The existing entries, all prvd's.

    Raises:
        OutputExistsError: The folder is a file, is not empty without ``overwrite``, or holds
            something prvd did not write.
    """
    p = Path(out.path)
    if p.exists() and not p.is_dir():
        raise OutputExistsError(f"{out.what} {p} is a file, not a folder; give a folder (missing or empty, "
                                "or one prvd wrote, with --overwrite)")
    if not p.exists():
        return []
    entries = sorted(e for e in p.iterdir() if not _hidden(e.name))
    if not entries:
        return []
    if not out.overwrite:
        raise OutputExistsError(f"{out.what} {p} is not empty; pass --overwrite to replace what prvd "
                                f"{command} wrote there, or choose another folder")
    manifest = read_manifest(p)
    foreign = [f"{e.name} ({reason})" for e in entries if (reason := _not_ours(e, manifest)) is not None]
    if foreign:
        raise OutputExistsError(
            f"{out.what} {p}: --overwrite replaces only what prvd wrote, and this folder holds what it "
            f"did not: {_listing(foreign)}; move those away or choose another folder")
    return entries


def _check_file(command: str, out: OutputFile) -> None:
    p = Path(out.path)
    if p.is_symlink():
        raise OutputExistsError(f"{out.what} {p} is a symbolic link; prvd writes only over files it "
                                "wrote itself: choose another name")
    if p.is_dir():
        raise OutputExistsError(f"{out.what} {p} is a folder; give a file name"
                                + (f" ending in {' or '.join(out.suffixes)}" if out.suffixes else ""))
    if out.suffixes and not p.name.lower().endswith(tuple(s.lower() for s in out.suffixes)):
        raise PrvdError(f"{out.what} {p}: a {out.kind} ends in {' or '.join(out.suffixes)}; give such a name")
    if p.exists():
        reason = _not_ours(p)
        if reason is not None:
            raise OutputExistsError(f"{out.what} {p} exists and {reason}; prvd writes only over files it "
                                    f"wrote itself: move it away or choose another {out.what}")


def check_parents(path: str | os.PathLike, what: str = "--out") -> None:
    """Refuses an output whose nearest existing parent is not a folder.

    Raises:
        OutputExistsError: A parent of ``path`` is a file; the message names it.
    """
    p = Path(path)
    for parent in p.parents:
        if parent.exists() or parent.is_symlink():
            if not parent.is_dir():
                raise OutputExistsError(f"{what} {p}: {parent} is a file, not a folder; "
                                        "choose another output")
            break


def check_outputs(
    command: str, inputs: Iterable[str | os.PathLike | None],
    outputs: Iterable[str | os.PathLike | Output | None],
) -> None:
    """Refuses outputs that would lose a file, before any work.

    An output may not be an input, sit under a file, or be a folder holding an input file
    (a folder of results may sit inside the demo set it was learned from, but not replace
    its ``rig.json``); a file output must not be a folder and must end in its format's
    suffix; an existing output must be prvd's (:func:`check_folder` for folders); no two
    outputs may be the same file.

    Raises:
        OutputExistsError: An output would replace an input, another output, or something
            prvd did not write.
        PrvdError: A file output's name says another format.
    """
    ins = [Path(p) for p in inputs if p is not None]
    outs = [o for o in map(_as_output, outputs) if o is not None]
    for out in outs:
        p = Path(out.path)
        check_parents(p, out.what)
        for src in ins:
            folder = isinstance(out, OutputFolder) or p.is_dir()  # a file in place of a folder
            if _same_file(p, src) or (folder and src.is_file() and _contains(p, src)):
                raise OutputExistsError(f"{out.what} {p} would overwrite the input {src}; "
                                        "choose another output")
    for out in outs:
        if isinstance(out, OutputFolder):
            check_folder(command, out)
        else:
            _check_file(command, out)
    paths = [Path(o.path) for o in outs]
    for i, a in enumerate(paths):
        for b in paths[i + 1:]:
            if _same_file(a, b):
                raise OutputExistsError(f"two outputs are the same file {a}; choose another output name")


@contextlib.contextmanager
def write_atomic(path: str | os.PathLike) -> Iterator[Path]:
    """Yields a hidden temporary path beside ``path`` (same suffix, so writers pick the format
    by it); renames it to ``path`` on success and removes it on any error or Ctrl-C, so
    ``path`` is never half-written. A folder it had to create and left empty is removed."""
    path = Path(path)
    created = _missing_folders([path.parent])
    path.parent.mkdir(parents=True, exist_ok=True)
    tmp = path.with_name(f".{path.name}.partial{path.suffix}")
    try:
        yield tmp
        os.replace(tmp, path)
    finally:
        if tmp.exists() or tmp.is_symlink():
            tmp.unlink()
        remove_empty_folders(created)


def missing_folders(folders: Iterable[str | os.PathLike]) -> list[Path]:
    """The topmost missing folder on the way to each of ``folders`` (what ``mkdir -p`` would
    create), for :func:`remove_empty_folders` to remove if the work leaves them empty."""
    return _missing_folders(map(Path, folders))


def _missing_folders(folders: Iterable[Path]) -> list[Path]:
    """The topmost missing folder on the way to each of ``folders`` (what mkdir -p would create)."""
    missing = []
    for folder in folders:
        folder = Path(os.path.abspath(folder))
        top = None
        for p in (folder, *folder.parents):
            if p.exists() or p.is_symlink():
                break
            top = p
        if top is not None and top not in missing:
            missing.append(top)
    return missing


def remove_empty_folders(created: Iterable[Path]) -> None:
    """Removes each of ``created`` (folders a command made) if it is left holding nothing but
    empty folders and prvd's manifests."""
    for top in created:
        if not top.is_dir() or top.is_symlink():
            continue
        for root, dirs, files in os.walk(top, topdown=False):
            root_path = Path(root)
            if any(not _hidden(f) for f in files) or any((root_path / d).exists() for d in dirs):
                continue
            for f in files:
                (root_path / f).unlink()
            root_path.rmdir()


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
            raise argparse.ArgumentTypeError(f"{text} is not {self._article()}; "
                                             f"valid: {self.range}") from None
        if value != value or value in (float("inf"), -float("inf")):
            raise argparse.ArgumentTypeError(f"{text} is not a finite number; valid: {self.range}")
        if value < self.low or value > self.high:
            side = (f"below {self._number(self.low)}" if value < self.low
                    else f"above {self._number(self.high)}")
            why = f" ({self.reason})" if self.reason else ""
            raise argparse.ArgumentTypeError(f"{text} is {side}{self._unit()}; valid: {self.range}{why}")
        return value

    def check(self, value: object, what: str) -> int | float:
        """``value`` given through the Python API, checked as the option would be.

        Args:
            value: The value.
            what: Its name, for the message (``fps``, ``rig.width``).

        Raises:
            PrvdError: ``value`` is not a number of this kind, is NaN or infinite, or lies
                outside the bounds; the message names ``what`` and the valid range.
        """
        kinds = (int, np.integer) if self.kind is int else (int, float, np.integer, np.floating)
        if isinstance(value, bool) or not isinstance(value, kinds):
            raise PrvdError(f"{what} = {value!r} is not {self._article()}; valid: {self.range}")
        try:
            return self(repr(self.kind(value)))
        except argparse.ArgumentTypeError as exc:
            raise PrvdError(f"{what} = {exc}") from None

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


# The bounds of the options that the command line and the Python API share (README, "Bounds
# of the options"): prvd.sim.generate checks its arguments against the same ones.
DEMOS = Bounded(int, 1, 1000, reason="a set for learning has a handful; 1000 demos take hours to render")
SEED = Bounded(int, 0, (2**32 - 1000) // 1000, reason="demo i uses seed*1000 + i, a 32-bit seed")
LAYOUT_SEED = Bounded(int, 0, 2**32 - 1, reason="a 32-bit seed")
FPS = Bounded(float, 1, 240, "Hz", "240 Hz is a fast machine-vision camera; every frame is rendered")
# 4096 px: a 4K sensor's width; the renderer's framebuffer (and a lens-distortion canvas up
# to 1.5x wider) stays within what Mesa's EGL allocates here (16384 px; 32768 fails).
PIXELS = Bounded(int, 16, 4096, "px", "from a tiny view to a 4K sensor")
FOVY = Bounded(float, 1, 170, "deg", "a pinhole camera's field of view")
BASELINE = Bounded(float, 0.01, 2, "m", "the cameras stand around one workcell")
VERGENCE = Bounded(float, 0, 89, "deg", "the optical axes must still cross in front of the rig")

def add_commands(subparsers: argparse._SubParsersAction, commands: Iterable[Command]) -> None:
    """Adds each command's parser, with ``-q``/``--quiet`` where it has one."""
    for command in commands:
        parser = subparsers.add_parser(command.name, help=command.help, description=command.description)
        command.arguments(parser)
        if command.quiet:
            parser.add_argument("-q", "--quiet", action="store_true", help="no progress bars or summary")
        parser.set_defaults(_command=command, _parser=parser)


def run_command(command: Command, args: argparse.Namespace) -> int:
    """Runs ``command`` on parsed ``args`` in the one shape; returns the exit code."""
    outputs: list[Output] = []
    created: list[Path] = []
    before: dict[Path, tuple | None] = {}
    try:
        outputs = [o for o in map(_as_output, command.outputs(args)) if o is not None]
        created = _missing_folders([Path(o.path) if isinstance(o, OutputFolder) else Path(o.path).parent
                                    for o in outputs])
        check_outputs(command.name, command.inputs(args), outputs)
        before = _stamps(outputs)
        return command.run(args, Console(quiet=bool(getattr(args, "quiet", False))))
    except PrvdError as exc:
        print(f"prvd {command.name}: error: {exc}", file=sys.stderr)
        return 2
    except KeyboardInterrupt:
        print(f"prvd {command.name}: interrupted; no partial output was kept", file=sys.stderr)
        return 130
    finally:
        _finish(command.name, outputs, created, before)


def _stamp(path: Path) -> tuple | None:
    try:
        st = path.lstat()
    except OSError:
        return None
    return st.st_ino, st.st_mtime_ns, st.st_size


def _stamps(outputs: list[Output]) -> dict[Path, tuple | None]:
    """The identity and modification time of each output (each entry of an output folder), to
    tell afterwards what the command wrote."""
    stamps: dict[Path, tuple | None] = {}
    for out in outputs:
        p = Path(out.path)
        stamps[p] = _stamp(p)
        if isinstance(out, OutputFolder) and p.is_dir():
            stamps.update((e, _stamp(e)) for e in p.iterdir() if not _hidden(e.name))
    return stamps


def _finish(command: str, outputs: list[Output], created: list[Path],
            before: dict[Path, tuple | None]) -> None:
    """Records what the command wrote (the outputs that are new or changed since ``before``, the
    stamps taken once the outputs passed their checks) and removes the folders it created and
    left empty."""
    written: list[Path] = []
    for out in outputs if before else ():
        p = Path(out.path)
        if isinstance(out, OutputFolder):
            if p.is_dir() and not p.is_symlink():
                written += [e for e in p.iterdir() if not _hidden(e.name) and _stamp(e) != before.get(e)]
        elif p.is_file() and not p.is_symlink() and _stamp(p) != before.get(p):
            written.append(p)
    try:
        record_outputs(command, written)
    except OSError as exc:
        print(f"prvd {command}: warning: could not record the outputs in {MANIFEST}: {exc}", file=sys.stderr)
    remove_empty_folders(created)
