"""Planning an arm's execution of a program: IK for every target, timing within the
arm's limits.

- a MOVE is solved by IK at its target (mink: frame task, posture task towards home,
  configuration limits, the arm's links kept off the table) and timed point to point in
  joint space by ruckig;
- straight motions (MOVES, ROTATE, the chords of a CURVE) up to the next stop are sampled
  every ``CARTESIAN_STEP`` along the tool path, solved by warm-started IK into a joint path,
  timed by toppra within the joint velocity and acceleration limits, and slowed uniformly
  where the tool would go faster than the program's SPEED.

The program's poses are the gripper frame of the demonstration (x approach, y closing,
z = x × y); the robot's tool frame has z out of the flange and y along the finger stroke,
so ``R_world_tool = R_world_program @ R_PROGRAM_TOOL``.
"""

from __future__ import annotations

import time
from dataclasses import dataclass

import mujoco
import numpy as np

from ..geometry import matrix_to_quaternion, quaternion_to_matrix, rotation_angle, slerp
from ..world.workcell import TABLETOP_GEOM
from .arm import arm_spec
from .ik import solve_ik, solve_path_ik
from .timing import point_to_point, time_optimal
from .workcell import ik_model

# Columns: the tool's x, y, z axes in the program's gripper frame.
R_PROGRAM_TOOL = np.array([[0.0, 0.0, 1.0], [0.0, 1.0, 0.0], [-1.0, 0.0, 0.0]])
CARTESIAN_STEP = 0.004  # [m] sampling of straight tool motions for IK


def tool_rotation(pose) -> np.ndarray:
    """The tool frame's rotation (3, 3) in the world for a program pose."""
    return pose.to_matrix() @ R_PROGRAM_TOOL


@dataclass
class Chunk:
    """One stretch of the timed joint path, at the physics step ``dt``.

    Attributes:
        t: (K,) times [s] from the chunk's start.
        q: (K, 6) joint targets [rad].
        qd: (K, 6) joint velocities [rad/s].
        reference: (R, 3) the program's tool path (a polyline) [m].
        gripper: Gap between the finger pads commanded during the chunk [m].
        command: Index of the program command it comes from (0-based).
        kind: The command's keyword (MOVE, MOVES, CURVE, ROTATE, OPEN, CLOSE, DELAY).
    """

    t: np.ndarray
    q: np.ndarray
    qd: np.ndarray
    reference: np.ndarray
    gripper: float
    command: int
    kind: str


class Planner:
    """Turns a program's motions into a timed joint path for one arm at one base.

    IK (mink) works on a model of the arm and the table alone (:func:`ik_model`); the
    arm's moving links, not the gripper whose fingers must reach the object, keep clear of
    the table, and a posture task keeps solutions near home, on one branch.

    Args:
        robot: "ur5e" or "puma560".
        base: Where the arm stands (its default placement when None).
        dt: Time step [s] of the timed path, the physics step.
        where: Name of the program in error messages.
    """

    def __init__(self, robot: str, base, dt: float, where: str):
        self.spec = arm_spec(robot)
        self.model, self.arm = ik_model(robot, base)
        self.data = self.arm.data
        self.dt = dt
        self.where = where
        self.ik_time, self.ik_count = 0.0, 0
        prefix = f"{robot}/"
        m = self.model
        # Links that move: not the base, nor the shoulder (it turns in place on the base).
        fixed = {f"{prefix}base", f"{prefix}shoulder_link", f"{prefix}link_1"}
        links = [m.geom(g).name for g in range(m.ngeom)
                 if m.geom(g).name.startswith(prefix) and m.geom_contype[g]
                 and m.body(m.geom_bodyid[g]).name not in fixed
                 and not any(k in m.geom(g).name for k in ("finger", "pad", "palm", "gripper"))]
        self.ik_options = {"posture": self.full_q(np.array(self.spec.home)),
                           "collision_pairs": [(links, [TABLETOP_GEOM])] if links else None}

    def full_q(self, q: np.ndarray) -> np.ndarray:
        """The IK model's qpos for arm joints ``q`` (6,) [rad]."""
        full = np.zeros(self.model.nq)
        full[self.arm.qpos_adr] = q
        return full

    def fk(self, q: np.ndarray) -> np.ndarray:
        """TCP position (3,) [m] at joints ``q`` (6,) [rad]."""
        self.data.qpos[self.arm.qpos_adr] = q
        mujoco.mj_kinematics(self.model, self.data)
        return self.data.site_xpos[self.arm.tcp_site_id].copy()

    def ik(self, q: np.ndarray, p: np.ndarray, R: np.ndarray, command: int) -> np.ndarray:
        """Joints (6,) [rad] putting the TCP at ``p`` [m] with tool orientation ``R``, from ``q``.

        Raises:
            UnreachablePose: No solution; the message names ``command`` (0-based).
        """
        t0 = time.perf_counter()
        res = solve_ik(self.model, self.full_q(q), p, R, site=self.arm.tcp_site,
                       where=f"{self.where} command {command + 1}", **self.ik_options)
        self.ik_time += time.perf_counter() - t0
        self.ik_count += 1
        return res.q[self.arm.qpos_adr]

    def path_ik(self, q: np.ndarray, P: np.ndarray, Rs: np.ndarray, command: int) -> np.ndarray:
        """Warm-started joints (N, 6) [rad] along TCP positions ``P`` (N, 3) and tool
        orientations ``Rs`` (N, 3, 3), from ``q``."""
        t0 = time.perf_counter()
        Q = solve_path_ik(self.model, self.full_q(q), P, Rs, site=self.arm.tcp_site,
                          where=f"{self.where} command {command + 1}", **self.ik_options)
        self.ik_time += time.perf_counter() - t0
        self.ik_count += len(P)
        return Q[:, self.arm.qpos_adr]

    def hold(self, q: np.ndarray, seconds: float, gripper: float, command: int, kind: str) -> Chunk:
        """The arm held at ``q`` for ``seconds`` [s] with the gripper at ``gripper`` [m]."""
        n = max(1, int(round(seconds / self.dt)))
        return Chunk(np.arange(n) * self.dt, np.repeat(q[None], n, 0), np.zeros((n, 6)),
                      self.fk(q)[None], gripper, command, kind)

    def joint_move(self, q0, q1, gripper, command) -> Chunk:
        """A ruckig-timed joint move from ``q0`` to ``q1`` [rad]."""
        s = self.spec
        tp = point_to_point(q0, q1, s.velocity_limits, s.acceleration_limits, 10 * s.acceleration_limits,
                            dt=self.dt)
        ref = np.array([self.fk(q) for q in tp.q[:: max(1, len(tp.q) // 100)]] + [self.fk(tp.q[-1])])
        return Chunk(tp.t, tp.q, tp.qd, ref, gripper, command, "MOVE")

    def linear(self, q0, start_pose, motions, gripper) -> tuple[Chunk, np.ndarray]:
        """One toppra-timed chunk through consecutive straight motions up to a stop."""
        P, Rs = [start_pose[0]], [start_pose[1]]
        for m in motions:
            p0, R0 = P[-1], Rs[-1]
            p1, R1 = np.array(m.target.position), tool_rotation(m.target)
            n = max(1, int(np.ceil(np.linalg.norm(p1 - p0) / CARTESIAN_STEP)))
            q0r, q1r = matrix_to_quaternion(R0), matrix_to_quaternion(R1)
            n = max(n, int(np.ceil(rotation_angle(q0r, q1r) / np.radians(2.0))))
            u = np.arange(1, n + 1) / n
            P.extend(p0 + u[:, None] * (p1 - p0))
            Rs.extend(quaternion_to_matrix(slerp(q0r, q1r, u)))
        P, Rs = np.array(P), np.array(Rs)
        Q = self.path_ik(q0, P[1:], Rs[1:], motions[0].command)
        Q = np.vstack([q0[None], Q])
        s = self.spec
        tp = time_optimal(Q, s.velocity_limits, s.acceleration_limits, dt=self.dt)
        # Slow down uniformly where the tool would outrun the program's SPEED.
        speed_limit = min(m.speed for m in motions)
        tcp = np.array([self.fk(q) for q in tp.q[::5]])
        v = np.linalg.norm(np.diff(tcp, axis=0), axis=1) / (5 * self.dt) if len(tcp) > 1 else np.zeros(1)
        factor = max(1.0, float(v.max()) / speed_limit) if len(v) else 1.0
        t = np.arange(0.0, tp.duration * factor + 1e-12, self.dt)
        q = np.stack([np.interp(t / factor, tp.t, tp.q[:, j]) for j in range(6)], axis=1)
        qd = np.stack([np.interp(t / factor, tp.t, tp.qd[:, j]) for j in range(6)], axis=1) / factor
        return Chunk(t, q, qd, P, gripper, motions[0].command, motions[-1].keyword), q[-1]

    def min_singular_value(self, q: np.ndarray) -> float:
        """Smallest singular value of the TCP Jacobian at joints ``q`` (6,) [rad]."""
        self.data.qpos[self.arm.qpos_adr] = q
        mujoco.mj_forward(self.model, self.data)
        return self.arm.min_singular_value()
