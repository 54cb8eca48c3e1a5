"""Command generation: a program from the learned path and its sub-tasks.

Segment by segment, in time order:

- the program starts with ``MOVE`` to the path's first pose and ``OPEN`` to its aperture;
- a moving segment labelled as free motion (``free_labels``, default reach and retreat: in
  the open, only where it ends matters) is one ``MOVE``;
- any other moving segment becomes ``MOVES`` where the path is straight within
  ``tolerance``, ``CURVE`` (a cubic Bézier fitted to it) where it curves, split where one
  Bézier does not fit, and ``ROTATE`` where only the orientation changes;
- a command's orientation runs from the previous pose's to its own (slerp, by the fraction of
  the way along it), so a segment is first cut where its orientation strays from that by more
  than ``turn_tolerance``: a wrist that tilts a cup by 120° and back within one stretch of the
  path keeps the tilt, at the cut, instead of losing it between two equal end orientations;
- a stationary segment turns in place with ``ROTATE`` (cut the same way), and a *hold*, the
  hand keeping the object still between grasp and release, waits with ``DELAY`` for as long
  as it lasted when that is at least ``MIN_HOLD`` (the balls running out of a tilted cup);
- ``SPEED`` precedes a motion whose demonstrated mean speed differs from the last one;
- every gripper event of the task becomes ``CLOSE`` or ``OPEN`` with the aperture after it:
  inside the stationary segment it happens in, or before or after the motion it overlaps,
  whichever end of the motion is nearer the event's middle.

Between the grasp and the release the hand carries the object, so a gripper event in a
*moving* segment there is the tracked fingers wavering (a marker hidden behind a tilted cup,
say), not a command: opening the gripper mid-carry would drop the object. Such events are
left out and counted in the report (``carried_events``); events while the hand is at rest
between grasp and release (a regrasp) stay.

The task's last gripper step is the release: the segmentation calls everything after it
retreat or rest. Gripper events after the release segment (or, without one, after the last
segment that is not rest) are the hand relaxing as the demonstration ends: the glove's
fingers fall back to their rest closure during the retreat, which used to end every program
with a spurious ``CLOSE``. They are left out, and counted in the report.

Each command carries the label of its sub-task as its comment (``MOVES ...  # approach``),
so the program reads against ``speed.png``: a motion, ``SPEED`` or ``ROTATE`` that of its
segment, a gripper command that of the segment its event's middle falls in, the opening
``MOVE`` and ``OPEN`` that of the first segment.

The program is the one its text holds: every command is rounded to the text's resolution
(:meth:`Command.rounded <prvd.program.commands.Command.rounded>`) as it is made, so
``parse_program(write_program(program)) == program``. The report measures that program: the
largest and RMS distance of every path sample covered by a ``MOVES``, ``CURVE`` or
``ROTATE`` from that command's path, drawn from the rounded numbers. ``MOVE`` segments are
joint-interpolated, their path is the robot's: they are reported apart, by their count and
their share of the path's duration; so is the creep of the TCP while the tool holds still
for the gripper.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass, replace

import numpy as np
from scipy.spatial.transform import Rotation

from ..geometry import slerp
from ..learn.pipeline import LearnedPath
from ..learn.primitives import MIN_ROTATION, approximate, primitive_path
from ..learn.segment import GripperEvent, Segment, Segmentation
from .commands import Close, Command, Curve, Delay, Move, MoveS, Open, Rotate, Speed
from .errors import ProgramValueError
from .numbers import format_number
from .pose import Pose
from .program import Program

DEFAULT_TOLERANCE = 0.003  # [m]
# The tolerance's range [m]: no finer than the text's position resolution (0.01 mm,
# numbers.DECIMALS), which no written program can beat; no coarser than 0.1 m, at which a
# single MOVES would cut across a tabletop task's whole path.
MIN_TOLERANCE = 1e-5
MAX_TOLERANCE = 0.1
# Largest angle between the path's orientation and a command's (slerped) one: five times the
# ~1° a learned orientation wavers by from demonstration to demonstration.
DEFAULT_TURN_TOLERANCE = np.radians(5.0)  # [rad]
FREE_LABELS = ("reach", "retreat")
# Shortest hold [s] written as a DELAY: shorter stops are the hand's low-speed nodes, which
# the robot's own stop at the end of each motion covers.
MIN_HOLD = 0.25
HOLD_LABEL = "hold"


@dataclass(frozen=True)
class ProgramReport:
    """How the program reproduces the smoothed path.

    Attributes:
        tolerance: The tolerance it was generated with [m].
        commands: Number of commands.
        max_deviation: Largest distance [m] of a covered path sample from its command's path.
        rms_deviation: RMS of those distances [m].
        free_motions: Number of MOVE commands after the first.
        free_fraction: Share of the path's duration in MOVE segments.
        hold_deviation: Largest distance [m] the smoothed TCP creeps from the held position
            while the gripper acts (the point between the fingertips moves with them).
        relaxing_events: Gripper events after the task's last step, left out of the program.
        carried_events: Gripper events during a motion between grasp and release, left out.
        max_turn_deviation: Largest angle [rad] between the path's orientation and that of
            the command covering it (slerped along it), outside MOVEs.
        total_turn: Sum [rad] of the turns of the program's ROTATE, MOVES and CURVE commands,
            each from the orientation the previous command left.
    """

    tolerance: float
    commands: int
    max_deviation: float
    rms_deviation: float
    free_motions: int
    free_fraction: float
    hold_deviation: float = 0.0
    relaxing_events: int = 0
    carried_events: int = 0
    max_turn_deviation: float = 0.0
    total_turn: float = 0.0

    def to_json(self) -> dict:
        return {"tolerance_m": self.tolerance, "commands": self.commands,
                "max_deviation_mm": 1e3 * self.max_deviation, "rms_deviation_mm": 1e3 * self.rms_deviation,
                "free_motions": self.free_motions, "free_fraction": self.free_fraction,
                "hold_deviation_mm": 1e3 * self.hold_deviation,
                "relaxing_events": self.relaxing_events,
                "carried_events": self.carried_events,
                "max_turn_deviation_deg": float(np.degrees(self.max_turn_deviation)),
                "total_turn_deg": float(np.degrees(self.total_turn))}


def _turn(q0: np.ndarray, q1: np.ndarray) -> float:
    """Angle [rad] between two orientations."""
    return float(2.0 * np.arccos(np.clip(abs(float(np.dot(q0, q1))), 0.0, 1.0)))


def _along(position: np.ndarray, i0: int, i1: int) -> np.ndarray:
    """Fraction (n,) of the way along path samples ``i0..i1``: by arc length, or evenly where
    the position barely moves (a turn in place)."""
    step = np.linalg.norm(np.diff(position[i0 : i1 + 1], axis=0), axis=1)
    if step.sum() < 1e-3:
        return np.linspace(0.0, 1.0, i1 - i0 + 1)
    return np.concatenate([[0.0], np.cumsum(step)]) / step.sum()


def turn_deviation(position: np.ndarray, quat: np.ndarray, i0: int, i1: int) -> np.ndarray:
    """Angles (n,) [rad] between the path's orientation at samples ``i0..i1`` and the slerp
    from its orientation at ``i0`` to that at ``i1``, by the fraction of the way along."""
    ref = slerp(quat[i0], quat[i1], _along(position, i0, i1))
    dots = np.abs(np.sum(ref * quat[i0 : i1 + 1], axis=1))
    return 2.0 * np.arccos(np.clip(dots, 0.0, 1.0))


def turn_pieces(position: np.ndarray, quat: np.ndarray, i0: int, i1: int,
                tolerance: float) -> list[tuple[int, int]]:
    """Samples ``i0..i1`` cut into pieces over each of which the orientation follows the slerp
    between the piece's ends within ``tolerance`` [rad]: cut at the worst sample, recursively."""
    if i1 - i0 < 2:
        return [(i0, i1)]
    dev = turn_deviation(position, quat, i0, i1)
    worst = int(np.argmax(dev))
    if dev[worst] <= tolerance or worst in (0, i1 - i0):
        return [(i0, i1)]
    k = i0 + worst
    return turn_pieces(position, quat, i0, k, tolerance) + turn_pieces(position, quat, k, i1, tolerance)


def _pose(position: np.ndarray, quat: np.ndarray) -> Pose:
    w, x, y, z = quat
    return Pose.from_matrix(position, Rotation.from_quat([x, y, z, w]).as_matrix())


def task_end(segmentation: Segmentation) -> float:
    """When the task's last step ends [s]: the end of its release segment, or, without one, of
    its last segment that is not rest (the path's end if all are rest).

    Gripper events whose middle comes later are the hand relaxing, not task steps.
    """
    segments = segmentation.segments
    last = next((s for s in reversed(segments) if s.label == "release"), None) or next(
        (s for s in reversed(segments) if s.label != "rest"), None)
    if last is None:
        return float(segmentation.time[-1])
    # One sample of slack, as the segmentation allows when it finds the event a segment holds.
    return last.t1 + float(np.median(np.diff(segmentation.time)))


def check_tolerance(tolerance: float) -> None:
    """Refuses a path tolerance outside [``MIN_TOLERANCE``, ``MAX_TOLERANCE``] = [1e-5, 0.1] m.

    Raises:
        ProgramValueError: ``tolerance`` is not a number in that range (NaN included).
    """
    if isinstance(tolerance, bool) or not (isinstance(tolerance, (int, float))
                                           and MIN_TOLERANCE <= tolerance <= MAX_TOLERANCE):
        raise ProgramValueError(
            f"tolerance {tolerance!r} m is outside [{format_number(MIN_TOLERANCE)}, "
            f"{format_number(MAX_TOLERANCE)}] m: no finer than the 0.01 mm a program's positions are "
            "written to, no coarser than 0.1 m, which would cut across the whole path")


def program_from_path(
    path: LearnedPath,
    segmentation: Segmentation,
    *,
    name: str | None = None,
    tolerance: float = DEFAULT_TOLERANCE,
    free_labels: Sequence[str] = FREE_LABELS,
    turn_tolerance: float = DEFAULT_TURN_TOLERANCE,
) -> tuple[Program, ProgramReport]:
    """The program of a learned path, and how closely it follows it.

    Args:
        path: The optimal path (``path.npz``).
        segmentation: Its sub-tasks and gripper events.
        name: PROGRAM name.
        tolerance: Largest distance [m] allowed between the path and a MOVES or CURVE, in
            [``MIN_TOLERANCE``, ``MAX_TOLERANCE``] = [1e-5, 0.1] m.
        free_labels: Segment labels written as one joint-interpolated MOVE.
        turn_tolerance: Largest angle [rad] allowed between the path's orientation and a
            command's.

    Returns:
        The program, rounded as its text holds it and each command commented with its
        sub-task, and the report on that program.

    Raises:
        ProgramValueError: ``tolerance`` is not a number within its range (NaN included).
    """
    check_tolerance(tolerance)
    pos, quat = path.position, path.quat
    segments = segmentation.segments
    end = task_end(segmentation)
    events = [e for e in segmentation.events if _middle(e) <= end]
    relaxing = len(segmentation.events) - len(events)
    n_task = len(events)
    events = [e for e in events if not _carried(segments, e)]
    carried = n_task - len(events)
    commands: list[Command] = []
    labels: list[str | None] = []

    def add(command: Command, label: str | None) -> Command:
        command = command.rounded()
        commands.append(command)
        labels.append(label)
        return command

    def add_event(e: GripperEvent) -> None:
        command = (Close if e.kind == "close" else Open)(round(e.aperture_after, 4))
        add(command, _label_at(segments, _middle(e)))

    first = segments[0].label if segments else None
    current = np.array(add(Move(_pose(pos[0], quat[0])), first).pose.position)
    add(Open(round(float(path.aperture[0]), 4)), first)
    speed = None
    deviations: list[np.ndarray] = []
    turns: list[np.ndarray] = []
    held: list[np.ndarray] = []
    free, free_time = 0, 0.0
    for seg in segments:
        # A gripper event goes where it happens: inside a stationary segment, else before or
        # after a motion, whichever end of it is nearer the event's middle.
        mid = 0.5 * (seg.t0 + seg.t1)
        limit = seg.t1 if not seg.moving else mid
        while events and _middle(events[0]) <= limit:
            add_event(events.pop(0))
        if seg.moving and seg.label in free_labels:
            v = round(max(seg.mean_speed, 1e-3), 3)
            if v != speed:
                add(Speed(v), seg.label)
                speed = v
            current = np.array(add(Move(_pose(pos[seg.i1], quat[seg.i1])), seg.label).pose.position)
            free += 1
            free_time += seg.t1 - seg.t0
            continue
        if not seg.moving:
            # The tool holds its position while the gripper acts (the point between the
            # fingertips creeps as they move: reported apart); it may turn in place.
            held.append(np.linalg.norm(pos[seg.i0 : seg.i1 + 1] - current, axis=1))
            for a, b in turn_pieces(pos, quat, seg.i0, seg.i1, turn_tolerance):
                if _turn(quat[a], quat[b]) >= MIN_ROTATION:
                    pose = _pose(current, quat[b])
                    add(Rotate(pose.roll, pose.pitch, pose.yaw), seg.label)
                    turns.append(turn_deviation(pos, quat, a, b))
            if seg.label == HOLD_LABEL and seg.t1 - seg.t0 >= MIN_HOLD:
                add(Delay(round(seg.t1 - seg.t0, 3)), seg.label)
            continue
        prims = [p for a, b in turn_pieces(pos, quat, seg.i0, seg.i1, turn_tolerance)
                 for p in approximate(pos, quat, a, b, tolerance)]
        if prims:
            v = round(max(seg.mean_speed, 1e-3), 3)
            if v != speed:
                add(Speed(v), seg.label)
                speed = v
        for p in prims:
            pose = _pose(p.end, p.quat)
            if p.kind == "rotate":
                add(Rotate(pose.roll, pose.pitch, pose.yaw), seg.label)
                written = p
            elif p.kind == "curve":
                c = add(Curve(tuple(p.controls[0]), tuple(p.controls[1]), pose), seg.label)
                written = replace(p, end=np.array(c.pose.position), controls=np.array([c.c1, c.c2]))
            else:
                c = add(MoveS(pose), seg.label)
                written = replace(p, end=np.array(c.pose.position))
            # The deviation of the program as written: its rounded numbers, from where the
            # previous command (rounded too) left the tool.
            ref = primitive_path(written, current, 400)
            covered = pos[p.i0 : p.i1 + 1]
            deviations.append(np.linalg.norm(covered[:, None] - ref[None], axis=2).min(axis=1))
            turns.append(turn_deviation(pos, quat, p.i0, p.i1))
            current = written.end if p.kind != "rotate" else current
    for e in events:
        add_event(e)
    dev = np.concatenate(deviations) if deviations else np.zeros(1)
    duration = float(path.time[-1] - path.time[0]) or 1.0
    program = Program(name=name, commands=tuple(commands), comments=tuple(labels))
    hold = float(np.concatenate(held).max()) if held else 0.0
    turn = float(np.concatenate(turns).max()) if turns else 0.0
    report = ProgramReport(tolerance, len(commands), float(dev.max()), float(np.sqrt(np.mean(dev**2))),
                           free, free_time / duration, hold, relaxing, carried, turn, total_turn(program))
    return program, report


def total_turn(program: Program) -> float:
    """Sum [rad] of the turns of ``program``'s ROTATE, MOVES and CURVE commands, each from the
    orientation the previous pose command left (MOVE sets it without counting)."""
    total, R = 0.0, None
    for c in program.commands:
        if isinstance(c, (Move, MoveS, Curve)):
            R1 = c.pose.to_matrix()
        elif isinstance(c, Rotate):
            R1 = Pose(0.0, 0.0, 0.0, c.roll, c.pitch, c.yaw).to_matrix()
        else:
            continue
        if R is not None and not isinstance(c, Move):
            total += float(Rotation.from_matrix(R.T @ R1).magnitude())
        R = R1
    return total


def _carried(segments: Sequence[Segment], event: GripperEvent) -> bool:
    """The event happens during a motion between the grasp and the release segments."""
    grasp = next((s for s in segments if s.label == "grasp"), None)
    release = next((s for s in segments if s.label == "release"), None)
    t = _middle(event)
    if grasp is None or t <= grasp.t1 or (release is not None and t >= release.t0):
        return False
    at = min(segments, key=lambda s: max(s.t0 - t, t - s.t1, 0.0))
    return at.moving


def _middle(event: GripperEvent) -> float:
    """The middle [s] of a gripper event."""
    return 0.5 * (event.t_start + event.t_end)


def _label_at(segments: Sequence[Segment], t: float) -> str | None:
    """The label of the segment that holds time ``t`` [s] (the nearest one if none does)."""
    if not segments:
        return None
    return min(segments, key=lambda s: max(s.t0 - t, t - s.t1, 0.0)).label
