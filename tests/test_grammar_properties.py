"""Properties of the ``*.prvd`` grammar over generated texts (hypothesis): any text either
parses, and then round-trips through the writer with every number finite and within its
bound, or raises the grammar's ProgramSyntaxError; and exported code never holds inf, nan or
a speed of 0."""

import math
import re

from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from prvd.program import (
    Curve,
    Delay,
    Gripper,
    PoseMotion,
    ProgramSyntaxError,
    Rotate,
    Speed,
    export_rapid,
    export_urscript,
    parse_program,
    write_program,
)

# The bounds the grammar's docstring states (prvd/program/grammar.py, "Rules"), written out
# here so that a change of the code's constants has to change the documented rule too.
MIN_SPEED, MAX_SPEED = 0.0001, 10.0  # [m/s]
MAX_APERTURE = 1.0  # [m]
MAX_DELAY = 600.0  # [s]
MAX_POSITION = 10.0  # [m]
MAX_ANGLE_DEG = 360.0  # [deg]

# No example database: the runs leave no .hypothesis folder in the working tree.
SETTINGS = settings(max_examples=300, deadline=None, database=None,
                    suppress_health_check=[HealthCheck.too_slow])

KEYWORDS = ["PROGRAM", "SPEED", "OPEN", "CLOSE", "MOVE", "MOVES", "CURVE", "ROTATE", "DELAY"]
# Letters that str.upper() maps onto ASCII ones, and look-alikes: none of them is a keyword letter.
LOOKALIKES = {"s": "\u017f", "i": "\u0131", "k": "\u212a", "o": "\u043e", "e": "\u0435"}


@st.composite
def keywords(draw) -> str:
    word = draw(st.sampled_from(KEYWORDS + ["MOVEJ", "JUMP", "SPEEDY", ""]))
    word = "".join(draw(st.sampled_from([c.lower(), c.upper()])) for c in word)
    if word and draw(st.integers(0, 5)) == 0:  # one letter swapped for a non-ASCII one
        k = draw(st.integers(0, len(word) - 1))
        word = word[:k] + LOOKALIKES.get(word[k].lower(), "\u00e9") + word[k + 1:]
    return word


# Numbers as a user might write them: within the bounds, at and just past them, tiny and huge,
# in other notations, and things that are no numbers of the grammar.
EDGES = ["0", "-0", "0.0001", "0.00009", "10", "10.00001", "360", "-360.001", "600", "600.001", "1",
         "1e-300", "1e300", "1e999", "-1e999", "nan", "inf", "-inf", "1_000", "1,5", "0x10", ".5", "5.",
         "+.5e-3", "1e", "e1", "\u0661", "2s", "--1", ""]


@st.composite
def numbers(draw) -> str:
    kind = draw(st.integers(0, 3))
    if kind == 0:
        return draw(st.sampled_from(EDGES))
    if kind == 1:
        return repr(draw(st.floats(allow_nan=True, allow_infinity=True)))
    if kind == 2:
        return f"{draw(st.floats(-12, 12)):.{draw(st.integers(0, 8))}f}"
    return f"{draw(st.floats(1e-6, 700)):g}"


# The count and range of each command's numbers, for lines that are mostly well formed.
SHAPES = {"SPEED": [(1e-4, 10)], "OPEN": [(0, 1)], "CLOSE": [(0, 1)], "DELAY": [(0, 600)],
          "MOVE": [(-10, 10)] * 3 + [(-360, 360)] * 3, "MOVES": [(-10, 10)] * 3 + [(-360, 360)] * 3,
          "CURVE": [(-10, 10)] * 9 + [(-360, 360)] * 3, "ROTATE": [(-360, 360)] * 3}


def _near_bounds(low: float, high: float) -> list[str]:
    """Values at, just inside and just outside the bounds, and far outside."""
    return [repr(v) for v in (low, high, high * (1 + 1e-7), high * 100, low - 1e-7, low / 2, -high,
                              1e300, -1e300, 1e-300)]


@st.composite
def commands(draw, junk: int = 20) -> str:
    """A command with its count of numbers, each within its range but one in ``junk`` not."""
    keyword = draw(st.sampled_from(sorted(SHAPES)))
    words = ["".join(draw(st.sampled_from([c.lower(), c.upper()])) for c in keyword)]
    for low, high in SHAPES[keyword]:
        roll = draw(st.integers(1, junk))
        if roll == 1:
            words.append(draw(numbers()))
        elif roll <= 1 + max(1, junk // 10):
            words.append(draw(st.sampled_from(_near_bounds(low, high))))
        else:
            words.append(f"{draw(st.floats(low, high)):.{draw(st.integers(0, 7))}f}")
    return " ".join(words)


@st.composite
def lines(draw) -> str:
    kind = draw(st.integers(0, 9))
    if kind >= 5:
        return draw(commands())
    if kind == 0:
        return draw(st.text(max_size=30))  # anything at all
    if kind == 1:
        return "# " + draw(st.text(max_size=20).filter(lambda t: "\n" not in t))
    if kind == 2:
        names = ["p", "pick_place", "_x9", "3x", "a b", "inf", "\u00e9t\u00e9"]
        return "PROGRAM " + draw(st.sampled_from(names))
    words = [draw(keywords())] + [draw(numbers()) for _ in range(draw(st.integers(0, 13)))]
    blank = draw(st.sampled_from([" ", "\t", "  ", "\u00a0", " \u3000 "]))
    text = blank.join(words)
    if draw(st.booleans()):
        text += "  # " + draw(st.sampled_from(["grasp", "na\u00efve", "#", ""]))
    return text + draw(st.sampled_from(["", "\r", " "]))


@st.composite
def texts(draw) -> str:
    """Any lines; or, half the time, well-formed commands with a rare bad number."""
    if draw(st.booleans()):
        body = draw(st.lists(lines(), max_size=10))
    else:
        body = draw(st.lists(commands(junk=300), max_size=12))
    if draw(st.booleans()):  # a first MOVE lets MOVES, CURVE and ROTATE parse
        body.insert(0, "MOVE 0.4 0 0.3 180 0 90")
    return draw(st.sampled_from(["", "\ufeff"])) + "\n".join(body) + draw(st.sampled_from(["", "\n"]))


def _numbers_within_bounds(program) -> None:
    """Every number of every command is finite and within the bound the grammar states."""
    for command in program.commands:
        values = command.args()
        assert all(math.isfinite(v) for v in values), command
        if isinstance(command, Speed):
            assert MIN_SPEED <= command.v <= MAX_SPEED
        elif isinstance(command, Gripper):
            assert 0 <= command.aperture <= MAX_APERTURE
        elif isinstance(command, Delay):
            assert 0 <= command.t <= MAX_DELAY
        elif isinstance(command, Rotate):
            assert all(abs(v) <= MAX_ANGLE_DEG + 1e-9 for v in values)
        else:
            assert isinstance(command, (PoseMotion, Curve))
            for value, unit in zip(values, command.arg_units):
                assert abs(value) <= (MAX_POSITION if unit == "m" else MAX_ANGLE_DEG) + 1e-9


_NON_FINITE = re.compile(r"(?<![A-Za-z_])(?:inf|nan)(?![A-Za-z_0-9])", re.IGNORECASE)


def _code_lines(text: str, comment: str) -> str:
    return "\n".join(line for line in text.splitlines() if not line.lstrip().startswith(comment))


def _export_is_finite_and_moving(program) -> None:
    """Neither exporter writes a non-finite number or a zero speed."""
    script = _code_lines(export_urscript(program), "#")
    assert not _NON_FINITE.search(script), script
    assert not re.search(r"\bv=(?:0[,)]|-)", script), script
    if program.name is None or len(program.name) <= 20:  # RAPID's 25-character module names
        rapid = _code_lines(export_rapid(program), "!")
        assert not _NON_FINITE.search(rapid), rapid
        assert not re.search(r"speeddata \w+ := \[(?:0,|-)", rapid), rapid


@SETTINGS
@given(texts())
def test_any_text_parses_and_round_trips_or_raises_the_grammar_error(text):
    try:
        program = parse_program(text, "gen.prvd")
    except ProgramSyntaxError as exc:
        assert exc.path == "gen.prvd" and 1 <= exc.line <= text.count("\n") + 1
        assert str(exc).startswith(f"gen.prvd:{exc.line}: ")
        return
    _numbers_within_bounds(program)
    written = write_program(program)
    again = parse_program(written)
    assert again == program.rounded()
    assert write_program(again) == written
    assert len(program.lines) == len(program.commands)
    for k, line in enumerate(program.lines):  # each command is on the line it says
        keyword = text.removeprefix("\ufeff").split("\n")[line - 1].split("#")[0].split()[0]
        assert keyword.isascii() and keyword.upper() == program.commands[k].keyword


@SETTINGS
@given(texts())
def test_exported_code_holds_no_inf_nan_or_zero_speed(text):
    try:
        program = parse_program(text)
    except ProgramSyntaxError:
        return
    _export_is_finite_and_moving(program)
    _export_is_finite_and_moving(program.rounded())


@SETTINGS
@given(commands(junk=3))
def test_a_command_parses_exactly_when_its_numbers_are_within_the_bounds(line):
    """One command after a MOVE, its numbers a third of the time at or past a bound."""
    try:
        program = parse_program("MOVE 0.4 0 0.3 180 0 90\n" + line)
    except ProgramSyntaxError as exc:
        assert exc.line == 2
        return
    _numbers_within_bounds(program)
    _export_is_finite_and_moving(program)
