"""The contract files and their published schemas: reading, validating and writing them.

Each contract file has a JSON Schema (draft 2020-12) in ``prvd/schemas/``, shipped with the
package: ``rig.schema.json`` (``rig.json``), ``meta.schema.json`` (a demo dir's ``meta.json``),
``markers.schema.json`` (``markers.json``), ``report.schema.json`` (``report.json``) and
``learn.schema.json`` (``learn.json``). The interface is three calls:

- :func:`load_json` reads a file as strict UTF-8 JSON (no NaN, no Infinity, no number that
  overflows a double, no key twice in one object), validates it with the ``jsonschema``
  library and returns the document;
- :func:`validate` checks a document already in memory;
- :func:`dumps` and :func:`write_json` turn a document into text with ``allow_nan=False``,
  after a check that names the first non-finite field (and, given a schema, validation); the
  writers of ``rig.json``, ``markers.json``, ``meta.json``, ``segments.json``, ``learn.json``
  and ``report.json`` go through them.

Every failure is a :class:`prvd.errors.PrvdError` whose message names the file, the field and
what would be valid, as ``rig.json: cameras[0]: 1 is not an object; expected an object {...}``:
the schema's ``description`` of the failing field says what is valid. The first validation in
a process costs ~60 ms of CPU (importing ``jsonschema``); after it, reading and validating the
three JSON files of a generated demo dir takes ~2 ms.

The array files (``truth.npz``, ``tracks.npz``) have no JSON Schema; :func:`read_npz` reads
one with every failure of a corrupt or truncated file (or one whose zip declares more than
:data:`MAX_NPZ_BYTES` inflated) as a :class:`PrvdError`,
:func:`check_arrays` checks the arrays' shapes, with named sizes (F frames, M markers) that
must agree across arrays, and their kinds, and :func:`check_times` and :func:`bad_position`
check frame times and world positions (within :data:`MAX_COORDINATE`).
"""

from __future__ import annotations

import functools
import json
import math
import zipfile
import zlib
from collections.abc import Iterable
from importlib import resources
from pathlib import Path
from typing import Any

import numpy as np

from .errors import ContractError, PrvdError

SCHEMAS = ("rig", "meta", "markers", "report", "learn")
# [m] Largest world coordinate in an array file (truth.npz, tracks.npz) and in rig.json's t: a
# thousand times a workcell's size, and far enough from a double's overflow (1e308) that squared
# distances of positions stay exact.
MAX_COORDINATE = 1e3
_SHORT = 60  # characters of a value quoted in a message; longer values are cut
# [bytes] Most an array file (truth.npz, tracks.npz, path.npz) may inflate to: tracks of an hour
# at 240 Hz with 20 markers are 1.9 GB (float64 position, status, covariance); a small zip of
# zeros declaring far more would exhaust the memory before numpy could refuse it.
MAX_NPZ_BYTES = 2 * 2**30


def schema_path(name: str) -> Path:
    """The file of the schema ``name`` (one of :data:`SCHEMAS`) inside the installed package."""
    if name not in SCHEMAS:
        raise ContractError(f"unknown schema {name!r}; valid: {', '.join(SCHEMAS)}")
    return Path(str(resources.files("prvd") / "schemas" / f"{name}.schema.json"))


@functools.cache
def schema(name: str) -> dict:
    """The schema ``name`` (one of :data:`SCHEMAS`) as a JSON document."""
    return json.loads(schema_path(name).read_text(encoding="utf-8"))


@functools.cache
def _validator(name: str, part: str | None = None):
    import jsonschema  # imported on first use: it takes ~50 ms, and most commands read no JSON

    whole = schema(name)
    if part is None:
        return jsonschema.Draft202012Validator(whole)
    return jsonschema.Draft202012Validator({"$defs": whole["$defs"], "$ref": f"#/$defs/{part}"})


def field_name(path: Iterable[str | int]) -> str:
    """``deque(['cameras', 0, 'K'])`` -> ``'cameras[0].K'``; the empty path -> ``'top level'``."""
    out = ""
    for part in path:
        out += f"[{part}]" if isinstance(part, int) else (f".{part}" if out else str(part))
    return out or "top level"


def _short(value: Any) -> str:
    try:
        text = json.dumps(value, allow_nan=False)
    except (TypeError, ValueError):
        text = repr(value)
    return text if len(text) <= _SHORT else text[: _SHORT - 4] + " ..."


_ARTICLES = {"object": "an object", "array": "a list", "string": "a string", "number": "a number",
             "integer": "an integer", "boolean": "true or false", "null": "null"}


def _message(error, at: str = "") -> str:
    """``<field>: <what is wrong>; expected <what is valid>`` of one jsonschema error."""
    kind, instance, value = error.validator, error.instance, error.validator_value
    if kind == "type":
        kinds = [value] if isinstance(value, str) else list(value)
        what = f"{_short(instance)} is not {' or '.join(_ARTICLES.get(k, k) for k in kinds)}"
    elif kind == "required":
        missing = [k for k in value if isinstance(instance, dict) and k not in instance]
        what = f"lacks {', '.join(repr(k) for k in missing)}"
    elif kind == "const":
        what = f"{_short(instance)} is not {_short(value)}"
    elif kind == "enum":
        what = f"{_short(instance)} is not one of {', '.join(_short(v) for v in value)}"
    elif kind in ("minItems", "maxItems"):
        bound = "at least" if kind == "minItems" else "at most"
        what = f"has {len(instance)} entries, {bound} {value} needed"
    elif kind == "minimum":
        what = f"{_short(instance)} is below {value}"
    elif kind == "exclusiveMinimum":
        what = f"{_short(instance)} is not above {value}"
    elif kind == "maximum":
        what = f"{_short(instance)} is above {value}"
    elif kind == "exclusiveMaximum":
        what = f"{_short(instance)} is not below {value}"
    elif kind == "uniqueItems":
        what = f"{_short(instance)} repeats an entry"
    elif kind == "minLength":
        what = f"{_short(instance)} is too short"
    else:
        what = error.message if len(error.message) <= 2 * _SHORT else error.message[: 2 * _SHORT] + " ..."
    expected = error.schema.get("description") if isinstance(error.schema, dict) else None
    field = field_name(error.absolute_path)
    if at:
        inner = field_name(error.absolute_path) if error.absolute_path else ""
        field = at + ("" if not inner or inner.startswith("[") else ".") + inner
    return f"{field}: {what}" + (f"; expected {expected}" if expected else "")


def validate(doc: Any, name: str, where: str, error: type[PrvdError] = ContractError,
             part: str | None = None, at: str = "") -> None:
    """Checks ``doc`` against the schema ``name``.

    Args:
        doc: A JSON document (dicts, lists, strings, numbers, booleans, None).
        name: The schema, one of :data:`SCHEMAS`.
        where: The file the document is (or will be), for the message, with the field of
            ``doc`` in it when ``doc`` is a part of a file (``rig.json: cameras[1]``).
        error: The :class:`PrvdError` subclass to raise.
        part: A definition of the schema's ``$defs`` to check ``doc`` against instead of the
            whole schema (``"camera"`` of ``rig``).
        at: The field of the file that ``doc`` is, when it is a part (``"cameras[1]"``).

    Raises:
        error: ``doc`` breaks the schema; the message names the first field at fault.
    """
    from jsonschema.exceptions import best_match

    found = best_match(_validator(name, part).iter_errors(doc))
    if found is not None:
        raise error(f"{where}: {_message(found, at)}")


def _finite_float(text: str) -> float:
    value = float(text)
    if not math.isfinite(value):
        raise ValueError(f"the number {text[:_SHORT]} overflows a double (at most about 1.8e308)")
    return value


def _unique_keys(pairs: list[tuple[str, Any]]) -> dict:
    """An object's pairs as a dict; a key given twice is refused (json keeps the last one
    silently, other readers the first, so the file means two things)."""
    doc = {}
    for key, value in pairs:
        if key in doc:
            raise ValueError(f"the key {_short(key)} appears twice in one object; a JSON object names "
                             "each field once")
        doc[key] = value
    return doc


def _no_constant(text: str) -> Any:
    raise ValueError(f"{text} is not JSON (JSON has no NaN or Infinity); write a finite number")


def read_json(path: str | Path, error: type[PrvdError] = ContractError) -> Any:
    """Reads a strict JSON file: UTF-8, finite numbers only.

    Raises:
        error: The file is missing or unreadable, not UTF-8, or not JSON.
    """
    path = Path(path)
    try:
        data = path.read_bytes()
    except OSError as exc:
        raise error(f"{path}: cannot be read ({exc.strerror or exc})") from exc
    try:
        text = data.decode("utf-8")
    except UnicodeDecodeError as exc:
        raise error(f"{path}: byte {exc.start} (0x{data[exc.start]:02x}) is not UTF-8; "
                    "a JSON file is UTF-8 text") from exc
    try:
        return json.loads(text, parse_float=_finite_float, parse_constant=_no_constant,
                          object_pairs_hook=_unique_keys)
    except json.JSONDecodeError as exc:
        raise error(f"{path}: not valid JSON ({exc})") from exc
    except (ValueError, RecursionError) as exc:  # our parse hooks, int digit limits, deep nesting
        raise error(f"{path}: not valid JSON ({str(exc)[:2 * _SHORT]})") from exc


def load_json(path: str | Path, name: str, error: type[PrvdError] = ContractError) -> Any:
    """Reads a contract file and validates it against the schema ``name``.

    Args:
        path: The file.
        name: The schema, one of :data:`SCHEMAS`.
        error: The :class:`PrvdError` subclass to raise.

    Returns:
        The document, exactly as parsed.

    Raises:
        error: The file is unreadable, not UTF-8, not JSON, or breaks the schema.
    """
    doc = read_json(path, error)
    validate(doc, name, str(path), error)
    return doc


def _non_finite(doc: Any, path: tuple = ()) -> tuple[tuple, Any] | None:
    """(path, value) of the first NaN or infinite number in ``doc``, or None."""
    if isinstance(doc, float):
        return None if math.isfinite(doc) else (path, doc)
    if isinstance(doc, dict):
        items = doc.items()
    elif isinstance(doc, (list, tuple)):
        items = enumerate(doc)
    else:
        return None
    for key, value in items:
        found = _non_finite(value, path + (key,))
        if found is not None:
            return found
    return None


def dumps(doc: Any, where: str, name: str | None = None) -> str:
    """The text of a JSON file: ``doc`` indented, with a newline at the end.

    Args:
        doc: The document.
        where: The file it is for, for the message.
        name: A schema of :data:`SCHEMAS` to validate ``doc`` against first, or None.

    Raises:
        ContractError: ``doc`` holds NaN or Infinity (the message names the field), holds a value
            JSON has no form for, or breaks the schema.
    """
    found = _non_finite(doc)
    if found is not None:
        field, value = found
        raise ContractError(f"{where}: {field_name(field)}: {value} cannot be written (JSON has no NaN or "
                            "Infinity); expected a finite number")
    if name is not None:
        validate(doc, name, where)
    try:
        return json.dumps(doc, indent=2, allow_nan=False) + "\n"
    except (TypeError, ValueError) as exc:
        raise ContractError(f"{where}: cannot be written as JSON ({exc})") from exc


def write_json(path: str | Path, doc: Any, name: str | None = None) -> None:
    """Writes ``doc`` to ``path`` as JSON, after the checks of :func:`dumps`; nothing is written
    if they fail."""
    path = Path(path)
    Path(path).write_text(dumps(doc, str(path), name), encoding="utf-8")


# numpy dtype kinds an array of each contract kind may have.
_KINDS = {"number": "fiub", "integer": "iub", "bool": "b", "string": "U"}


def read_npz(path: str | Path, error: type[PrvdError]) -> dict[str, np.ndarray]:
    """Every array of an npz file, read whole (no pickled objects).

    Raises:
        error: The file is missing, not an npz (zip) file, truncated or corrupt, holds
            pickled objects, or would inflate to more than :data:`MAX_NPZ_BYTES`.
    """
    path = Path(path)
    try:  # the sizes the archive declares, before anything is inflated
        with zipfile.ZipFile(path) as archive:
            inflated = sum(info.file_size for info in archive.infolist())
    except (OSError, zipfile.BadZipFile, ValueError):
        inflated = 0  # not a zip: np.load below says what it is
    if inflated > MAX_NPZ_BYTES:
        raise error(f"{path}: its arrays inflate to {inflated / 2**30:.1f} GiB, more than the "
                    f"{MAX_NPZ_BYTES / 2**30:g} GiB an array file of prvd may hold; a damaged or foreign "
                    "file?")
    try:
        with np.load(path, allow_pickle=False) as npz:
            return {k: npz[k] for k in npz.files}
    except FileNotFoundError as exc:
        raise error(f"{path}: no such file") from exc
    except AttributeError as exc:  # np.load of a plain .npy gives an array, which has no .files
        raise error(f"{path}: a single array (.npy), not an npz archive of named arrays") from exc
    except (OSError, ValueError, EOFError, zipfile.BadZipFile, zlib.error, KeyError) as exc:
        # numpy takes any bytes that are neither zip nor .npy for a pickle, which it refuses.
        why = "neither zip nor npy" if "pickle" in str(exc) else str(exc)[:2 * _SHORT]
        raise error(f"{path}: not a readable npz file, corrupt or truncated ({why}); "
                    "expected an npz archive written by numpy.savez") from exc


def check_arrays(arrays: dict[str, np.ndarray], spec: dict[str, tuple[tuple, str]], where: str,
                 error: type[PrvdError], sizes: dict[str, int] | None = None) -> dict[str, int]:
    """Checks that ``arrays`` holds every array of ``spec`` with its shape and kind.

    Args:
        arrays: The arrays by name.
        spec: Per name, (shape, kind): the shape's entries are ints or size names ("F") that
            must take one value across all arrays; kind is "number", "integer", "bool" or
            "string".
        where: The file, for the message.
        error: The :class:`PrvdError` subclass to raise.
        sizes: Sizes known beforehand (F from ``meta.json``, say).

    Returns:
        The value of every size name.

    Raises:
        error: An array is missing, or has the wrong number of axes, a size that disagrees,
            or the wrong kind; the message names the array.
    """
    missing = [k for k in spec if k not in arrays]
    if missing:
        raise error(f"{where}: lacks the arrays {', '.join(missing)}; expected {', '.join(spec)}")
    sizes = dict(sizes or {})
    for key, (shape, kind) in spec.items():
        a = arrays[key]
        expected = "(" + ", ".join(str(d) for d in shape) + ("," if len(shape) == 1 else "") + ")"
        if a.ndim != len(shape):
            raise error(f"{where}: {key}: has shape {a.shape}, expected {expected}")
        for axis, (name, n) in enumerate(zip(shape, a.shape)):
            want = name if isinstance(name, int) else sizes.setdefault(name, n)
            if n != want:
                told = f"{name} = {want}" if isinstance(name, str) else str(want)
                raise error(f"{where}: {key}: has shape {a.shape}, expected {expected}: axis {axis} "
                            f"holds {n}, expected {told}")
        if a.dtype.kind not in _KINDS[kind]:
            raise error(f"{where}: {key}: holds {a.dtype} values, expected {kind}s")
    return sizes


def check_times(time: np.ndarray, where: str, error: type[PrvdError]) -> None:
    """Checks that frame times [s] are finite and strictly increasing.

    Raises:
        error: A time is NaN or infinite, or not later than the one before; the message names it.
    """
    bad = ~np.isfinite(time)
    if np.any(bad):
        k = int(np.argmax(bad))
        raise error(f"{where}: time[{k}]: {time[k]} is not a finite time; expected finite times in [s]")
    steps = np.diff(time)
    if np.any(steps <= 0):
        k = int(np.argmax(steps <= 0)) + 1
        raise error(f"{where}: time[{k}]: {time[k]:g} s follows {time[k - 1]:g} s; expected strictly "
                    "increasing frame times")


def bad_position(position: np.ndarray, estimated: np.ndarray | None = None) -> tuple[int, ...] | None:
    """The index of the first world position (..., 3) [m] that is not finite (where
    ``estimated``, if given) or lies beyond :data:`MAX_COORDINATE`; None if there is none."""
    with np.errstate(invalid="ignore"):
        wrong = np.abs(position) > MAX_COORDINATE
        finite = np.isfinite(position)
    wrong |= ~finite if estimated is None else (estimated[..., None] & ~finite)
    if not np.any(wrong):
        return None
    return tuple(int(i) for i in np.argwhere(wrong)[0][:-1])
