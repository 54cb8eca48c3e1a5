"""Running a ``*.prvd`` program on a simulated arm in MuJoCo physics, and scoring it.

The program is resolved into absolute motions (:func:`prvd.program.resolve_motions`) and
planned into a timed joint path (:class:`prvd.robot.planner.Planner`: mink IK, ruckig and
toppra timing). OPEN and CLOSE hold the arm while the gripper acts, until the fingers
settle: CLOSE drives them shut against the object (their servo force holds it), OPEN opens
them to the program's aperture, the gap between the finger pads.

The arm's position servos follow the timed joint path in physics; the object is held by the
fingers' friction alone. Every fifth physics step is scored: the TCP against the program's
path, the Jacobian's singular values, the joint-limit margin, and the arm's contacts. A
contact between a finger pad and the manipulated object is the grasp; any other contact of
the arm counts as a collision, and contacts with the table are also reported with their
depth. The task's other objects are obstacles like the table: the arm touching the bowl a
cup pours into, a bead rolling out of it onto the fingers, or the block a peg goes into is
a collision; the manipulated object touching them is the task, scored by its monitor.
Success is the task's own criterion, judged by its monitor
(:class:`prvd.world.tasks.TaskMonitor`), which also gives the task's own measures
(``task_metrics``: the beads in the bowl, the peg's depth and the contact force on it, ...).
"""

from __future__ import annotations

import time
from dataclasses import asdict, dataclass, field
from pathlib import Path

import mujoco
import numpy as np

from .. import __version__
from ..program import GripperMotion, JointMotion, LinearMotion, Program, Wait, resolve_motions
from ..schema import dumps
from ..world import TaskLayout, get_task
from ..world.workcell import TABLETOP_GEOM, VIEW_CAMERA
from .arm import FINGER_JOINTS
from .errors import RobotError, UnreachablePose
from .planner import Chunk, Planner, tool_rotation
from .workcell import build_scene

GRIPPER_TIME = 1.5  # [s] longest the arm holds still while the gripper acts
# [s] longest execution simulated: the timed path is held at the 2 ms physics step (900 000
# samples, ~90 MB, for 30 min) and stepped in physics at a real-time factor of about 12 (a
# 197 s program took 10 s of CPU), so 30 min cost some 2.5 CPU minutes; a program whose
# SPEEDs and DELAYs add up to more (SPEED 0.0001 along a metre is 10 000 s) is refused before
# planning.
MAX_EXECUTION_TIME = 1800.0
GRIPPER_SETTLED = 1e-3  # [m/s] finger speed below which the gripper has settled (for 50 ms)
SINGULAR_THRESHOLD = 0.02  # smallest Jacobian singular value counted as near-singular


@dataclass
class ExecutionReport:
    """What an execution measured; units in the keys (see ``to_json``).

    ``collision_steps`` counts the scored steps (every fifth physics step) where the arm
    touched anything but the manipulated object with its finger pads;
    ``table_contact_steps`` those of them where it touched the table, and
    ``table_max_depth_mm`` the deepest penetration into the table there.
    """

    robot: str
    task: str
    program: str
    success: bool
    duration_s: float
    tcp_rms_error_mm: float
    tcp_max_error_mm: float
    path_rms_error_mm: float | None
    path_max_error_mm: float | None
    min_manipulability: float
    min_singular_value: float
    near_singular_commands: list[int]
    joint_limit_margin_deg: float
    collision_steps: int
    table_contact_steps: int
    table_max_depth_mm: float
    object_error_mm: float
    object_lifted_m: float
    task_metrics: dict
    ik_ms_per_waypoint: float
    real_time_factor: float
    seed: int = 0
    version: str = field(default=__version__)

    def to_json(self) -> dict:
        return asdict(self)

    def save(self, path: str | Path, where: str | Path | None = None) -> None:
        """Writes ``report.json``, checked against ``prvd/schemas/report.schema.json`` first.

        Args:
            path: The file to write.
            where: The name to give in messages (the final name, when ``path`` is a temporary
                file); ``path`` by default.

        Raises:
            ContractError: A score is NaN or infinite, or the report breaks its schema; nothing
                is written.
        """
        text = dumps(self.to_json(), str(where if where is not None else path), "report")
        Path(path).write_text(text, encoding="utf-8")


def _plan(planner: Planner, chunks: list[Chunk], motions, k: int, q: np.ndarray, pose, gripper: float,
          stroke: float):
    """Plans motion ``k`` (with a CURVE's chords, the straight motions up to a stop) into ``chunks``.

    Returns:
        The joints [rad], the (position [m], tool rotation) pose and the gripper gap [m]
        after it, and the index of the next motion.
    """
    m = motions[k]
    if isinstance(m, JointMotion):
        q1 = planner.ik(q, np.array(m.target.position), tool_rotation(m.target), m.command)
        chunks.append(planner.joint_move(q, q1, gripper, m.command))
        q, pose = q1, (np.array(m.target.position), tool_rotation(m.target))
        return q, pose, gripper, k + 1
    elif isinstance(m, LinearMotion):
        group = [m]
        while group[-1].via and k + len(group) < len(motions):
            group.append(motions[k + len(group)])
        chunk, q = planner.linear(q, pose, group, gripper)
        chunks.append(chunk)
        pose = (np.array(group[-1].target.position), tool_rotation(group[-1].target))
        return q, pose, gripper, k + len(group)
    elif isinstance(m, GripperMotion):
        gripper = 0.0 if m.close else float(np.clip(m.aperture, 0.0, stroke))
        chunks.append(planner.hold(q, GRIPPER_TIME, gripper, m.command, "CLOSE" if m.close else "OPEN"))
        return q, pose, gripper, k + 1
    elif isinstance(m, Wait):
        chunks.append(planner.hold(q, m.duration, gripper, m.command, "DELAY"))
        return q, pose, gripper, k + 1
    else:  # pragma: no cover
        raise RobotError(f"unknown motion {m!r}")


def _as_written(exc: UnreachablePose, program: Program, motion, robot: str, where: str) -> UnreachablePose:
    """``exc`` told in the program's terms: the pose as its text writes it (the command's
    target; for a CURVE its end pose), the program's ``file:line`` and the arm's name."""
    k = motion.command
    command = program.commands[k]
    target = getattr(command, "pose", None) or motion.target  # ROTATE: the turn in place, resolved
    line = program.lines[k] if program.lines else None
    source = str(program.source) if program.source is not None and line is not None else where
    reason = exc.reason if line is not None else f"{exc.reason} (command {k + 1}, {command.keyword})"
    if getattr(motion, "via", False):
        reason += f", on the way along the {command.keyword}"
    return UnreachablePose((target.position, np.degrees(target.rpy)), reason, robot=robot, where=source,
                           line=line)


def _location(program: Program, k: int, where: str) -> str:
    """``program.prvd:7`` for command ``k`` (0-based) of a parsed program, else ``WHERE command 8``."""
    if program.lines and program.source is not None:
        return f"{program.source}:{program.lines[k]}"
    return f"{where} {program.location(k)}"


def _check_duration(program: Program, motions, where: str) -> None:
    """Refuses a program whose SPEEDs and DELAYs alone last longer than ``MAX_EXECUTION_TIME``.

    The bound is from below: a straight motion lasts at least its length over its SPEED, a
    gripper command up to ``GRIPPER_TIME``, a DELAY its time (joint motions are left out).

    Raises:
        RobotError: The bound exceeds ``MAX_EXECUTION_TIME`` [s]; the message names the
            command where it does.
    """
    total = 0.0
    previous = None
    for m in motions:
        if isinstance(m, LinearMotion) and previous is not None:
            total += float(np.linalg.norm(np.subtract(m.target.position, previous))) / m.speed
        elif isinstance(m, Wait):
            total += m.duration
        elif isinstance(m, GripperMotion):
            total += GRIPPER_TIME
        if isinstance(m, (JointMotion, LinearMotion)):
            previous = m.target.position
        if total > MAX_EXECUTION_TIME:
            k = m.command
            raise RobotError(f"{_location(program, k, where)}: the program runs at least {total:.0f} s up to "
                             f"this {program.commands[k].keyword} at its SPEEDs and DELAYs, longer than the "
                             f"{MAX_EXECUTION_TIME:.0f} s an execution simulates; raise the SPEED or "
                             "shorten the DELAYs")


def _polyline_distance(points: np.ndarray, polyline: np.ndarray) -> np.ndarray:
    """Distance [m] of each point (N, 3) from a polyline (R, 3)."""
    if len(polyline) == 1:
        return np.linalg.norm(points - polyline[0], axis=1)
    a, b = polyline[:-1], polyline[1:]
    ab = b - a
    L2 = np.maximum((ab * ab).sum(axis=1), 1e-18)
    u = np.clip(((points[:, None] - a[None]) * ab[None]).sum(axis=2) / L2[None], 0.0, 1.0)
    closest = a[None] + u[..., None] * ab[None]
    return np.linalg.norm(points[:, None] - closest, axis=2).min(axis=1)


class _Recorder:
    """Writes the world's view camera to an mp4 every 1/fps of simulated time."""

    def __init__(self, model: mujoco.MjModel, path, fps: float, dt: float):
        import cv2

        self.every = max(1, int(round(1.0 / (fps * dt))))
        self.count = 0
        self.renderer = mujoco.Renderer(model, height=480, width=640)
        # One frame every `every` physics steps: the file's rate is what that makes, so it
        # plays in real time.
        self.writer = cv2.VideoWriter(str(path), cv2.VideoWriter_fourcc(*"mp4v"), 1.0 / (self.every * dt),
                                      (640, 480))
        if not self.writer.isOpened():
            raise RobotError(f"{path}: OpenCV cannot open an mp4 writer")

    def step(self, data: mujoco.MjData) -> None:
        import cv2

        if self.count % self.every == 0:
            self.renderer.update_scene(data, camera=VIEW_CAMERA)
            self.writer.write(cv2.cvtColor(self.renderer.render(), cv2.COLOR_RGB2BGR))
        self.count += 1

    def close(self) -> None:
        self.writer.release()
        self.renderer.close()


def execute_program(
    program: Program,
    robot: str = "ur5e",
    task: str = "pick_place",
    *,
    base=None,
    layout: TaskLayout | None = None,
    learned_path=None,
    seed: int = 0,
    where: str = "program",
    video: str | Path | None = None,
    video_fps: float = 30.0,
) -> ExecutionReport:
    """Runs ``program`` on ``robot`` in ``task``'s workcell and scores it.

    Args:
        program: The program.
        robot: "ur5e" or "puma560".
        task: The task whose objects stand in the workcell.
        layout: The task's layout (where its objects stand); the task's nominal one when None.
        base: Where the arm stands: a :class:`prvd.world.RobotBase` or (position [m], yaw
            [rad]); the arm's default placement in the workcell when None.
        learned_path: A :class:`prvd.learn.LearnedPath` to score against, if any.
        seed: Seed of the small control noise added to the servo targets.
        where: Name of the program in error messages.
        video: An mp4 file to write the execution to, seen by the world's view camera at
            640x480; none when None.
        video_fps: Frame rate of the video in [Hz].

    Raises:
        UnreachablePose: A pose of the program is out of reach; the message gives the pose as
            the program writes it (x y z [m], roll pitch yaw [deg]), its ``file:line`` and the arm.
        RobotError: Planning failed, or the program would run longer than
            ``MAX_EXECUTION_TIME`` at its speeds.
    """
    model, data, arm, layout, base = build_scene(robot, task, base, (640, 480) if video else (320, 240),
                                                 layout=layout)
    dt = float(model.opt.timestep)
    planner = Planner(robot, base, dt, where)
    motions = resolve_motions(program, chord_tolerance=0.001)
    _check_duration(program, motions, where)
    stroke = arm.spec.gripper_stroke
    q = np.array(arm.spec.home)
    gripper = stroke
    chunks: list[Chunk] = []
    pose = (planner.fk(q), None)
    k = 0
    while k < len(motions):
        m = motions[k]
        try:
            q, pose, gripper, k = _plan(planner, chunks, motions, k, q, pose, gripper, stroke)
        except UnreachablePose as exc:
            raise _as_written(exc, program, m, robot, where) from None
        except RobotError as exc:  # the planner names "WHERE command N" and the IK model "ROBOT_ik"
            text = str(exc).replace(f"{where} command {m.command + 1}: ", "").replace(f"{robot}_ik", robot)
            raise RobotError(f"{_location(program, m.command, where)}: "
                             f"{program.commands[m.command].keyword}: {text}") from None

    # Physics.
    rng = np.random.default_rng(seed)
    arm.set_q(arm.spec.home)
    arm.set_gripper(stroke)
    data.qpos[arm.gripper_qpos_adr] = stroke / 2
    mujoco.mj_forward(model, data)
    obj = model.body(f"{layout.manipulated}/").id
    # The object's frame body holds its free joint; its geometry sits on child bodies.
    object_bodies = {b for b in range(model.nbody) if model.body_rootid[b] == obj}
    arm_bodies = {b for b in range(model.nbody) if model.body(b).name.startswith(f"{robot}/")}
    pads = {g for g in range(model.ngeom) if model.geom(g).name.startswith(f"{robot}/")
            and "pad" in model.geom(g).name}
    table = model.geom(TABLETOP_GEOM).id
    tcp_err, path_pts, sv_min, manip_min, near = [], [], np.inf, np.inf, set()
    margin = np.inf
    collisions, table_steps, table_depth = 0, 0, 0.0
    lo, hi = arm.spec.joint_ranges[:, 0], arm.spec.joint_ranges[:, 1]
    monitor = get_task(task).monitor(layout, model)
    monitor.step(data)
    recorder = _Recorder(model, video, video_fps, dt) if video else None
    wall0 = time.perf_counter()
    settle_steps = int(round(0.05 / dt))
    finger_dofs = model.jnt_dofadr[[model.joint(f"{robot}/{j}").id for j in FINGER_JOINTS]]
    for chunk in chunks:
        arm.set_gripper(chunk.gripper)
        executed = []
        still = 0
        for i in range(len(chunk.t)):
            if chunk.kind in ("OPEN", "CLOSE"):
                # Wait until the fingers settle (on the object, or at their target).
                still = still + 1 if np.abs(data.qvel[finger_dofs]).max() < GRIPPER_SETTLED else 0
                if still >= settle_steps and i * dt >= 0.2:
                    break
            arm.command(chunk.q[i] + 1e-4 * rng.standard_normal(6), chunk.qd[i])
            mujoco.mj_step(model, data)
            if recorder is not None:
                recorder.step(data)
            if i % 5 == 0:
                executed.append(data.site_xpos[arm.tcp_site_id].copy())
                # One Jacobian for both measures: Yoshikawa's sqrt(det(J J^T)) is the product
                # of J's singular values.
                singular = np.linalg.svd(arm.jacobian(), compute_uv=False)
                sv = float(singular[-1])
                sv_min = min(sv_min, sv)
                manip_min = min(manip_min, float(np.prod(singular)))
                if sv < SINGULAR_THRESHOLD:
                    near.add(chunk.command)
                qa = arm.q
                margin = min(margin, float(np.min(np.minimum(qa - lo, hi - qa))))
                collided, on_table = False, False
                for c in data.contact[: data.ncon]:
                    b1, b2 = model.geom_bodyid[c.geom1], model.geom_bodyid[c.geom2]
                    if (b1 in arm_bodies) == (b2 in arm_bodies):
                        continue
                    other = b2 if b1 in arm_bodies else b1
                    if other in object_bodies and (c.geom1 in pads or c.geom2 in pads):
                        continue  # the fingers holding the object
                    collided = True
                    if table in (c.geom1, c.geom2):
                        on_table = True
                        table_depth = max(table_depth, -float(c.dist))
                collisions += collided
                table_steps += on_table
                monitor.step(data)
        executed = np.array(executed)
        if chunk.kind not in ("CLOSE", "OPEN", "DELAY") and len(executed):
            tcp_err.append(_polyline_distance(executed, chunk.reference))
            if chunk.kind != "MOVE":  # a MOVE's path is the robot's joint interpolation
                path_pts.append(executed)
    wall = time.perf_counter() - wall0
    if recorder is not None:
        recorder.close()
    sim_time = float(data.time)
    # Let the released object settle before scoring where it stands.
    for _ in range(int(0.3 / dt)):
        mujoco.mj_step(model, data)
    err = np.concatenate(tcp_err) if tcp_err else np.zeros(1)
    path_err = None
    if learned_path is not None and path_pts:
        path_err = _polyline_distance(np.concatenate(path_pts), learned_path.position)
    verdict = monitor.result(data)
    return ExecutionReport(
        robot=robot, task=task, program=where,
        success=verdict.success,
        duration_s=sim_time,
        tcp_rms_error_mm=1e3 * float(np.sqrt(np.mean(err**2))), tcp_max_error_mm=1e3 * float(err.max()),
        path_rms_error_mm=None if path_err is None else 1e3 * float(np.sqrt(np.mean(path_err**2))),
        path_max_error_mm=None if path_err is None else 1e3 * float(path_err.max()),
        min_manipulability=float(manip_min), min_singular_value=float(sv_min),
        near_singular_commands=sorted(int(c) + 1 for c in near),
        joint_limit_margin_deg=float(np.degrees(margin)), collision_steps=collisions,
        table_contact_steps=table_steps, table_max_depth_mm=1e3 * table_depth,
        object_error_mm=1e3 * verdict.object_error_m, object_lifted_m=verdict.object_lifted_m,
        task_metrics=dict(verdict.metrics),
        ik_ms_per_waypoint=1e3 * planner.ik_time / max(planner.ik_count, 1),
        real_time_factor=sim_time / wall if wall > 0 else float("nan"), seed=seed,
    )
