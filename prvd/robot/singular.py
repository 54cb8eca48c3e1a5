"""Singularity-aware paths: the paper's central idea, a path inside the trajectory bundle
that keeps the arm away from its singularities.

1. The learned path is checked for the arm: IK at every few samples (warm-started, the
   path's orientation), and the smallest singular value of the TCP Jacobian there; an
   unreachable sample counts as singular (0).
2. Where it falls below ``threshold``, candidates are taken inside the bundle's tube at that
   moment: the section's vertices pulled ``margin`` inside it, and its centre. Each is scored
   by the smallest singular value of its IK solution; the best beats the path's own point.
3. The position spline of eq. 1 is refitted with a distance constraint at each such moment
   (within ``radius`` of the chosen point), so the new path is the smoothest one through
   the demonstrations that passes there.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from ..geometry import quaternion_to_matrix
from ..learn.pipeline import Learned, LearnedPath
from .errors import UnreachablePose
from .planner import R_PROGRAM_TOOL, Planner


@dataclass(frozen=True)
class SingularityProfile:
    """Smallest Jacobian singular value along a path, at samples ``index`` (0 where
    unreachable)."""

    index: np.ndarray
    sigma: np.ndarray
    reachable: np.ndarray

    @property
    def min_sigma(self) -> float:
        return float(self.sigma.min())


def _tool_R(quat: np.ndarray) -> np.ndarray:
    return quaternion_to_matrix(quat) @ R_PROGRAM_TOOL


def _sigma_at(planner: Planner, q: np.ndarray, p: np.ndarray, R: np.ndarray) -> tuple[float, np.ndarray]:
    try:
        q = planner.ik(q, p, R, 0)
    except UnreachablePose:
        return 0.0, q
    return planner.min_singular_value(q), q


def singularity_profile(path: LearnedPath, robot: str, base=None, step: int = 4) -> SingularityProfile:
    """Checks every ``step``-th sample of ``path`` for ``robot`` at ``base``."""
    planner = Planner(robot, base, 0.002, "path")
    q = np.array(planner.spec.home)
    index = np.arange(0, len(path.time), step)
    sigma, reachable = [], []
    for i in index:
        s, q_new = _sigma_at(planner, q, path.position[i], _tool_R(path.quat[i]))
        sigma.append(s)
        reachable.append(s > 0)
        q = q_new
    return SingularityProfile(index, np.array(sigma), np.array(reachable))


def avoid_singularities(
    learned: Learned,
    robot: str,
    base=None,
    *,
    threshold: float = 0.05,
    margin: float = 0.002,
    radius: float = 0.001,
    max_constraints: int = 8,
) -> tuple[LearnedPath, SingularityProfile, SingularityProfile]:
    """A path inside the bundle that keeps the arm's smallest singular value up.

    Returns:
        The new path, and the singularity profiles of the learned and of the new path.
    """
    before = singularity_profile(learned.path, robot, base)
    low = before.index[before.sigma < threshold]
    if not len(low):
        return learned.path, before, before
    planner = Planner(robot, base, 0.002, "path")
    picks = low[np.linspace(0, len(low) - 1, min(max_constraints, len(low))).round().astype(int)]
    s_ref = learned.alignment.s_ref
    constraints = []
    q = np.array(planner.spec.home)
    for i in picks:
        s = learned.path.time[i] / learned.reference_duration
        k = int(np.argmin(np.abs(s_ref - s)))
        section = learned.bundle.sections[k]
        vertices = section.points[section.vertices]
        centre = vertices.mean(axis=0)
        inward = vertices + margin * (centre - vertices) / np.maximum(
            np.linalg.norm(centre - vertices, axis=1, keepdims=True), 1e-9)
        R = _tool_R(learned.path.quat[i])
        best, best_sigma = None, _sigma_at(planner, q, learned.path.position[i], R)[0]
        for c in np.vstack([inward, centre[None]]):
            sigma, _ = _sigma_at(planner, q, c, R)
            if sigma > best_sigma:
                best, best_sigma = c, sigma
        if best is not None:
            constraints.append((float(s), best, radius))
    if not constraints:
        return learned.path, before, before
    path = learned.refit_position(distance_constraints=constraints)
    return path, before, singularity_profile(path, robot, base)
