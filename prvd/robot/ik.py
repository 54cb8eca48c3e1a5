"""Inverse kinematics of the TCP with mink: one pose, or a warm-started sequence of poses.

Each iteration solves mink's differential-IK quadratic program (a :class:`mink.FrameTask`
on the TCP site, the joint ranges as a :class:`mink.ConfigurationLimit`) and integrates the
step, until the TCP is within a position and an orientation tolerance of the target. With
the task gain of 1 every step is a damped Gauss-Newton step, so a reachable pose converges
in a handful of iterations; for a pose out of reach the iteration stops short (stalled,
or after ``max_iters``) and raises :class:`UnreachablePose`.
"""

from __future__ import annotations

import numbers
from dataclasses import dataclass

import mink
import mujoco
import numpy as np

from ..errors import GeometryError
from ..geometry import check_rotation_matrix
from .errors import RobotError, UnreachablePose, location_prefix

# Levenberg-Marquardt damping of the frame task, scaled by the squared task error (mink's
# ``lm_damping``): large steps far from the target, plain Gauss-Newton close to it. 1.0 is
# the value mink's own arm examples (UR5e, Panda) use.
FRAME_TASK_LM_DAMPING = 1.0

# A step this small in [rad] (norm over the joints) without meeting the tolerance means the
# iteration has stalled: at a joint limit, at a singularity or at the edge of the workspace.
STALL_STEP = 1e-9


@dataclass(frozen=True)
class IKResult:
    """A joint configuration that puts the TCP on a target pose.

    Attributes:
        q: Joint configuration (``model.nq``,) in [rad] (hinge joints).
        position_error: Distance of the TCP from the target position in [m].
        orientation_error: Angle of the rotation from the TCP to the target orientation in [rad].
        iterations: IK iterations (QP solves) it took; 0 if the initial configuration was on target.
    """

    q: np.ndarray
    position_error: float
    orientation_error: float
    iterations: int


def robot_name(model: mujoco.MjModel) -> str:
    """The ``<mujoco model="...">`` name of ``model`` (MuJoCo's default: ``"MuJoCo Model"``)."""
    return bytes(model.names).split(b"\0", 1)[0].decode() or "the arm"


def solve_ik(model: mujoco.MjModel, q_init: np.ndarray, target_pos: np.ndarray, target_R: np.ndarray, *,
             site: str = "tcp", pos_tol: float = 5e-4, rot_tol: float = float(np.radians(0.5)),
             max_iters: int = 200, dt: float = 0.05, damping: float = 1e-6, solver: str = "daqp",
             where: str | None = None, line: int | None = None, posture: np.ndarray | None = None,
             posture_cost: float = 1e-3, collision_pairs=None) -> IKResult:
    """Joint configuration that puts the ``site`` frame on a target pose in the world.

    Args:
        model: MuJoCo model of the arm (any number of joints; the IK moves those the site
            depends on and keeps limited joints inside their ``range``).
        q_init: Initial configuration (``model.nq``,) in [rad]; it selects the IK branch.
            Components outside a joint's range are moved onto the range first.
        target_pos: Target position of the site in the world frame in [m], shape (3,).
        target_R: Target orientation ``R_world_site``, a 3x3 rotation matrix.
        site: Name of the TCP site in ``model``.
        pos_tol: Position tolerance in [m].
        rot_tol: Orientation tolerance in [rad].
        max_iters: Most QP solves before giving up.
        dt: Integration timestep of mink's differential IK in [s]. With position limits only
            and a task gain of 1, the step does not depend on it.
        damping: Levenberg-Marquardt damping on all joints (mink's ``damping``), unitless.
        solver: QP solver for mink (``qpsolvers`` name); ``"daqp"`` ships with mink.
        where: Program file the pose comes from, for error messages.
        line: 1-based program line the pose comes from, for error messages.
        posture: A configuration (``model.nq``,) the solution is pulled towards in the task's
            null space (mink's ``PostureTask``), or None.
        posture_cost: Weight of the posture task against the frame task (cost 1).
        collision_pairs: mink geom pairs ``[(geoms, geoms), ...]`` kept apart by
            ``CollisionAvoidanceLimit``, or None.

    Returns:
        The configuration, its remaining errors and the iterations it took.

    Raises:
        UnreachablePose: The iteration stopped (stalled or ran out of iterations) outside the
            tolerance; the message gives the remaining errors.
        RobotError: Bad input (shapes, unknown site, non-positive tolerances) or the QP
            solver found no step.
    """
    solver_ = _IKSolver(model, site, pos_tol=pos_tol, rot_tol=rot_tol, max_iters=max_iters, dt=dt,
                        damping=damping, solver=solver, posture=posture, posture_cost=posture_cost,
                        collision_pairs=collision_pairs)
    target_pos, target_R = _check_target(target_pos, target_R, where, line)
    return solver_.solve(_check_q(model, q_init, "q_init"), target_pos, target_R, where=where, line=line)


def solve_path_ik(model: mujoco.MjModel, q_init: np.ndarray, positions: np.ndarray, rotations: np.ndarray,
                  **kw) -> np.ndarray:
    """Joint configurations along a sequence of TCP poses, each IK seeded with the previous one.

    Warm starting keeps consecutive solutions on one IK branch, so a finely sampled Cartesian
    path becomes a continuous joint path.

    Args:
        model: MuJoCo model of the arm.
        q_init: Configuration (``model.nq``,) in [rad] the first IK starts from.
        positions: Target positions of the site in the world in [m], shape (N, 3).
        rotations: Target orientations ``R_world_site``, shape (N, 3, 3).
        **kw: Keyword arguments of :func:`solve_ik` (``site``, tolerances, ``where``, ``line``, ...).

    Returns:
        Joint configurations, shape (N, ``model.nq``) in [rad].

    Raises:
        UnreachablePose: A waypoint cannot be reached; the reason names its index.
        RobotError: Bad input or a QP failure, as for :func:`solve_ik`.
    """
    where, line = kw.pop("where", None), kw.pop("line", None)
    solver_ = _IKSolver(model, kw.pop("site", "tcp"), **kw)
    positions = np.asarray(positions, dtype=float)
    rotations = np.asarray(rotations, dtype=float)
    if positions.ndim != 2 or positions.shape[1] != 3 or rotations.shape != (len(positions), 3, 3):
        raise RobotError(f"{location_prefix(where, line)}a path is positions (N, 3) and rotations "
                         f"(N, 3, 3), got {positions.shape} and {rotations.shape}")
    if len(positions) == 0:
        raise RobotError(f"{location_prefix(where, line)}a path needs at least one pose, got none")
    q = _check_q(model, q_init, "q_init")
    path_q = np.empty((len(positions), model.nq))
    for i, (p, R) in enumerate(zip(positions, rotations)):
        p, R = _check_target(p, R, where, line, index=i)
        q = solver_.solve(q, p, R, where=where, line=line, index=(i, len(positions))).q
        path_q[i] = q
    return path_q


class _IKSolver:
    """One mink configuration, frame task and limit, reused over many targets."""

    def __init__(self, model: mujoco.MjModel, site: str, *, pos_tol: float = 5e-4,
                 rot_tol: float = float(np.radians(0.5)), max_iters: int = 200, dt: float = 0.05,
                 damping: float = 1e-6, solver: str = "daqp", posture: np.ndarray | None = None,
                 posture_cost: float = 1e-3, collision_pairs=None):
        if not isinstance(model, mujoco.MjModel):
            raise RobotError(f"IK needs a mujoco.MjModel, got {type(model).__name__}")
        site_id = mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_SITE, site)
        if site_id < 0:
            sites = [mujoco.mj_id2name(model, mujoco.mjtObj.mjOBJ_SITE, i) for i in range(model.nsite)]
            raise RobotError(f"{robot_name(model)} has no site {site!r}; sites: "
                             f"{', '.join(str(s) for s in sites) or 'none'}")
        for name, value in (("pos_tol", pos_tol), ("rot_tol", rot_tol), ("dt", dt)):
            if not np.isfinite(value) or value <= 0:
                raise RobotError(f"IK {name} must be a positive number, got {value}")
        if not np.isfinite(damping) or damping < 0:
            raise RobotError(f"IK damping must be >= 0, got {damping}")
        if isinstance(max_iters, bool) or not isinstance(max_iters, numbers.Integral) or max_iters < 1:
            raise RobotError(f"IK max_iters must be a positive integer, got {max_iters}")
        self.model = model
        self.site = site
        self.site_id = site_id
        self.pos_tol, self.rot_tol = float(pos_tol), float(rot_tol)
        self.max_iters, self.dt, self.damping, self.solver = int(max_iters), float(dt), float(damping), solver
        self.configuration = mink.Configuration(model)
        self.task = mink.FrameTask(site, "site", position_cost=1.0, orientation_cost=1.0,
                                   lm_damping=FRAME_TASK_LM_DAMPING)
        self.limits = [mink.ConfigurationLimit(model)]
        self.tasks = [self.task]
        if posture is not None:
            task = mink.PostureTask(model, cost=float(posture_cost))
            task.set_target(np.asarray(posture, dtype=float))
            self.tasks.append(task)
        if collision_pairs:
            self.limits.append(mink.CollisionAvoidanceLimit(
                model=model, geom_pairs=collision_pairs, minimum_distance_from_collisions=0.005,
                collision_detection_distance=0.05))
        limited = model.jnt_limited.astype(bool) & np.isin(
            model.jnt_type, (mujoco.mjtJoint.mjJNT_HINGE, mujoco.mjtJoint.mjJNT_SLIDE))
        self._limited_qpos = model.jnt_qposadr[limited]
        self._limited_range = model.jnt_range[limited]

    def solve(self, q_init: np.ndarray, target_pos: np.ndarray, target_R: np.ndarray, *,
              where: str | None, line: int | None, index: tuple[int, int] | None = None) -> IKResult:
        q = q_init.copy()
        # mink's limit rows would be infeasible outside the range; start from the nearest valid q.
        q[self._limited_qpos] = np.clip(q[self._limited_qpos], *self._limited_range.T)
        configuration = self.configuration
        configuration.update(q)
        T_world_target = mink.SE3.from_rotation_and_translation(mink.SO3.from_matrix(target_R), target_pos)
        self.task.set_target(T_world_target)
        data = configuration.data
        iterations = 0
        while True:
            p_err, r_err = self._errors(data, target_pos, target_R)
            if p_err <= self.pos_tol and r_err <= self.rot_tol:
                return IKResult(data.qpos.copy(), p_err, r_err, iterations)
            if iterations == self.max_iters:
                stop = f"after {iterations} iterations"
                break
            try:
                v = mink.solve_ik(configuration, self.tasks, self.dt, self.solver, damping=self.damping,
                                  limits=self.limits)
            except mink.NoSolutionFound as error:
                raise RobotError(
                    f"{location_prefix(where, line)}IK of {robot_name(self.model)}{_waypoint(index)}: "
                    f"{error} at q = {np.array2string(np.degrees(data.qpos), precision=1)} deg") from error
            configuration.integrate_inplace(v, self.dt)
            iterations += 1
            if np.linalg.norm(v) * self.dt < STALL_STEP:
                stop = f"stalled after {iterations} iterations"
                break
        p_err, r_err = self._errors(data, target_pos, target_R)
        T = np.eye(4)
        T[:3, :3], T[:3, 3] = target_R, target_pos
        raise UnreachablePose(
            T, f"IK stopped {p_err:.3f} m and {np.degrees(r_err):.1f} deg from it ({stop}; tolerance "
               f"{self.pos_tol * 1e3:g} mm and {np.degrees(self.rot_tol):g} deg){_waypoint(index)}",
            robot=robot_name(self.model), where=where, line=line)

    def _errors(self, data: mujoco.MjData, target_pos: np.ndarray,
                target_R: np.ndarray) -> tuple[float, float]:
        """Position error in [m] and orientation error angle in [rad] of the site from the target."""
        p_err = float(np.linalg.norm(data.site_xpos[self.site_id] - target_pos))
        R_site_target = data.site_xmat[self.site_id].reshape(3, 3).T @ target_R
        quat = np.empty(4)
        mujoco.mju_mat2Quat(quat, R_site_target.ravel())
        # 2 atan2(|v|, |w|) is accurate near 0, where arccos of the trace is not.
        r_err = 2.0 * float(np.arctan2(np.linalg.norm(quat[1:]), abs(quat[0])))
        return p_err, r_err


def _waypoint(index: tuple[int, int] | None) -> str:
    return "" if index is None else f" at waypoint {index[0]} of {index[1]} (0-based)"


def _check_q(model: mujoco.MjModel, q: np.ndarray, name: str) -> np.ndarray:
    q = np.asarray(q, dtype=float)
    if q.shape != (model.nq,) or not np.all(np.isfinite(q)):
        raise RobotError(f"{name} must be {model.nq} finite joint positions of {robot_name(model)}, "
                         f"got shape {q.shape}")
    return q


def _check_target(target_pos: np.ndarray, target_R: np.ndarray, where: str | None, line: int | None,
                  index: int | None = None) -> tuple[np.ndarray, np.ndarray]:
    at = location_prefix(where, line) + ("" if index is None else f"waypoint {index}: ")
    target_pos = np.asarray(target_pos, dtype=float)
    if target_pos.shape != (3,) or not np.all(np.isfinite(target_pos)):
        raise RobotError(f"{at}a target position is 3 finite numbers in [m], got shape {target_pos.shape}")
    try:
        target_R = check_rotation_matrix(target_R)
    except GeometryError as error:
        raise RobotError(f"{at}target orientation: {error}") from None
    return target_pos, target_R
