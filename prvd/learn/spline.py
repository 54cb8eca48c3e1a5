"""The vector smoothing spline of the paper's eq. 1 and its general form over normalised time.

Paper (Yeasin & Chaudhuri, "Automatic Generation of Robot Program Code: Learning from
Perceptual Data", sec. II-A, eq. 1). The extracted text lost the symbols; this is the
standard form of the vector smoothing spline it describes. Given N demonstrations,
demonstration j with N_j samples (x_ij, y_ij, z_ij) in the robot frame, find Y(x), Z(x)
minimising

    Σ_j Σ_i [(y_ij − Y(x_ij))² + (z_ij − Z(x_ij))²] / N_j  +  λ ∫ (Y''(x)² + Z''(x)²) dx.

The factor 1/N_j weights every demonstration equally, however many samples it has. The
path is (x, Y(x), Z(x)); x is the independent variable, so every demonstration must move
monotonically in x (:func:`fit_paper_spline`).

General form, for paths that turn back (and for any per-sample quantity: d = 3 for
positions, 1 for the gripper aperture, 4 for quaternion components, ...): over a normalised
time s ∈ [0, 1] (:func:`normalised_time`) find P: [0, 1] → R^d minimising

    Σ_j Σ_i ‖p_ij − P(s_ij)‖² / N_j  +  λ ∫ ‖P''(s)‖² ds                  (:func:`fit_smoothing_spline`).

Implementation (an O'Sullivan penalised spline; Wand & Ormerod, "On semiparametric
regression with O'Sullivan penalized splines", Aust. N. Z. J. Stat. 50(2), 2008):

- P is a cubic B-spline (``scipy.interpolate.BSpline``) with interior knots at the unique
  sample sites (and at the constraint sites), or at up to ``MAX_INTERIOR_KNOTS`` of them
  spread evenly through the sorted unique sites when there are more.
- The roughness penalty Ω_kl = ∫ B_k''(s) B_l''(s) ds is computed exactly, by 2-point
  Gauss–Legendre quadrature on every knot interval. With knots at all unique sites the
  minimiser over all twice-differentiable functions (the natural cubic smoothing spline;
  Reinsch, "Smoothing by spline functions", Numer. Math. 10, 1967) lies in the spline
  space, so the fit *is* the smoothing spline; with fewer knots it is the smoothing spline
  up to that knot resolution.
- The penalised weighted least squares (Bᵀ W B + λ Ω) c = Bᵀ W y is solved for all d
  components at once, in a basis that keeps it well conditioned (:func:`_conditioned_basis`).
  Where sample sites nearly coincide, and above all where one lies within δ ≪ the knot
  spacing of an end of the domain, B-splines bend on a span of width δ; their penalty grows
  as 1/δ³ and mixes with that of their neighbours, and the normal equations become singular
  in double precision (at δ = 1e-6 of the domain fits were off by 2–5 % of the data range, and
  GCV chose λ 500× too small). The basis used instead is hierarchical: the B-splines of
  the well-spaced knots, then per finer level of knots a complement, each level bending on
  its own length scale; the spline space, and so the fit, is the same. Its first two vectors
  span the straight lines (the null space of Ω), so the penalty vanishes on lines exactly
  and λ → ∞ tends to the weighted least-squares line without round-off.
- λ is chosen, unless given, by generalised cross-validation (Craven & Wahba, "Smoothing
  noisy data with spline functions", Numer. Math. 31, 1979):
  GCV(λ) = n · RSS_w / (n − tr H)², n the number of samples, RSS_w the weighted residual
  sum of squares summed over the d components and H the hat matrix (fitted values = H y).
  GCV is evaluated on a grid of log λ and refined by bounded scalar minimisation on log λ.
- Point constraints P(s_k) = p_k are equality constraints solved through the KKT system.
- Distance constraints ‖P(s_k) − centre_k‖ ≤ radius_k (how the execution stage keeps the
  path inside the trajectory bundle and away from singularities) make the fit a convex
  second-order cone program: the penalised least squares above (a convex quadratic in the
  B-spline coefficients) with one cone per constraint. It is solved exactly, in two steps.
  The fit with values X fixed at the m constrained sites is linear in X and costs
  tr((X − X₀)ᵀ Σ⁻¹ (X − X₀)) more than the fit without them (X₀ its values there, Σ an m × m
  Schur complement of the KKT system), so the whole problem is the nearest point X to X₀ in
  the metric Σ⁻¹ within a product of balls: m·d unknowns. Clarabel, an interior-point conic
  solver, solves that small problem; Newton's method on its KKT conditions then refines the
  answer to round-off and certifies it (multipliers ≥ 0 on the spheres, the others inside);
  the fit is finally solved with the active ones as point constraints. The projection
  heuristic used before (pin each violated constraint to the radial projection of the
  unconstrained point) was not optimal: on a learned pick-and-place path with 8 balls of
  1 mm clustered along it, centres 3 mm off and scattered by 0.5–1 mm, its path lay 1.6–1.9
  mm from the optimum and raised the cost over the unconstrained fit 3× as much.

Cost: a fit with q ≤ ``MAX_INTERIOR_KNOTS`` + 4 coefficients and m constraints solves dense
(q + m) × (q + m) systems, O(q³): about 5 ms at a given λ with q ≈ 130 (7 ms with 8 distance
constraints), and ~35 solves for the GCV search (about 35 ms), with one BLAS thread.
"""

from __future__ import annotations

import bisect
import math
import warnings
from collections.abc import Sequence
from dataclasses import dataclass
from typing import NamedTuple

import numpy as np
import scipy.linalg
import scipy.sparse
from scipy.interpolate import BSpline
from scipy.optimize import minimize_scalar

from ..errors import PrvdError

DEGREE = 3  # cubic: the minimiser of the ∫ f''² penalty is a cubic spline (Reinsch 1967)
MAX_INTERIOR_KNOTS = 120  # knot resolution cap; cost is O(knots³) per λ
MIN_SAMPLES = 4
CONSTRAINT_TOL = 1e-9  # in the units of the values ([m] for positions)
# 2-point Gauss–Legendre integrates polynomials of degree ≤ 3 exactly (Abramowitz & Stegun
# 25.4.29); B'' of a cubic B-spline is linear on each knot interval, so B_k'' B_l'' is quadratic.
_GL_NODES, _GL_WEIGHTS = np.polynomial.legendre.leggauss(2)
# GCV search over log10(λ / λ_ref), λ_ref = tr(Bᵀ W B) / tr(Ω) (R's smooth.spline ratio, over
# the B-splines of the well-spaced knots, level 0 of :func:`_conditioned_basis`). The
# equivalent-kernel bandwidth of a smoothing spline scales as λ^(1/4), and at λ_ref it is about
# one knot spacing; so the search runs from 10^-3 λ_ref (a fifth of a spacing: interpolation
# to knot resolution) to 10^2 (knot intervals)^4 λ_ref (three domains wide: a straight line).
# Smaller λ is excluded because GCV tends to a finite, often spuriously low, limit as λ → 0.
GCV_LOG10_LOW = -3.0
GCV_LOG10_HIGH_ABOVE_INTERVALS4 = 2.0
GCV_GRID_STEP = 0.5
_GCV_UNDEFINED = 1e300  # stands in for GCV = ∞ (n = tr H) inside the scalar minimiser
# Knots whose 2-spans t_{j+2} − t_j are at least this many mean knot intervals make the coarsest
# level of the conditioned basis. Measured against a 60-digit Reinsch solve (80 random sets of
# 20–115 samples, with sites down to 1e-9 from an end or in clusters): 0.1 leaves the worst
# error at 8e-11 of the data range, 0.25 at 3e-11, 0.5 and 1.0 at 6e-12.
KNOT_SPACING_RATIO = 0.5
_KNOT_MERGE = 1e-9  # knots closer than this fraction of the domain are merged
_DOMAIN_SLACK = 1e-9  # sites this fraction of the domain outside it are clipped, not refused
# Distance constraints (:func:`_nearest_in_balls`), in the unitless u = (X − centre) / radius.
# Clarabel runs to 1e-10 (its defaults are 1e-8); a ball within 1e-5 of its sphere then
# starts in the active set (an optimality gap ε leaves u uncertain by ~√ε). Newton meets the
# KKT conditions to 1e-12, or to its round-off floor ε cond(I + Σ diag μ) where multipliers
# are huge (balls far off the path at nearly coincident sites), accepted up to 1e-6 (1 nm on
# a 1 mm radius); it converges quadratically, so 50 steps is a generous cap.
_BALL_CLARABEL_TOL = 1e-10
_BALL_ACTIVE_TOL = 1e-5
_BALL_KKT_TOL = 1e-12
_BALL_FLOOR_TOL = 1e-6
_BALL_NEWTON_STEPS = 50


class SplineError(PrvdError):
    """Bad input to, or an impossible request of, the smoothing spline."""


@dataclass(frozen=True)
class SmoothingSpline:
    """A fitted vector smoothing spline P(s) ∈ R^d.

    Attributes:
        spline: Cubic, vector-valued ``BSpline``; ``spline.c`` has shape (n_coef, d).
        lam: The smoothing parameter λ. It weighs ∫ ‖P''‖² ds, in value² / (units of s)³,
            against the data term, in value², so its unit is (units of s)³: unitless over
            normalised time, [m³] over x for eq. 1.
        gcv: GCV score n · RSS_w / (n − tr H)² of this fit, in value² (weighted by 1/N_j).
        domain: (start, end) of s; the spline is only evaluated inside it.
        effective_dof: tr H, the effective number of parameters of each component.
        active_distance_constraints: Indices (into ``distance_constraints``) of the distance
            constraints that ended on their sphere.
    """

    spline: BSpline
    lam: float
    gcv: float
    domain: tuple[float, float]
    effective_dof: float
    active_distance_constraints: tuple[int, ...] = ()

    @property
    def dim(self) -> int:
        """d, the number of components."""
        return int(self.spline.c.shape[1])

    def __call__(self, s: np.ndarray | float) -> np.ndarray:
        """P(s).

        Args:
            s: Parameter values inside ``domain``, any shape.

        Returns:
            Array of shape ``s.shape + (d,)``.

        Raises:
            SplineError: If s is not finite or lies outside ``domain``.
        """
        return self.derivative(s, order=0)

    def derivative(self, s: np.ndarray | float, order: int = 1) -> np.ndarray:
        """The ``order``-th derivative dᵒP/dsᵒ at s.

        Args:
            s: Parameter values inside ``domain``, any shape.
            order: 0 (the value) to 3 (the cubic's piecewise-constant third derivative).

        Returns:
            Array of shape ``s.shape + (d,)``, in value / (units of s)^order.

        Raises:
            SplineError: If s is not finite or outside ``domain``, or order is not 0..3.
        """
        if isinstance(order, bool) or not isinstance(order, (int, np.integer)) or not (0 <= order <= DEGREE):
            raise SplineError(f"derivative order must be an integer 0..{DEGREE}, got {order!r}")
        s = _inside_domain(np.asarray(s, dtype=float), self.domain, "s")
        spline = self.spline if order == 0 else self.spline.derivative(int(order))
        return spline(s)


def normalised_time(t: np.ndarray) -> np.ndarray:
    """Map sample times to s = (t − t0) / (t_end − t0) ∈ [0, 1], the general form's parameter.

    Args:
        t: (N,) non-decreasing sample times in [s], N ≥ 2, t_end > t0.

    Returns:
        (N,) normalised time, 0 at the first sample and 1 at the last (unitless).

    Raises:
        SplineError: If t is not a finite, non-decreasing 1-D array spanning a positive time.
    """
    t = np.asarray(t, dtype=float)
    if t.ndim != 1 or t.size < 2:
        raise SplineError(f"times must be a 1-D array of at least 2 samples, got shape {t.shape}")
    if not np.all(np.isfinite(t)):
        raise SplineError(f"times must be finite; index {int(np.argmin(np.isfinite(t)))} is not")
    back = np.nonzero(np.diff(t) < 0)[0]
    if back.size:
        i = int(back[0]) + 1
        raise SplineError(
            f"times must be non-decreasing; t[{i}] = {t[i]:.6g} s < t[{i - 1}] = {t[i - 1]:.6g} s"
        )
    if not t[-1] > t[0]:
        raise SplineError(f"times span no time (all {t[0]:.6g} s); need t_end > t0")
    return (t - t[0]) / (t[-1] - t[0])


def fit_smoothing_spline(
    demos: Sequence[tuple[np.ndarray, np.ndarray]],
    lam: float | None = None,
    *,
    n_knots: int | None = None,
    point_constraints: Sequence[tuple[float, np.ndarray]] = (),
    distance_constraints: Sequence[tuple[float, np.ndarray, float]] = (),
    domain: tuple[float, float] | None = None,
) -> SmoothingSpline:
    """Fit the general-form vector smoothing spline (module doc) to several demonstrations.

    Args:
        demos: Per demonstration j a pair (s (N_j,), values (N_j, d)); s is the parameter
            (normalised time, or x for eq. 1), values in their own units ([m] for positions).
            Every demonstration has the same d; together at least 4 samples at 2 or more
            distinct sites. Each sample is weighted 1 / N_j.
        lam: Smoothing parameter λ > 0 (units in :class:`SmoothingSpline`); None chooses it
            by GCV.
        n_knots: Number of interior knots taken from the unique sample sites (default: all
            of them, up to ``MAX_INTERIOR_KNOTS``; more than there are unique sites means all).
        point_constraints: Pairs (s_k, p_k (d,)) with P(s_k) = p_k exactly (to
            ``CONSTRAINT_TOL``), at distinct sites inside the domain.
        distance_constraints: Triples (s_k, centre_k (d,), radius_k > 0) with
            ‖P(s_k) − centre_k‖ ≤ radius_k (centre and radius in the units of the values),
            at distinct sites inside the domain; the fit is the exact optimum under them.
        domain: (start, end) of s; default the range of the samples. Samples and
            constraint sites must lie inside it.

    Returns:
        The fit. λ is chosen by GCV with the point constraints in force; ``gcv`` and
        ``effective_dof`` are those of the returned fit, distance constraints included.

    Raises:
        SplineError: On malformed input (shapes, non-finite values, too few samples, sites
            outside the domain, bad constraints), constraints that cannot be met together,
            or distance constraints the conic solver fails on.
    """
    sites, values, weights = _stack_demos(demos)
    d = values.shape[1]
    a, b = _domain(domain, sites)
    sites = _inside_domain(sites, (a, b), "sample s")
    points = _point_constraints(point_constraints, d, (a, b))
    spheres, pinned = _distance_constraints(distance_constraints, d, (a, b), points)
    if lam is not None:
        if (
            isinstance(lam, bool)
            or not isinstance(lam, (int, float, np.integer, np.floating))
            or not (math.isfinite(lam) and lam > 0)
        ):
            raise SplineError(f"lam must be a finite number > 0 (or None for GCV), got {lam!r}")
        lam = float(lam)
    if n_knots is not None and (
        isinstance(n_knots, bool) or not isinstance(n_knots, (int, np.integer)) or n_knots < 0
    ):
        raise SplineError(f"n_knots must be an integer ≥ 0 (or None), got {n_knots!r}")

    extra = [s for s, _ in points] + [s for s, _, _ in spheres]
    knots = _knot_vector(np.unique(sites), a, b, n_knots, np.array(extra, dtype=float))
    problem = _PenalisedLSQ(knots, sites, values, weights)

    point_rows = problem.rows([s for s, _ in points])
    point_targets = np.array([p for _, p in points], dtype=float).reshape(len(points), d)
    if lam is None:
        lam = problem.choose_lam(point_rows, point_targets)

    fit = problem.solve(lam, point_rows, point_targets)
    sphere_rows = problem.rows([s for s, _, _ in spheres])
    free = [k for k in range(len(spheres)) if k not in pinned]
    active: list[int] = []
    if free:
        centres = np.array([spheres[k][1] for k in free])
        radii = np.array([spheres[k][2] for k in free])
        at = sphere_rows[free] @ fit.coef  # P(s_k) of the fit without distance constraints
        if np.any(np.linalg.norm(at - centres, axis=1) > radii + CONSTRAINT_TOL):
            conditional = problem.conditional(lam, point_rows, sphere_rows[free])
            target, on_sphere = _nearest_in_balls(conditional, at, centres, radii)
            active = [free[i] for i in np.flatnonzero(on_sphere)]
            rows = np.vstack([point_rows, sphere_rows[active]])
            targets = np.vstack([point_targets, target[on_sphere]])
            fit = problem.solve(lam, rows, targets)

    _check_constraints(fit.coef, point_rows, point_targets, sphere_rows, spheres, pinned)
    return SmoothingSpline(
        spline=BSpline(knots, fit.coef, DEGREE),
        lam=float(lam),
        gcv=float(fit.gcv),
        domain=(a, b),
        effective_dof=float(fit.trace),
        active_distance_constraints=tuple(active),
    )


def fit_paper_spline(demos: Sequence[np.ndarray], lam: float | None = None, **kw) -> SmoothingSpline:
    """Fit eq. 1: Y(x), Z(x) from demonstrations that move monotonically in x.

    Args:
        demos: Per demonstration an (N_j, 3) array of (x, y, z) in [m] in the robot frame.
            Each demonstration's x must be strictly monotonic, and all in the same direction
            (all increasing or all decreasing).
        lam: Smoothing parameter λ > 0 in [m³]; None chooses it by GCV.
        **kw: Passed to :func:`fit_smoothing_spline` (``n_knots``, ``point_constraints``,
            ``distance_constraints``, ``domain``), all in terms of x and (Y, Z).

    Returns:
        A spline over x with d = 2, P(x) = (Y(x), Z(x)); the path is (x, Y(x), Z(x)). Its
        domain is the x range the demonstrations cover together (smallest to largest x over
        all samples), unless ``domain`` is given.

    Raises:
        SplineError: If a demonstration is not an (N_j, 3) finite array, its x turns back or
            repeats (the message names the demo and the sample; such paths need the general
            form over normalised time), or the demonstrations run in opposite directions.
    """
    if isinstance(demos, np.ndarray):
        raise SplineError("demos must be a sequence of (N_j, 3) arrays, one per demonstration, not one array")
    arrays: list[np.ndarray] = []
    direction = 0
    first = -1
    for j, demo in enumerate(demos):
        xyz = np.asarray(demo, dtype=float)
        if xyz.ndim != 2 or xyz.shape[1] != 3 or xyz.shape[0] < 2:
            raise SplineError(
                f"demo {j}: expected an (N_j, 3) array of (x, y, z) in [m] with N_j ≥ 2, "
                f"got shape {xyz.shape}"
            )
        _require_finite(xyz, f"demo {j}")
        dx = np.diff(xyz[:, 0])
        sign = int(np.sign(dx[0]))
        bad = np.nonzero(dx * sign <= 0)[0] if sign else np.array([0])
        if bad.size:
            i = int(bad[0]) + 1
            how = "repeats" if dx[i - 1] == 0 else "turns back"
            raise SplineError(
                f"demo {j}: x is not strictly monotonic, it {how} at index {i} "
                f"(x = {xyz[i, 0]:.6g} m after {xyz[i - 1, 0]:.6g} m); eq. 1 uses x as the independent "
                "variable, so fit a path that turns back with the general form, "
                "fit_smoothing_spline over normalised_time(t)"
            )
        if direction == 0:
            direction, first = sign, j
        elif sign != direction:
            word = {1: "increasing", -1: "decreasing"}
            raise SplineError(
                f"demo {j}: x is {word[sign]} but demo {first}'s is {word[direction]}; "
                "all demonstrations must run the same way in x"
            )
        arrays.append(xyz)
    if not arrays:
        raise SplineError("no demonstrations given")
    if "domain" not in kw or kw["domain"] is None:
        every_x = np.concatenate([xyz[:, 0] for xyz in arrays])
        kw["domain"] = (float(every_x.min()), float(every_x.max()))
    return fit_smoothing_spline([(xyz[:, 0], xyz[:, 1:]) for xyz in arrays], lam, **kw)


# --- the penalised least squares ------------------------------------------------------


class _Fit(NamedTuple):
    coef: np.ndarray  # (n_coef, d) B-spline coefficients
    trace: float  # tr H
    gcv: float


class _PenalisedLSQ:
    """(Bᵀ W B + λ Ω) c = Bᵀ W y with equality constraints, in a well-conditioned basis.

    Coefficients are c = T Q a: T maps the hierarchical basis of :func:`_conditioned_basis`
    to B-spline coefficients, and Q is orthogonal with Q[:, :2] spanning the straight lines
    (constant 1 and the Greville abscissae of the coarsest level reproduce 1 and s exactly),
    so the transformed penalty is set to exactly zero on those two.
    """

    def __init__(self, knots: np.ndarray, sites: np.ndarray, values: np.ndarray, weights: np.ndarray):
        self.knots = knots
        self.values = values
        self.weights = weights
        self.n = len(sites)
        basis = _conditioned_basis(knots)
        self.Q, _ = np.linalg.qr(basis.lines, mode="complete")
        self.G = basis.T @ self.Q  # B-spline coefficients c = G a
        self.design = BSpline.design_matrix(sites, knots, DEGREE).tocsr()
        bwb = (self.design.T @ self.design.multiply(weights[:, None])).toarray()
        self.gram = self.G.T @ bwb @ self.G
        self.gram = (self.gram + self.gram.T) / 2.0
        self.rhs = self.G.T @ np.asarray(self.design.T @ (weights[:, None] * values))
        omega_z = _roughness_matrix(knots, basis)
        omega = self.Q.T @ omega_z @ self.Q
        self.penalty = np.zeros_like(omega)
        self.penalty[2:, 2:] = (omega[2:, 2:] + omega[2:, 2:].T) / 2.0
        # λ_ref from the well-spaced knots alone: the stiff functions of near-coincident knots
        # would otherwise dominate tr Ω and shift the whole GCV search to tiny λ.
        k = len(basis.members[0])
        E = basis.T[:, :k]
        self.lam_ref = float(np.trace(E.T @ bwb @ E) / np.trace(omega_z[:k, :k]))
        self.intervals = k - DEGREE

    def rows(self, sites: Sequence[float]) -> np.ndarray:
        """Evaluation rows B(s_k) (k, n_coef) in the original B-spline basis."""
        if len(sites) == 0:
            return np.zeros((0, len(self.knots) - DEGREE - 1))
        return BSpline.design_matrix(np.asarray(sites, dtype=float), self.knots, DEGREE).toarray()

    def solve(self, lam: float, rows: np.ndarray, targets: np.ndarray) -> _Fit:
        """The fit at λ with B(s_k) c = targets_k, its tr H and GCV score."""
        n_coef, m, d = self.gram.shape[0], rows.shape[0], self.values.shape[1]
        # The gram columns give tr H = tr(M Bᵀ W B), M the top-left block of the KKT inverse.
        top = np.hstack([self.rhs, self.gram])
        x = self._kkt(lam, rows, top, np.hstack([targets, np.zeros((m, n_coef))]))
        coef = self.G @ x[:, :d]
        trace = float(np.trace(x[:, d:]))
        resid = self.values - self.design @ coef
        rss = float(np.sum(self.weights[:, None] * resid**2))
        dof_left = self.n - trace
        gcv = self.n * rss / dof_left**2 if dof_left > 1e-8 * self.n else math.inf
        return _Fit(coef, trace, gcv)

    def conditional(self, lam: float, rows: np.ndarray, extra_rows: np.ndarray) -> np.ndarray:
        """Σ = E (M − M Cᵀ (C M Cᵀ)⁻¹ C M) Eᵀ, M = (Bᵀ W B + λ Ω)⁻¹, C = ``rows``, E = ``extra_rows``.

        The fit at λ with B(s_k) c = targets_k (``rows``) and, in addition, values X at the
        sites of ``extra_rows`` differs from the fit without them by a linear map of X − X₀ (X₀
        its values there) and costs tr((X − X₀)ᵀ Σ⁻¹ (X − X₀)) more in the penalised least
        squares of eq. 1 (so Σ⁻¹ is in weight units, (m, m) for m extra rows).
        """
        E = extra_rows @ self.G
        x = self._kkt(lam, rows, E.T, np.zeros((rows.shape[0], E.shape[0])))
        sigma = E @ x
        return (sigma + sigma.T) / 2.0

    def _kkt(self, lam: float, rows: np.ndarray, top: np.ndarray, bottom: np.ndarray) -> np.ndarray:
        """x of [A Cᵀ; C 0] [x; ν] = [top; bottom], A = Bᵀ W B + λ Ω and C = ``rows``, in the basis."""
        n_coef, m = self.gram.shape[0], rows.shape[0]
        A = self.gram + lam * self.penalty
        C = rows @ self.G
        K = np.block([[A, C.T], [C, np.zeros((m, m))]]) if m else A
        rhs = np.vstack([top, bottom])
        # Symmetric equilibration: unit diagonal for the coefficients (λ Ω and Bᵀ W B can differ
        # by many orders of magnitude), unit largest entry for each constraint row.
        scale = np.empty(n_coef + m)
        scale[:n_coef] = 1.0 / np.sqrt(np.maximum(np.diag(A), np.finfo(float).tiny))
        if m:
            row_max = np.abs(C * scale[None, :n_coef]).max(axis=1)
            scale[n_coef:] = 1.0 / np.maximum(row_max, np.finfo(float).tiny)
        with warnings.catch_warnings():
            warnings.simplefilter("ignore", scipy.linalg.LinAlgWarning)
            try:
                z = scipy.linalg.solve(
                    K * scale[:, None] * scale[None, :], rhs * scale[:, None], assume_a="sym"
                )
            except (np.linalg.LinAlgError, ValueError) as e:
                raise SplineError(f"the penalised least squares at λ = {lam:.3g} is singular ({e})") from e
        x = z[:n_coef] * scale[:n_coef, None]
        if not np.all(np.isfinite(x)):
            raise SplineError(f"the penalised least squares at λ = {lam:.3g} has no finite solution")
        return x

    def choose_lam(self, rows: np.ndarray, targets: np.ndarray) -> float:
        """The λ minimising GCV: a grid on log10(λ/λ_ref), then bounded refinement."""

        def score(p: float) -> float:
            g = self.solve(self.lam_ref * 10.0**p, rows, targets).gcv
            return g if math.isfinite(g) else _GCV_UNDEFINED

        intervals = self.intervals
        lo, hi = GCV_LOG10_LOW, 4.0 * math.log10(intervals) + GCV_LOG10_HIGH_ABOVE_INTERVALS4
        grid = np.arange(lo, hi + GCV_GRID_STEP / 2, GCV_GRID_STEP)
        scores = np.array([score(p) for p in grid])
        if not np.any(scores < _GCV_UNDEFINED):
            raise SplineError("GCV is undefined for every λ (the fit interpolates every sample); give lam")
        i = int(np.argmin(scores))
        bounds = (grid[max(i - 1, 0)], grid[min(i + 1, len(grid) - 1)])
        best = float(grid[i])
        if bounds[1] > bounds[0]:
            res = minimize_scalar(score, bounds=bounds, method="bounded", options={"xatol": 1e-4})
            if res.success and res.fun <= scores[i]:
                best = float(res.x)
        return self.lam_ref * 10.0**best


# --- distance constraints ---------------------------------------------------------------


def _nearest_in_balls(
    sigma: np.ndarray, free: np.ndarray, centres: np.ndarray, radii: np.ndarray
) -> tuple[np.ndarray, np.ndarray]:
    """argmin over X of tr((X − X₀)ᵀ Σ⁻¹ (X − X₀)) subject to ‖X_k − centre_k‖ ≤ radius_k.

    This is the whole distance-constrained fit (the penalised least squares of eq. 1 restricted
    to the m constrained values X, :meth:`_PenalisedLSQ.conditional`): a convex quadratic over a
    product of balls, a second-order cone program in m·d unknowns. In u_k = (X_k − centre_k) /
    radius_k and Σ̂ = R⁻¹ Σ R⁻¹ = L Lᵀ (Cholesky), u = u₀ + L y, it reads min ‖y‖² subject to
    ‖u_k‖ ≤ 1, with no inverse of Σ (which is nearly singular for close sites). Clarabel (an
    interior-point conic solver; Goulart & Chen, arXiv:2405.12762, 2024) finds the active set
    and multipliers; Newton's method on the KKT conditions, (I + Σ̂ diag μ) u = u₀ with ‖u_k‖ = 1
    where μ_k > 0, then solves them to round-off, and the result is accepted when they hold:
    every μ_k ≥ 0, the others inside their ball (else Clarabel's answer, to its 1e-10).

    Args:
        sigma: (m, m) Σ, symmetric positive definite, in 1 / weight units.
        free: (m, d) X₀, the values without the distance constraints.
        centres: (m, d) ball centres, in the units of the values.
        radii: (m,) radii > 0, same units.

    Returns:
        X (m, d), and which of the m lie on their sphere (on those X_k is exactly on it).

    Raises:
        SplineError: If Σ is not positive definite or Clarabel fails.
    """
    import clarabel

    m, d = free.shape
    u0 = (free - centres) / radii[:, None]
    sigma_hat = sigma / np.outer(radii, radii)
    sigma_hat /= np.trace(sigma_hat) / m  # O(1) numbers; rescales μ and y only
    try:
        L = np.linalg.cholesky(sigma_hat)
    except np.linalg.LinAlgError:
        raise SplineError(
            "distance constraints: the path's values at their sites are not independent "
            "(sites too close together, or to a point constraint)"
        ) from None
    # Solved for y / s, s the farthest ball's ‖u₀‖, so that b is O(1) even when the balls lie
    # many radii off the path. Cone k is (1, u_k) / s = b − A y / s: row k (d + 1) is the
    # constant 1 / s, the next d rows u_k / s.
    scale = max(1.0, float(np.linalg.norm(u0, axis=1).max()))
    A = np.zeros((m, d + 1, m * d))
    A[:, 1:, :] = -np.kron(L, np.eye(d)).reshape(m, d, m * d)
    b = np.concatenate([np.ones((m, 1)), u0], axis=1).ravel() / scale
    settings = clarabel.DefaultSettings()
    settings.verbose = False
    settings.tol_gap_abs = settings.tol_gap_rel = settings.tol_feas = _BALL_CLARABEL_TOL
    solver = clarabel.DefaultSolver(
        scipy.sparse.identity(m * d, format="csc") * 2.0,
        np.zeros(m * d),
        scipy.sparse.csc_matrix(A.reshape(m * (d + 1), m * d)),
        b,
        [clarabel.SecondOrderConeT(d + 1)] * m,
        settings,
    )
    solution = solver.solve()
    # Solved, or AlmostSolved (reduced tolerances): either way the KKT check below decides.
    if solution.status not in (clarabel.SolverStatus.Solved, clarabel.SolverStatus.AlmostSolved):
        # The problem is always feasible (u = 0), so this is round-off: Σ nearly singular.
        raise SplineError(
            f"distance constraints: the conic solver (Clarabel) stopped with {solution.status}; "
            "the constrained sites are too close together for how far apart their balls are"
        )
    u = u0 + scale * (L @ np.asarray(solution.x, dtype=float).reshape(m, d))
    # The cone's dual is (2 μ_k, −2 μ_k u_k) / s for the Lagrangian ‖y‖² + Σ μ_k (‖u_k‖² − 1).
    mu = np.maximum(np.asarray(solution.z, dtype=float).reshape(m, d + 1)[:, 0] * scale / 2.0, 0.0)
    active = np.linalg.norm(u, axis=1) > 1.0 - _BALL_ACTIVE_TOL
    for _ in range(2 * m + 2):
        u, mu, converged = _polish_in_balls(sigma_hat, u0, mu, active)
        if not converged:
            break
        norms = np.linalg.norm(u, axis=1)
        negative = np.flatnonzero(active & (mu < -_BALL_KKT_TOL * max(1.0, float(np.abs(mu).max()))))
        outside = np.flatnonzero(~active & (norms > 1.0 + _BALL_KKT_TOL))
        if negative.size:
            active[negative[np.argmin(mu[negative])]] = False
            mu[~active] = 0.0
        elif outside.size:
            active[outside[np.argmax(norms[outside])]] = True
        else:
            u[active] /= norms[active, None]
            return centres + radii[:, None] * u, active
    # Newton could not refine it (multipliers so large that round-off swamps the KKT check:
    # balls far off the path at nearly coincident sites). Clarabel's own answer, to its
    # tolerance, brought into the balls, is the best available.
    u = u0 + scale * (L @ np.asarray(solution.x, dtype=float).reshape(m, d))
    norms = np.linalg.norm(u, axis=1)
    on_sphere = norms > 1.0 - _BALL_ACTIVE_TOL
    u[on_sphere] /= norms[on_sphere, None]
    return centres + radii[:, None] * u, on_sphere


def _polish_in_balls(
    sigma: np.ndarray, u0: np.ndarray, mu: np.ndarray, active: np.ndarray
) -> tuple[np.ndarray, np.ndarray, bool]:
    """Newton on φ_k(μ) = 1 − 1/‖u_k(μ)‖ = 0 for the active k, u(μ) = (I + Σ diag μ)⁻¹ u₀.

    φ is nearly linear in μ (exactly, for one ball: Moré & Sorensen, "Computing a trust region
    step", SIAM J. Sci. Stat. Comput. 4(3), 1983). With N = (I + Σ diag μ)⁻¹ Σ, symmetric,
    ∂u_k/∂μ_j = −N_kj u_j and ∂φ_k/∂μ_j = −N_kj (u_k · u_j) / ‖u_k‖³. For μ ≥ 0 the
    eigenvalues of I + Σ diag μ are ≥ 1 (it is similar to I + √D Σ √D), so the solves are
    well conditioned however close to singular Σ is. μ may go negative on the way; the caller
    then drops that ball. Returns u (m, d), μ (m,), 0 where inactive, and whether every
    active ‖u_k‖ = 1 to _BALL_KKT_TOL (or to _BALL_FLOOR_TOL, where round-off stops Newton).
    """
    mu = np.where(active, mu, 0.0)
    idx = np.flatnonzero(active)

    def at(mu: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        system = np.eye(len(mu)) + sigma * mu[None, :]
        u = np.linalg.solve(system, u0)
        return system, u, 1.0 - 1.0 / np.linalg.norm(u[idx], axis=1)

    system, u, phi = at(mu)
    for _ in range(_BALL_NEWTON_STEPS):
        size = float(np.abs(phi).max()) if idx.size else 0.0
        # u is accurate to ~ε · cond(I + Σ diag μ) ≤ ε (1 + ‖Σ‖ max μ): the reachable ‖u_k‖ − 1.
        floor = 100.0 * np.finfo(float).eps * (1.0 + np.abs(sigma).sum(axis=1).max() * np.abs(mu).max())
        if size <= max(_BALL_KKT_TOL, floor):
            return u, mu, floor <= _BALL_FLOOR_TOL
        norms = np.linalg.norm(u[idx], axis=1)
        N = np.linalg.solve(system, sigma)
        J = -N[np.ix_(idx, idx)] * (u[idx] @ u[idx].T) / norms[:, None] ** 3
        step = np.linalg.lstsq(J, phi, rcond=None)[0]
        for _ in range(30):  # damped: halve the step until max |φ| decreases
            trial = mu.copy()
            trial[idx] -= step
            system_t, u_t, phi_t = at(trial)
            if np.abs(phi_t).max() < size:
                break
            step /= 2.0
        else:  # no decrease along Newton's direction: round-off, if it is small enough
            return u, mu, size <= max(_BALL_KKT_TOL, 10.0 * floor) and floor <= _BALL_FLOOR_TOL
        mu, system, u, phi = trial, system_t, u_t, phi_t
    return u, mu, False


class _Basis(NamedTuple):
    """Basis functions φ_k = Σ_i T_ik B_i (B the B-splines on the fit's knots), in blocks.

    Block l holds B-splines of the knot vector ``levels[l]`` (indices ``members[l]``), a
    subset of the fit's knots; T's columns are block after block.
    """

    T: np.ndarray  # (n_coef, n_coef)
    levels: tuple[np.ndarray, ...]
    members: tuple[np.ndarray, ...]

    @property
    def lines(self) -> np.ndarray:
        """(n_coef, 2) basis coordinates of the constant 1 and the line s − mean (block 0)."""
        coarse = self.levels[0]
        n0 = len(coarse) - DEGREE - 1
        greville = np.array([coarse[i + 1 : i + 1 + DEGREE].mean() for i in range(n0)])
        lines = np.zeros((self.T.shape[1], 2))
        lines[:n0, 0] = 1.0
        lines[:n0, 1] = greville - greville.mean()
        return lines


def _conditioned_basis(knots: np.ndarray) -> _Basis:
    """A basis of the spline space on ``knots`` whose penalised Gram matrix is well conditioned.

    Where knots nearly coincide (two consecutive knot intervals together, or one interval
    next to a clamped end, as short as δ) some B-splines bend sharply on that tiny span:
    their penalty is ~ 1/δ³ and mixes with their smooth neighbours', so no diagonal scaling
    makes the normal equations solvable. The same space has a hierarchical basis: the
    B-splines of the knots whose 2-spans are at least ``KNOT_SPACING_RATIO`` mean intervals,
    then, level by level with the minimum 2-span 10× smaller, as many B-splines of the finer
    knot vector as knots were added (those farthest from the coarser space: column-pivoted
    QR of its orthogonal complement). Each level's functions bend on their own scale, nearly
    decoupled from the others', so a diagonal scaling equilibrates them. Coarse B-splines
    are expressed on the full knots by Boehm's knot insertion (nonnegative weights).
    """
    a, b = float(knots[0]), float(knots[-1])
    interior = [float(u) for u in knots[DEGREE + 1 : -DEGREE - 1]]
    min_span = KNOT_SPACING_RATIO * (b - a) / (len(interior) + 1)
    kept: list[float] = []
    levels: list[np.ndarray] = []
    members: list[np.ndarray] = []
    columns: list[np.ndarray] = []
    while True:
        for u in interior:
            i = bisect.bisect_left(kept, u)
            if (i == len(kept) or kept[i] != u) and _fits(kept, i, u, a, b, min_span):
                kept.insert(i, u)
        finer = np.concatenate([np.full(DEGREE + 1, a), kept, np.full(DEGREE + 1, b)])
        to_full = _insertion_matrix(finer, knots)
        if not levels:
            chosen = np.arange(to_full.shape[1])
        else:
            coarser = _insertion_matrix(levels[-1], finer)
            complement = scipy.linalg.null_space(coarser.T)
            pivots = scipy.linalg.qr(complement.T, mode="r", pivoting=True)[1]
            chosen = np.sort(pivots[: complement.shape[1]])
        levels.append(finer)
        members.append(chosen)
        columns.append(to_full[:, chosen])
        if len(kept) == len(interior):
            break
        min_span /= 10.0
        if min_span < _KNOT_MERGE * (b - a):
            min_span = 0.0
    return _Basis(np.hstack(columns), tuple(levels), tuple(members))


def _fits(kept: list[float], i: int, u: float, a: float, b: float, min_span: float) -> bool:
    """Whether knot u, inserted at kept[i], leaves every nonzero 2-span t_{j+2} − t_j ≥ min_span.

    Only the three 2-spans that u starts, ends or lies inside change; the clamped ends count
    as a knot of multiplicity 4, so next to them the single interval is a 2-span.
    """
    before = kept[max(i - 2, 0) : i]
    after = kept[i : i + 2]
    left = [a] * (2 - len(before)) + before  # the two knots before u
    right = after + [b] * (2 - len(after))  # the two knots after u
    spans = (u - left[0], right[0] - left[1], right[1] - u)
    return all(span >= min_span for span in spans if span > 0)


def _insertion_matrix(coarse: np.ndarray, fine: np.ndarray) -> np.ndarray:
    """E with BSpline(fine, E c) = BSpline(coarse, c), ``coarse`` a subset of ``fine``.

    Boehm's knot insertion ("Inserting new knots into B-spline curves", Computer-Aided Design
    12(4), 1980), one knot at a time: every new coefficient is a convex combination of two old.
    """
    E = np.eye(len(coarse) - DEGREE - 1)
    t = np.asarray(coarse, dtype=float)
    missing = list(fine)
    for u in coarse:
        missing.remove(u)
    for u in missing:
        mu = int(np.searchsorted(t, u, side="right")) - 1  # t[mu] ≤ u < t[mu + 1]
        new = np.empty((E.shape[0] + 1, E.shape[1]))
        new[: mu - DEGREE + 1] = E[: mu - DEGREE + 1]
        for i in range(mu - DEGREE + 1, mu + 1):
            alpha = (u - t[i]) / (t[i + DEGREE] - t[i])
            new[i] = alpha * E[i] + (1.0 - alpha) * E[i - 1]
        new[mu + 1 :] = E[mu:]
        E = new
        t = np.insert(t, mu + 1, u)
    return E


def _roughness_matrix(knots: np.ndarray, basis: _Basis | None = None) -> np.ndarray:
    """Ω_kl = ∫ φ_k''(s) φ_l''(s) ds over the knot span, exact by Gauss–Legendre.

    φ are the B-splines on ``knots``, or the columns of ``basis`` (each evaluated directly, not
    through T: on a tiny interval the B-splines' second derivatives are ~ 1/δ² and cancel in T).
    """
    lo, hi = knots[:-1], knots[1:]
    keep = hi > lo
    lo, hi = lo[keep], hi[keep]
    half, mid = (hi - lo) / 2.0, (hi + lo) / 2.0
    xq = (mid[:, None] + half[:, None] * _GL_NODES).ravel()
    wq = (half[:, None] * _GL_WEIGHTS).ravel()
    if basis is None:
        d2 = _second_derivatives(knots, xq)  # (n_quad, n_coef)
    else:
        d2 = np.hstack([_second_derivatives(t, xq)[:, k] for t, k in zip(basis.levels, basis.members)])
    return d2.T @ (wq[:, None] * d2)


def _second_derivatives(knots: np.ndarray, x: np.ndarray) -> np.ndarray:
    """B_k''(x) of every cubic B-spline on ``knots``, (len(x), n_coef)."""
    n_coef = len(knots) - DEGREE - 1
    return BSpline(knots, np.eye(n_coef), DEGREE).derivative(2)(x)


def _knot_vector(
    unique_sites: np.ndarray, a: float, b: float, n_knots: int | None, extra: np.ndarray
) -> np.ndarray:
    """Clamped cubic knots on [a, b]: interior knots at (evenly chosen) unique sites and ``extra``."""
    inner = unique_sites[(unique_sites > a) & (unique_sites < b)]
    wanted = min(len(inner), MAX_INTERIOR_KNOTS if n_knots is None else n_knots)
    if wanted < len(inner):
        inner = inner[np.unique(np.round(np.linspace(0, len(inner) - 1, wanted)).astype(int))]
    extra = extra[(extra > a) & (extra < b)]
    tol = _KNOT_MERGE * (b - a)
    kept: list[float] = []
    last = a
    for s in np.sort(np.concatenate([inner, extra])):
        if s - last > tol and b - s > tol:
            kept.append(float(s))
            last = s
    return np.concatenate([np.full(DEGREE + 1, a), kept, np.full(DEGREE + 1, b)])


# --- input checks -----------------------------------------------------------------------


def _require_finite(array: np.ndarray, what: str) -> None:
    if not np.all(np.isfinite(array)):
        bad = np.argwhere(~np.isfinite(array))[0]
        raise SplineError(f"{what}: values must be finite; index {tuple(int(i) for i in bad)} is not")


def _stack_demos(demos: Sequence[tuple[np.ndarray, np.ndarray]]) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """All samples as (sites (n,), values (n, d), weights 1/N_j (n,))."""
    if isinstance(demos, np.ndarray):
        raise SplineError("demos must be a sequence of (s, values) pairs, one per demonstration")
    sites, values, weights = [], [], []
    d = None
    for j, demo in enumerate(demos):
        try:
            s, v = demo
        except (TypeError, ValueError):
            raise SplineError(f"demo {j}: expected a pair (s (N_j,), values (N_j, d))") from None
        s = np.asarray(s, dtype=float)
        v = np.asarray(v, dtype=float)
        if s.ndim != 1 or s.size == 0:
            raise SplineError(f"demo {j}: s must be a non-empty 1-D array (N_j,), got shape {s.shape}")
        if v.ndim != 2 or v.shape[0] != s.size or v.shape[1] == 0:
            hint = " (use values[:, None] for one component)" if v.ndim == 1 else ""
            raise SplineError(f"demo {j}: values must have shape ({s.size}, d), got {v.shape}{hint}")
        if d is None:
            d = v.shape[1]
        elif v.shape[1] != d:
            raise SplineError(f"demo {j}: values have d = {v.shape[1]} components but demo 0 has {d}")
        _require_finite(s, f"demo {j} s")
        _require_finite(v, f"demo {j} values")
        sites.append(s)
        values.append(v)
        weights.append(np.full(s.size, 1.0 / s.size))
    if not sites:
        raise SplineError("no demonstrations given")
    sites_all = np.concatenate(sites)
    if sites_all.size < MIN_SAMPLES:
        raise SplineError(
            f"need at least {MIN_SAMPLES} samples over all demonstrations, got {sites_all.size}"
        )
    if np.unique(sites_all).size < 2:
        raise SplineError(
            f"all samples are at one site s = {sites_all[0]:.6g}; need at least 2 distinct sites"
        )
    # Sorted (stably), so the fit does not depend on the order the samples came in.
    order = np.argsort(sites_all, kind="stable")
    return sites_all[order], np.concatenate(values)[order], np.concatenate(weights)[order]


def _domain(domain: tuple[float, float] | None, sites: np.ndarray) -> tuple[float, float]:
    if domain is None:
        return float(sites.min()), float(sites.max())
    try:
        a, b = (float(v) for v in domain)
    except (TypeError, ValueError):
        raise SplineError(f"domain must be (start, end), got {domain!r}") from None
    if not (math.isfinite(a) and math.isfinite(b) and a < b):
        raise SplineError(f"domain must be finite with start < end, got ({a}, {b})")
    return a, b


def _inside_domain(s: np.ndarray, domain: tuple[float, float], what: str) -> np.ndarray:
    """s clipped to the domain, refusing values more than a rounding slack outside it."""
    a, b = domain
    if not np.all(np.isfinite(s)):
        raise SplineError(f"{what} must be finite")
    slack = _DOMAIN_SLACK * (b - a)
    outside = (s < a - slack) | (s > b + slack)
    if np.any(outside):
        bad = float(np.asarray(s)[outside].flat[0])
        raise SplineError(f"{what} = {bad:.6g} lies outside the domain [{a:.6g}, {b:.6g}]")
    return np.clip(s, a, b)


def _site(s: object, domain: tuple[float, float], what: str) -> float:
    try:
        value = float(s)  # type: ignore[arg-type]
    except (TypeError, ValueError):
        raise SplineError(f"{what}: site must be a number, got {s!r}") from None
    return float(_inside_domain(np.array(value), domain, what))


def _vector(p: object, d: int, what: str) -> np.ndarray:
    try:
        v = np.asarray(p, dtype=float)
    except (TypeError, ValueError):
        raise SplineError(f"{what}: expected {d} numbers, got {p!r}") from None
    if v.shape != (d,):
        raise SplineError(f"{what}: expected shape ({d},) like the values, got {v.shape}")
    _require_finite(v, what)
    return v


def _distinct(sites: list[float], domain: tuple[float, float], what: str) -> None:
    order = np.argsort(sites)
    gaps = np.diff(np.asarray(sites)[order])
    close = np.nonzero(gaps <= _KNOT_MERGE * (domain[1] - domain[0]))[0]
    if close.size:
        i, k = int(order[close[0]]), int(order[close[0] + 1])
        raise SplineError(f"{what} {i} and {k} are at the same site s = {sites[i]:.6g}; give one per site")


def _point_constraints(constraints, d: int, domain: tuple[float, float]) -> list[tuple[float, np.ndarray]]:
    out = []
    for k, c in enumerate(constraints):
        try:
            s, p = c
        except (TypeError, ValueError):
            raise SplineError(f"point constraint {k}: expected a pair (s_k, p_k), got {c!r}") from None
        out.append((_site(s, domain, f"point constraint {k}"), _vector(p, d, f"point constraint {k}")))
    _distinct([s for s, _ in out], domain, "point constraints")
    return out


def _distance_constraints(
    constraints, d: int, domain: tuple[float, float], points: list[tuple[float, np.ndarray]]
) -> tuple[list[tuple[float, np.ndarray, float]], set[int]]:
    """The checked triples, and the indices of those a point constraint at their site decides."""
    out = []
    for k, c in enumerate(constraints):
        try:
            s, centre, radius = c
            radius = float(radius)
        except (TypeError, ValueError):
            raise SplineError(
                f"distance constraint {k}: expected (s_k, centre_k, radius_k) with a numeric radius, "
                f"got {c!r}"
            ) from None
        if not (math.isfinite(radius) and radius > 0):
            raise SplineError(f"distance constraint {k}: radius must be finite and > 0, got {radius}")
        out.append(
            (
                _site(s, domain, f"distance constraint {k}"),
                _vector(centre, d, f"distance constraint {k}"),
                radius,
            )
        )
    _distinct([s for s, _, _ in out], domain, "distance constraints")
    tol = _KNOT_MERGE * (domain[1] - domain[0])
    pinned = set()
    for k, (s, centre, radius) in enumerate(out):
        for i, (sp, p) in enumerate(points):
            if abs(s - sp) > tol:
                continue
            if np.linalg.norm(p - centre) > radius + CONSTRAINT_TOL:
                raise SplineError(
                    f"distance constraint {k} at s = {s:.6g} cannot hold: point constraint {i} fixes P there "
                    f"{np.linalg.norm(p - centre):.6g} from the centre, beyond the radius {radius:.6g}"
                )
            pinned.add(k)  # met by the point constraint; a second equality there would be singular
    return out, pinned


def _check_constraints(coef, point_rows, point_targets, sphere_rows, spheres, pinned) -> None:
    """Confirm the solve met every constraint to CONSTRAINT_TOL (it can fail only numerically)."""
    if len(point_targets):
        err = np.abs(point_rows @ coef - point_targets).max()
        if err > CONSTRAINT_TOL:
            raise SplineError(
                f"point constraints met only to {err:.3g} (> {CONSTRAINT_TOL:g}); sites too close?"
            )
    if spheres:
        at = sphere_rows @ coef
        for k, (_, centre, radius) in enumerate(spheres):
            excess = np.linalg.norm(at[k] - centre) - radius
            if excess > CONSTRAINT_TOL and k not in pinned:
                raise SplineError(
                    f"distance constraint {k} exceeded by {excess:.3g} after the cone program: round-off; "
                    "the constrained sites are too close together for how far apart their balls are"
                )
