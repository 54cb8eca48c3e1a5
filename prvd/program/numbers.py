"""Numbers in ``*.prvd`` text: plain decimals in; out, a fixed resolution for each unit.

The writer gives every number of a command a fixed count of decimals set by its unit
(:data:`DECIMALS`), trailing zeros trimmed: positions and apertures to 0.01 mm, angles to
0.001°, speeds to 0.1 mm/s, times to 1 ms (``0.01384``, ``-159.667``, ``0.077``, ``0.5``).
Rounding is the correct decimal rounding of the binary value (``format(v, ".5f")``);
negative zero and values that round to it are written ``0``.

That makes the text a fixed point of write → parse → write although the parser converts
degrees to radians and the writer converts back: ``math.degrees(math.radians(d))`` differs
from a 3-decimal ``d`` by an ulp or two (a relative 1e-16), far below the 5e-4 that would
change its third decimal. :func:`round_value` gives a number as the text holds it, so a
program rounded with it equals the program parsed from its text.

:func:`format_number` (12 significant digits) is for error messages and reports, where a
value is shown as given.
"""

from __future__ import annotations

import re

# sign, digits with an optional fraction (or a bare fraction), optional exponent; ASCII only,
# since float() would also take "nan", "1_000" and non-ASCII digits.
NUMBER = re.compile(r"[+-]?(?:[0-9]+(?:\.[0-9]*)?|\.[0-9]+)(?:[eE][+-]?[0-9]+)?", re.ASCII)
NON_FINITE = re.compile(r"[+-]?(?:nan|inf|infinity)", re.IGNORECASE)

# Decimals the writer keeps, by the unit of the number (the ``arg_units`` of the commands).
DECIMALS: dict[str, int] = {
    # 0.01 mm: three times finer than a UR5e's repeatability (±0.03 mm, UR5e datasheet) and
    # as fine as the best small arms' (ABB IRB 120: 0.01 mm, ABB datasheet); apertures too.
    "m": 5,
    # 0.001°: at a 0.3 m reach it moves the tool 5 µm, below the position resolution.
    "deg": 3,
    # 0.1 mm/s: a thousandth of a slow 0.1 m/s motion; RAPID's speeddata takes mm/s.
    "m/s": 4,
    # 1 ms: finer than a controller's cycle (UR e-Series: 500 Hz, 2 ms; ABB's EGM: 4 ms).
    "s": 3,
}
# The resolution of each unit, the step between two numbers the text can hold.
RESOLUTION: dict[str, float] = {unit: 10.0**-d for unit, d in DECIMALS.items()}

SIGNIFICANT_DIGITS = 12


def format_value(value: float, unit: str) -> str:
    """The canonical text of a number in ``unit``: rounded to :data:`DECIMALS` [unit].

    Args:
        value: A finite number in ``unit``.
        unit: One of the keys of :data:`DECIMALS` ("m", "deg", "m/s", "s").

    Returns:
        ``"0.45"``, ``"90"``, ``"-0.00002"``; trailing zeros trimmed, never ``"-0"``.

    Raises:
        KeyError: An unknown unit.
    """
    text = f"{float(value):.{DECIMALS[unit]}f}"
    if "." in text:
        text = text.rstrip("0").rstrip(".")
    return "0" if text == "-0" else text


def round_value(value: float, unit: str) -> float:
    """``value`` as the text holds it: rounded to the resolution of ``unit``."""
    return float(format_value(value, unit))


def format_number(value: float) -> str:
    """A number for messages: the shortest form with 12 significant digits.

    Args:
        value: A finite number.

    Returns:
        ``"0.45"``, ``"90"``, ``"-1.5e-05"``; negative zero is written ``"0"``.
    """
    text = format(float(value), f".{SIGNIFICANT_DIGITS}g")
    return "0" if text == "-0" else text


def is_number(token: str) -> bool:
    """Whether ``token`` is a number of the grammar (``NUMBER``); finiteness is not checked."""
    return NUMBER.fullmatch(token) is not None


def describe_bad_number(token: str) -> str:
    """A hint on why ``token`` is not a number of the grammar, for error messages."""
    if NON_FINITE.fullmatch(token):
        return "NaN and infinity are not allowed"
    if "," in token:
        return "separate numbers with spaces, not commas"
    match = NUMBER.match(token)
    if match and re.fullmatch(r"[A-Za-z/°%]+", token[match.end():]):
        return "write the bare number: the units are fixed (m, deg, m/s, s)"
    return "numbers are plain decimals such as 0.45, -90 or 1.5e-3, without _ or other marks"
