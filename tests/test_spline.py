"""The vector smoothing spline of eq. 1 against ground truth.

The demonstrations sample a known smooth path with σ = 2 mm noise per coordinate, about
the tracker's accuracy at 1 m. Tolerances come from the theory of linear smoothers (the
variance σ² ν / n of a smoother with ν effective parameters), from the exact limits of the
smoothing spline (interpolation, the least-squares line), from scipy's independent
smoothing spline, from a 60-digit Reinsch solve and the error bound of a backward-stable
solve, from weak duality for the distance-constrained optimum, or from the 1e-9 tolerance
the constraints are documented to meet.
"""

import math
from decimal import Decimal, getcontext

import numpy as np
import pytest
import scipy.linalg
import scipy.optimize
from scipy.interpolate import BSpline, make_interp_spline, make_smoothing_spline
from scipy.optimize import minimize_scalar

from prvd.errors import PrvdError
from prvd.learn.spline import (
    CONSTRAINT_TOL,
    MAX_INTERIOR_KNOTS,
    SmoothingSpline,
    SplineError,
    _knot_vector,
    _PenalisedLSQ,
    _roughness_matrix,
    fit_paper_spline,
    fit_smoothing_spline,
    normalised_time,
)

SIGMA = 0.002  # [m] per-coordinate noise of a tracked position
GRID = np.linspace(0.0, 1.0, 1001)


def path(s):
    """A smooth 3-D reach over normalised time, about 0.4 x 0.2 x 0.15 m, in [m]."""
    s = np.asarray(s, dtype=float)
    return np.stack(
        [
            0.4 * s + 0.05 * np.sin(2 * np.pi * s),
            0.2 * np.sin(np.pi * s),
            0.1 + 0.15 * s**2 - 0.05 * np.cos(3 * s),
        ],
        axis=-1,
    )


def noisy_demos(rng, count, samples=60, sigma=SIGMA):
    """Demonstrations, each sampling the path at its own random normalised times."""
    demos = []
    for _ in range(count):
        s = np.sort(rng.uniform(0.0, 1.0, samples))
        demos.append((s, path(s) + rng.normal(0.0, sigma, (samples, 3))))
    return demos


def rms_error(fit):
    """RMS 3-D distance [m] between the fit and the true path over the whole domain."""
    return float(np.sqrt(np.mean(np.sum((fit(GRID) - path(GRID)) ** 2, axis=-1))))


def test_recovers_the_path_better_with_more_demonstrations():
    # Per seed, demonstrations are added to the same set (1 ⊂ 3 ⊂ 9); averaging 3 seeds
    # keeps the comparison about the estimator, not one draw.
    counts = (1, 3, 9)
    errors = np.zeros((3, len(counts)))
    for seed in range(3):
        demos = noisy_demos(np.random.default_rng(seed), max(counts))
        for k, count in enumerate(counts):
            fit = fit_smoothing_spline(demos[:count], domain=(0.0, 1.0))
            errors[seed, k] = rms_error(fit)
            if count == 9:
                last = fit
    mean = errors.mean(axis=0)
    assert mean[0] > mean[1] > mean[2], mean
    # A linear smoother with ν = tr H effective parameters has average variance
    # σ² tr(H Hᵀ)/n ≤ σ² ν/n per coordinate (H's eigenvalues lie in [0, 1]); at the GCV
    # optimum the squared bias is of the order of the variance, so the 3-D RMS error is about
    # √2 σ √(3ν/n). The bound allows 2 σ √(3ν/n), with ν capped so it cannot grow with a bug.
    n = 9 * 60
    assert 4.0 < last.effective_dof < 25.0
    assert errors[2, 2] < 2.0 * SIGMA * np.sqrt(3.0 * last.effective_dof / n)  # ≈ 1.0 mm
    assert errors[2, 2] < 2.0 * SIGMA * np.sqrt(3.0 * 25.0 / n)


def test_equals_scipys_smoothing_spline_with_per_demo_weights():
    # Eq. 1's data term is scipy's Σ w_i (y_i − f(x_i))² with w_i = 1/N_j: at the same λ the
    # two (independent) solvers must give the same natural cubic smoothing spline.
    rng = np.random.default_rng(4)
    demos = noisy_demos(rng, 2, samples=17) + noisy_demos(rng, 1, samples=41)
    lam = 3e-5
    fit = fit_smoothing_spline(demos, lam, domain=(0.0, 1.0))
    s = np.concatenate([d[0] for d in demos])
    y = np.concatenate([d[1] for d in demos])
    w = np.concatenate([np.full(len(d[0]), 1.0 / len(d[0])) for d in demos])
    order = np.argsort(s)
    ref = make_smoothing_spline(s[order], y[order], w=w[order], lam=lam)
    inside = np.linspace(s.min(), s.max(), 500)
    assert np.abs(fit(inside) - ref(inside)).max() < 1e-9


def test_roughness_penalty_is_exact():
    # The coefficients of s³ on any cubic knot vector give ∫₀¹ (6 s)² ds = 12 exactly.
    knots = np.concatenate([np.zeros(4), [0.13, 0.4, 0.41, 0.77], np.ones(4)])
    x = np.linspace(0.0, 1.0, 50)
    coef = np.linalg.lstsq(BSpline.design_matrix(x, knots, 3).toarray(), x**3, rcond=None)[0]
    assert coef @ _roughness_matrix(knots) @ coef == pytest.approx(12.0, rel=1e-12)


def test_small_lambda_interpolates_and_large_lambda_gives_the_least_squares_line():
    rng = np.random.default_rng(1)
    ((s, y),) = noisy_demos(rng, 1, samples=40, sigma=0.01)
    # The λ → 0 limit is the natural cubic interpolating spline.
    tiny = fit_smoothing_spline([(s, y)], 1e-15)
    assert np.abs(tiny(s) - y).max() < 1e-6
    assert tiny.effective_dof == pytest.approx(40.0, abs=1e-3)
    inside = np.linspace(s[0], s[-1], 300)
    natural = make_interp_spline(s, y, k=3, bc_type="natural")
    assert np.abs(tiny(inside) - natural(inside)).max() < 1e-6

    huge = fit_smoothing_spline([(s, y)], 1e10)
    line = np.stack([np.polyval(np.polyfit(s, y[:, k], 1), inside) for k in range(3)], axis=-1)
    assert np.abs(huge(inside) - line).max() < 1e-6 * np.abs(line).max()
    assert huge.effective_dof == pytest.approx(2.0, abs=1e-6)


def test_knot_resolution_is_capped_and_can_be_chosen():
    demos = noisy_demos(np.random.default_rng(9), 9)  # 540 distinct sites
    capped = fit_smoothing_spline(demos, domain=(0.0, 1.0))
    assert len(capped.spline.t) == MAX_INTERIOR_KNOTS + 8
    coarse = fit_smoothing_spline(demos, n_knots=15, domain=(0.0, 1.0))
    assert len(coarse.spline.t) == 15 + 8
    # 15 knots still resolve this path: within the variance bound of the first test.
    assert rms_error(coarse) < 2.0 * SIGMA * np.sqrt(3.0 * coarse.effective_dof / 540)


def test_derivatives_match_finite_differences():
    fit = fit_smoothing_spline(noisy_demos(np.random.default_rng(2), 3), domain=(0.0, 1.0))
    s = np.linspace(0.05, 0.95, 19)
    h = 1e-5
    fd1 = (fit(s + h) - fit(s - h)) / (2 * h)
    fd2 = (fit(s + h) - 2 * fit(s) + fit(s - h)) / h**2
    assert fit(s).shape == (19, 3) and fit(0.5).shape == (3,)
    assert np.abs(fit.derivative(s) - fd1).max() < 1e-6 * np.abs(fd1).max()
    assert np.abs(fit.derivative(s, order=2) - fd2).max() < 1e-3 * np.abs(fd2).max()


def test_point_constraints_are_met_exactly():
    demos = noisy_demos(np.random.default_rng(3), 3, samples=50)
    free = fit_smoothing_spline(demos, domain=(0.0, 1.0))
    # Pin the ends to the true path and pull the middle 1 cm up, off the data.
    pins = [(0.0, path(0.0)), (0.5, path(0.5) + [0.0, 0.0, 0.01]), (1.0, path(1.0))]
    fit = fit_smoothing_spline(demos, point_constraints=pins, domain=(0.0, 1.0))
    for s, p in pins:
        assert np.abs(fit(s) - p).max() < CONSTRAINT_TOL
    assert np.abs(free(0.5) - pins[1][1]).max() > 0.005  # the constraint did the work
    # Away from the pulled site the path still follows the data.
    assert np.abs(fit(0.1) - path(0.1)).max() < 5 * SIGMA


def test_distance_constraints_hold_and_active_ones_lie_on_the_sphere():
    demos = noisy_demos(np.random.default_rng(3), 3, samples=50)
    free = fit_smoothing_spline(demos, domain=(0.0, 1.0))
    # Balls of 3 mm whose centres sit 1 cm off the path: the free fit violates each by ~7 mm.
    # The last ball (5 cm) the free fit already satisfies.
    sites = (0.2, 0.3, 0.4, 0.6, 0.8)
    balls = [(s, path(s) + [0.0, 0.01, 0.0], 0.003) for s in sites] + [(0.7, path(0.7), 0.05)]
    for s, centre, radius in balls[:-1]:
        assert np.linalg.norm(free(s) - centre) > radius + 0.003
    fit = fit_smoothing_spline(demos, distance_constraints=balls, domain=(0.0, 1.0))
    assert fit.active_distance_constraints == (0, 1, 2, 3, 4)
    # A ball at a pinned site is decided by the pin: feasible pins pass, others are refused.
    pinned = fit_smoothing_spline(
        demos, point_constraints=[(0.7, path(0.7))], distance_constraints=balls, domain=(0.0, 1.0)
    )
    assert np.abs(pinned(0.7) - path(0.7)).max() < CONSTRAINT_TOL
    for k, (s, centre, radius) in enumerate(balls):
        dist = np.linalg.norm(fit(s) - centre)
        assert dist <= radius + CONSTRAINT_TOL
        if k in fit.active_distance_constraints:
            assert abs(dist - radius) < CONSTRAINT_TOL


class EqOneProblem:
    """Eq. 1 on a given knot vector, built independently of the fitter: plain cubic B-splines,
    the penalty by 3-point Gauss–Legendre (exact for B''², quadratic per interval), and the
    whitened cost J(c) − J(c_free) = ‖Lᵀ (c − c_free)‖², M = Bᵀ W B + λ Ω = L Lᵀ."""

    def __init__(self, knots, demos, lam):
        s, y, w = _pooled(demos)
        n_coef = len(knots) - 4
        B = BSpline.design_matrix(s, knots, 3).toarray()
        lo, hi = knots[:-1][np.diff(knots) > 0], knots[1:][np.diff(knots) > 0]
        nodes, weights = np.polynomial.legendre.leggauss(3)
        xq = ((lo + hi)[:, None] + (hi - lo)[:, None] * nodes).ravel() / 2
        wq = ((hi - lo)[:, None] * weights).ravel() / 2
        D2 = BSpline(knots, np.eye(n_coef), 3).derivative(2)(xq)
        self.knots, self.lam, self.s, self.y, self.w, self.xq, self.wq = knots, lam, s, y, w, xq, wq
        self.L = np.linalg.cholesky(B.T @ (w[:, None] * B) + lam * D2.T @ (wq[:, None] * D2))
        self.c_free = scipy.linalg.cho_solve((self.L, True), B.T @ (w[:, None] * y))

    def cost(self, spline):
        """The objective of eq. 1 (general form) of any spline, [m²]."""
        data = np.sum(self.w[:, None] * (self.y - spline(self.s)) ** 2)
        return data + self.lam * np.sum(self.wq[:, None] * spline.derivative(2)(self.xq) ** 2)

    def reduced(self, sites):
        """The values at ``sites`` as P₀ + A β over whitened coordinates β (len(sites), d).

        Moving the coefficients by L⁻ᵀ z costs ‖z‖², and only z's component in the span of
        L⁻¹ B(s_k)ᵀ changes the values at the sites: so a constrained optimum has z = Φ β, Φ an
        orthonormal basis of that span, and costs ‖β‖² more than the free fit.
        """
        rows = BSpline.design_matrix(np.asarray(sites, dtype=float), self.knots, 3).toarray()
        self.Phi = np.linalg.qr(scipy.linalg.solve_triangular(self.L, rows.T, lower=True))[0]
        A = rows @ scipy.linalg.solve_triangular(self.L.T, self.Phi, lower=False)
        return rows @ self.c_free, A

    def beta(self, coef):
        """β of a coefficient vector, and the part of L^T (c − c_free) outside Φ's span."""
        z = self.L.T @ (coef - self.c_free)
        beta = self.Phi.T @ z
        return beta, z - self.Phi @ beta


def _radial_projection_fit(demos, lam, balls, points):
    """The old heuristic: pin each violated ball to the radial projection of the current point."""
    pins = {}
    while True:
        pinned = list(points) + list(pins.values())
        fit = fit_smoothing_spline(demos, lam, point_constraints=pinned, domain=(0.0, 1.0))
        added = False
        for k, (s, centre, radius) in enumerate(balls):
            dist = np.linalg.norm(fit(s) - centre)
            if k not in pins and dist > radius + CONSTRAINT_TOL:
                pins[k] = (s, centre + radius * (fit(s) - centre) / dist)
                added = True
        if not added:
            return fit


def test_clustered_distance_constraints_are_solved_to_optimality():
    # As prvd/robot/singular.py makes them: 8 balls of 1 mm at moments close together, centres
    # 3 mm off the path and scattered by 0.7 mm; and a point constraint at the end.
    rng = np.random.default_rng(12)
    demos = []
    for samples in (90, 100, 110):  # evenly spaced in each demo's normalised time
        s = np.linspace(0.0, 1.0, samples)
        demos.append((s, path(s) + rng.normal(0.0, SIGMA, (samples, 3))))
    free = fit_smoothing_spline(demos, domain=(0.0, 1.0))
    lam = free.lam
    direction = np.array([0.0, 0.6, 0.8])
    balls = [
        (s, free(s) + 0.003 * direction + rng.normal(0.0, 0.0007, 3), 0.001)
        for s in np.linspace(0.42, 0.5, 8)
    ]
    pin = (1.0, path(1.0))
    fit = fit_smoothing_spline(
        demos, lam, point_constraints=[pin], distance_constraints=balls, domain=(0.0, 1.0)
    )

    # Feasible: the pin to CONSTRAINT_TOL, every ball, and the active ones on their sphere.
    assert np.abs(fit(pin[0]) - pin[1]).max() < CONSTRAINT_TOL
    dist = np.array([np.linalg.norm(fit(s) - c) for s, c, _ in balls])
    assert np.all(dist <= 0.001 + CONSTRAINT_TOL)
    active = list(fit.active_distance_constraints)
    assert len(active) >= 2 and np.all(np.abs(dist[active] - 0.001) < CONSTRAINT_TOL)

    # KKT in whitened coordinates: cost ‖β‖², X = P₀ + A β (rows: the balls, then the pin).
    eq1 = EqOneProblem(fit.spline.t, demos, lam)
    sites = [s for s, _, _ in balls] + [pin[0]]
    P0, A = eq1.reduced(sites)
    beta, outside = eq1.beta(fit.spline.c)
    # The optimum lies in the span, to round-off: c − c_free is ~1e-3 of c, which the fit
    # meets to ~1e-13 (the exact-reference test above), so ~1e-10 relative; 1e-9 allowed.
    assert np.linalg.norm(outside) < 1e-9 * np.linalg.norm(beta)
    X = P0 + A @ beta
    centres = np.array([c for _, c, _ in balls])
    # Stationarity: 2β + Σ_active μ_k ∇‖X_k − c_k‖² + Σ_j ν_j ∇X_pin,j = 0 with μ ≥ 0.
    grads = [2.0 * np.outer(A[k], X[k] - centres[k]).ravel() for k in active]
    grads += [np.outer(A[-1], np.eye(3)[j]).ravel() for j in range(3)]
    lower = np.r_[np.zeros(len(active)), np.full(3, -np.inf)]
    kkt = scipy.optimize.lsq_linear(np.array(grads).T, -2.0 * beta.ravel(), bounds=(lower, np.inf))
    mu, nu = kkt.x[: len(active)], kkt.x[len(active) :]
    assert np.linalg.norm(kkt.fun) < 1e-8 * np.linalg.norm(2.0 * beta)  # round-off, as above
    assert np.all(mu > 0)  # every active ball pushes
    # Weak duality: with these μ ≥ 0 and ν, min over β of the Lagrangian is a lower bound on
    # the cost of every feasible point, however far from ours. Ours is within 1 ppm of it, so
    # no feasible perturbation costs less (the heuristic was 2500 % above).
    D = np.zeros(len(sites))
    D[active] = mu
    hessian = np.eye(len(sites)) + A.T @ (D[:, None] * A)
    e = P0 - np.vstack([centres, pin[1]])
    b = -np.linalg.solve(hessian, A.T @ (D[:, None] * e) + 0.5 * np.outer(A[-1], nu))
    Xb = P0 + A @ b
    lagrangian = np.sum(b**2) + D @ (np.sum((Xb - np.vstack([centres, pin[1]])) ** 2, axis=1) - 0.001**2)
    lower_bound = lagrangian + nu @ (Xb[-1] - pin[1])
    ours = np.sum(beta**2)
    assert ours - lower_bound < 1e-6 * ours

    # The whitened cost is eq. 1's: the fit's objective exceeds the free fit's by ‖β‖².
    free_here = BSpline(fit.spline.t, eq1.c_free, 3)
    assert eq1.cost(fit.spline) - eq1.cost(free_here) == pytest.approx(ours, rel=1e-6)

    # An independent solve (SLSQP from several starts) gets no lower, and the old projection
    # heuristic costs more.
    def violation(b):
        Xs = P0 + A @ b.reshape(len(sites), 3)
        return np.r_[(0.001**2 - np.sum((Xs[:-1] - centres) ** 2, axis=1)) / 0.001**2]

    best = math.inf
    for start in range(4):
        b0 = np.zeros(beta.size) if start == 0 else rng.normal(0.0, np.sqrt(ours), beta.size)
        res = scipy.optimize.minimize(
            lambda b: b @ b,
            b0,
            jac=lambda b: 2 * b,
            method="SLSQP",
            options={"ftol": 1e-15, "maxiter": 500},
            constraints=[
                {"type": "ineq", "fun": violation},
                {"type": "eq", "fun": lambda b: (P0[-1] + A[-1] @ b.reshape(len(sites), 3) - pin[1]) / 0.001},
            ],
        )
        if violation(res.x).min() > -1e-8:
            best = min(best, res.fun)
    assert ours <= best * (1 + 1e-6) and best <= ours * (1 + 1e-6)
    radial = _radial_projection_fit(demos, lam, balls, [pin])
    radial_cost = EqOneProblem(radial.spline.t, demos, lam).cost(radial.spline)
    assert radial_cost - eq1.cost(free_here) > 2.0 * ours  # here 26× the optimum's increase


def test_gcv_lambda_beats_a_hundred_times_smaller_and_larger():
    demos = noisy_demos(np.random.default_rng(5), 2, samples=80, sigma=0.005)
    best = fit_smoothing_spline(demos, domain=(0.0, 1.0))
    rough = fit_smoothing_spline(demos, best.lam / 100, domain=(0.0, 1.0))
    stiff = fit_smoothing_spline(demos, best.lam * 100, domain=(0.0, 1.0))
    assert rms_error(best) < rms_error(rough) and rms_error(best) < rms_error(stiff)
    assert best.gcv < rough.gcv and best.gcv < stiff.gcv
    assert rough.effective_dof > best.effective_dof > stiff.effective_dof


class ExactSmoothingSpline:
    """The natural cubic smoothing spline of eq. 1 in 60-digit decimal arithmetic.

    An independent reference: Reinsch's algorithm in the form of Green & Silverman,
    "Nonparametric Regression and Generalized Linear Models" (1994), sec. 2.3.3. With h_i the
    gaps between the m unique sites, Q (m × m−2) and R (m−2 × m−2) banded, the fitted values
    are g = ȳ − λ W⁻¹ Q γ, with γ the second derivatives at the interior sites solving the
    pentadiagonal (R + λ Qᵀ W⁻¹ Q) γ = Qᵀ ȳ (ȳ the weighted mean per site, W the summed
    weights), and n − tr H = λ tr((R + λ Qᵀ W⁻¹ Q)⁻¹ Qᵀ W⁻¹ Q), the band of the inverse by
    Hutchinson & de Hoog's recursion. Every operation is exact to ~1e-60, so the result is
    the true minimiser for the given float inputs.
    """

    def __init__(self, sites, values, weights, lam):
        getcontext().prec = 60
        sites, values, weights = (np.asarray(a, dtype=float) for a in (sites, values, weights))
        unique, inverse = np.unique(sites, return_inverse=True)
        t = [Decimal(float(u)) for u in unique]
        m, d = len(t), values.shape[1]
        W = [Decimal(0)] * m
        Y = [[Decimal(0)] * d for _ in range(m)]
        for i, u in enumerate(inverse):
            W[u] += Decimal(float(weights[i]))
            for k in range(d):
                Y[u][k] += Decimal(float(weights[i])) * Decimal(float(values[i, k]))
        Y = [[y / W[u] for y in Y[u]] for u in range(m)]
        lam = Decimal(float(lam))
        h = [t[i + 1] - t[i] for i in range(m - 1)]
        q = [(1 / h[j], -1 / h[j] - 1 / h[j + 1], 1 / h[j + 1]) for j in range(m - 2)]  # Q's column j

        def p(a, b):  # (Qᵀ W⁻¹ Q)_ab
            return sum(q[a][i - a] * q[b][i - b] / W[i] for i in range(max(a, b), min(a, b) + 3))

        n = m - 2
        bands = (
            [(h[j] + h[j + 1]) / 3 + lam * p(j, j) for j in range(n)],
            [h[j + 1] / 6 + lam * p(j, j + 1) for j in range(n - 1)],
            [lam * p(j, j + 2) for j in range(n - 2)],
        )
        D, L1, L2 = self._ldl(bands)
        self.t, self.h, self.d = t, h, d
        self.g = [[Decimal(0)] * d for _ in range(m)]
        self.gamma = [[Decimal(0)] * d for _ in range(m)]
        for k in range(d):
            gamma = self._solve(D, L1, L2, [sum(q[j][r] * Y[j + r][k] for r in range(3)) for j in range(n)])
            for j in range(n):
                self.gamma[j + 1][k] = gamma[j]
            for i in range(m):
                qg = sum(q[j][i - j] * gamma[j] for j in range(max(0, i - 2), min(n, i + 1)))
                self.g[i][k] = Y[i][k] - lam * qg / W[i]
        # Hutchinson–de Hoog: the band of S = M⁻¹ from Lᵀ S = D⁻¹ L⁻¹ (upper part δ_ij / D_i).
        S = {}
        for i in reversed(range(n)):
            for j in (i + 2, i + 1, i):
                if j >= n:
                    continue
                v = (1 / D[i]) if i == j else Decimal(0)
                for r, lower in ((1, L1), (2, L2)):
                    if i + r < n:
                        v -= lower[i] * S[(min(i + r, j), max(i + r, j))]
                S[(i, j)] = v
        trace_m_p = sum(S[(a, b)] * p(a, b) * (1 if a == b else 2) for (a, b) in S)
        self.dof_left = lam * trace_m_p  # n − tr H: the within-site replicates are residual dof too
        self.dof_left += len(sites) - m
        fitted = [self.g[u] for u in inverse]
        self.rss = sum(
            Decimal(float(weights[i])) * (Decimal(float(values[i, k])) - fitted[i][k]) ** 2
            for i in range(len(sites))
            for k in range(d)
        )
        self.gcv = float(len(sites) * self.rss / self.dof_left**2)

    @staticmethod
    def _ldl(bands):
        M0, M1, M2 = bands
        n = len(M0)
        D, L1, L2 = [Decimal(0)] * n, [Decimal(0)] * n, [Decimal(0)] * n
        for i in range(n):
            D[i] = M0[i]
            if i >= 1:
                D[i] -= L1[i - 1] ** 2 * D[i - 1]
            if i >= 2:
                D[i] -= L2[i - 2] ** 2 * D[i - 2]
            if i + 1 < n:
                L1[i] = (M1[i] - (L1[i - 1] * L2[i - 1] * D[i - 1] if i >= 1 else 0)) / D[i]
            if i + 2 < n:
                L2[i] = M2[i] / D[i]
        return D, L1, L2

    @staticmethod
    def _solve(D, L1, L2, rhs):
        n, y = len(D), list(rhs)
        for i in range(n):
            y[i] -= (L1[i - 1] * y[i - 1] if i >= 1 else 0) + (L2[i - 2] * y[i - 2] if i >= 2 else 0)
        y = [y[i] / D[i] for i in range(n)]
        for i in reversed(range(n)):
            y[i] -= (L1[i] * y[i + 1] if i + 1 < n else 0) + (L2[i] * y[i + 2] if i + 2 < n else 0)
        return y

    def __call__(self, s):
        """P(s) inside the sites' range, (len(s), d) floats: the cubic between two sites."""
        t_float = np.array([float(u) for u in self.t])
        out = np.zeros((len(s), self.d))
        for r, x in enumerate(s):
            i = int(np.clip(np.searchsorted(t_float, x, side="right") - 1, 0, len(self.t) - 2))
            x = Decimal(float(x))
            a, b, h = x - self.t[i], self.t[i + 1] - x, self.h[i]
            for k in range(self.d):
                g0, g1, c0, c1 = self.g[i][k], self.g[i + 1][k], self.gamma[i][k], self.gamma[i + 1][k]
                out[r, k] = float((a * g1 + b * g0) / h - a * b / 6 * ((1 + a / h) * c1 + (1 + b / h) * c0))
        return out


def test_exact_reference_agrees_with_scipys_smoothing_spline():
    # The reference is checked once against the independent float solver, where that is
    # accurate (no near-coincident sites): to scipy's round-off, ~1e-10 of the data.
    demos = noisy_demos(np.random.default_rng(4), 2, samples=30)
    s, y, w = _pooled(demos)
    exact = ExactSmoothingSpline(s, y, w, 3e-5)
    inside = np.linspace(s[0], s[-1], 200)
    ref = make_smoothing_spline(s, y, w=w, lam=3e-5)
    assert np.abs(exact(inside) - ref(inside)).max() < 1e-9


def _pooled(demos):
    """All samples of the demos sorted by site, with their weights 1/N_j."""
    s = np.concatenate([d[0] for d in demos])
    order = np.argsort(s, kind="stable")
    y = np.concatenate([d[1] for d in demos])[order]
    w = np.concatenate([np.full(len(d[0]), 1.0 / len(d[0])) for d in demos])[order]
    return s[order], y, w


@pytest.mark.parametrize("end", ["start", "end"])
def test_a_sample_a_hair_from_an_end_still_gives_the_exact_smoothing_spline(end):
    # A sample 1e-7 of the domain from an end made the B-spline normal equations singular in
    # double precision: fits off by 30 % of the data range, GCV's λ off by decades. The fit
    # must stay the exact smoothing spline (60-digit reference) to the error of a backward-
    # stable solve, n_coef · κ · ε · max|y| (κ: condition number of the equilibrated system),
    # with κ no worse than without that sample.
    demos = noisy_demos(np.random.default_rng(11), 2, samples=50)
    s0, y0, _ = _pooled(demos)
    site = s0[0] + 1e-7 if end == "start" else s0[-1] - 1e-7
    s, y = demos[0]
    demos = [(np.append(s, site), np.vstack([y, path(site)])), demos[1]]
    fit = fit_smoothing_spline(demos)
    s, y, w = _pooled(demos)
    exact = ExactSmoothingSpline(s, y, w, fit.lam)
    inside = np.concatenate([np.linspace(s[0], s[-1], 401), s])

    def kappa(sites, values, weights):
        knots = _knot_vector(np.unique(sites), sites[0], sites[-1], None, np.array([]))
        problem = _PenalisedLSQ(knots, sites, values, weights)
        K = problem.gram + fit.lam * problem.penalty
        scale = 1.0 / np.sqrt(np.diag(K))
        return np.linalg.cond(K * scale[:, None] * scale[None, :]), K.shape[0]

    near = np.abs(s - site) < 1e-6 * np.ptp(s)
    kappa_without, _ = kappa(s[~near], y[~near], w[~near])
    kappa_with, n_coef = kappa(s, y, w)
    assert kappa_with < 10 * kappa_without
    tol = n_coef * kappa_with * np.finfo(float).eps * np.abs(y).max()  # ≈ 1e-9 m
    assert np.abs(fit(inside) - exact(inside)).max() < tol
    # GCV = n RSS_w / (n − tr H)²: an error e in the fitted values moves RSS_w by at most
    # 2 e √(RSS_w Σw) (Cauchy–Schwarz), i.e. GCV by 2 e / rms residual relatively.
    rms = math.sqrt(float(exact.rss) / (w.sum() * y.shape[1]))
    assert fit.gcv == pytest.approx(exact.gcv, rel=2 * tol / rms)

    # GCV's λ: the reference's minimiser, searched over ±3 decades on a grid and then by the
    # same bounded Brent search (xatol in log10 λ), agrees to the two searches' tolerances.
    def log_gcv(p):
        return math.log(ExactSmoothingSpline(s, y, w, 10.0**p).gcv)

    p_fit = math.log10(fit.lam)
    grid = p_fit + np.arange(-3.0, 3.01, 0.5)
    scores = [log_gcv(p) for p in grid]
    assert int(np.argmin(scores)) == 6  # the fit's decade holds the reference's global minimum
    bounds = (p_fit - 0.5, p_fit + 0.5)
    best = minimize_scalar(log_gcv, bounds=bounds, method="bounded", options={"xatol": 1e-5})
    assert abs(best.x - p_fit) < 1e-4 + 1e-5


def paper_demos(rng, count=3, samples=50):
    """Eq. 1 data: (x, y, z) with x increasing, Y, Z smooth functions of x, in [m]."""
    demos = []
    for _ in range(count):
        x = np.sort(rng.uniform(0.1, 0.5, samples))
        yz = np.stack([0.2 * np.sin(4 * x), 0.1 + x**2], axis=-1) + rng.normal(0.0, SIGMA, (samples, 2))
        demos.append(np.column_stack([x, yz]))
    return demos


def test_paper_form_refuses_x_that_turns_back_naming_the_demo():
    good, other = paper_demos(np.random.default_rng(6), 2)
    back = np.vstack([other[:20], other[30:25:-1]])  # sample 21 steps back in x
    with pytest.raises(SplineError, match=r"demo 1: .*turns back at index 21.*general form"):
        fit_paper_spline([good, back])
    with pytest.raises(SplineError, match="demo 1: .*decreasing but demo 0's is increasing"):
        fit_paper_spline([good, other[::-1]])
    with pytest.raises(SplineError, match="demo 0: .*repeats at index 1"):
        fit_paper_spline([np.vstack([good[:1], good])])


def test_paper_form_accepts_decreasing_x_and_agrees_with_the_general_form():
    demos = paper_demos(np.random.default_rng(7))
    fit = fit_paper_spline(demos)
    x0, x1 = fit.domain
    assert (x0, x1) == (min(d[0, 0] for d in demos), max(d[-1, 0] for d in demos))
    xs = np.linspace(x0, x1, 300)
    truth = np.stack([0.2 * np.sin(4 * xs), 0.1 + xs**2], axis=-1)
    assert np.sqrt(np.mean(np.sum((fit(xs) - truth) ** 2, axis=-1))) < SIGMA

    # Walking each demonstration the other way changes nothing (up to GCV's tolerance).
    backwards = fit_paper_spline([d[::-1] for d in demos])
    assert np.abs(backwards(xs) - fit(xs)).max() < 1e-8

    # The general form over s = (x − x0)/L fits X(s) = x exactly (a line is not penalised)
    # and Y, Z with λ_s = λ_x / L³ (d²/ds² = L² d²/dx², ds = dx/L): the same path.
    length = x1 - x0
    general_demos = [((d[:, 0] - x0) / length, d) for d in demos]
    on_path = np.column_stack([xs, fit(xs)])
    same_lam = fit_smoothing_spline(general_demos, fit.lam / length**3)
    assert np.abs(same_lam((xs - x0) / length) - on_path).max() < 1e-8  # [m], round-off only
    # Its own GCV choice (X adds nothing to the RSS) agrees to the minimiser's tolerance: GCV
    # is flat at its minimum, and 1 % in λ moves this path by a few μm.
    general = fit_smoothing_spline(general_demos)
    assert general.lam * length**3 == pytest.approx(fit.lam, rel=1e-2)
    assert general.gcv == pytest.approx(fit.gcv, rel=1e-6)
    assert np.abs(general((xs - x0) / length) - on_path).max() < 1e-5  # [m]


def test_each_demonstration_weighs_the_same_however_many_samples_it_has():
    # Two noise-free demos of one path, offset +5 and −5 mm in z, one with 10× the samples,
    # each spread evenly (jittered) over the path. The fit is linear in the data, so the
    # offsets' effect is the fit minus the fit of the same samples without offsets.
    rng = np.random.default_rng(8)
    offset = np.array([0.0, 0.0, 0.005])
    clean, shifted = [], []
    for samples, sign in ((20, 1.0), (200, -1.0)):
        s = (np.arange(samples) + rng.uniform(0.0, 1.0, samples)) / samples
        clean.append((s, path(s)))
        shifted.append((s, path(s) + sign * offset))
    lam = 1e-4  # fixed, so only the weights differ

    def pooled(demos):  # one demo of every sample: equal weight per sample, an unweighted fit
        return [(np.concatenate([d[0] for d in demos]), np.concatenate([d[1] for d in demos]))]

    def mean_shift(fit, reference):
        return float(np.mean(fit(GRID)[:, 2] - reference(GRID)[:, 2]))

    per_demo = mean_shift(
        fit_smoothing_spline(shifted, lam, domain=(0.0, 1.0)),
        fit_smoothing_spline(clean, lam, domain=(0.0, 1.0)),
    )
    per_sample = mean_shift(
        fit_smoothing_spline(pooled(shifted), lam, domain=(0.0, 1.0)),
        fit_smoothing_spline(pooled(clean), lam, domain=(0.0, 1.0)),
    )
    # Equal demo weights average +5 and −5 mm to 0; equal sample weights to (20 − 200)/220 × 5 mm.
    assert abs(per_demo) < 0.05 * offset[2]
    assert per_sample == pytest.approx(-180 / 220 * offset[2], abs=0.05 * offset[2])


def test_normalised_time():
    t = np.array([2.0, 2.5, 2.5, 4.0])
    np.testing.assert_array_equal(normalised_time(t), [0.0, 0.25, 0.25, 1.0])


def _one_demo(n=10, d=3):
    s = np.linspace(0.0, 1.0, n)
    return s, path(s)[:, :d]


S, V = _one_demo()
BAD_FITS = [
    ("not pairs", lambda: fit_smoothing_spline([S]), "demo 0: expected a pair"),
    ("one array", lambda: fit_smoothing_spline(np.zeros((3, 10))), "sequence of"),
    ("1-D values", lambda: fit_smoothing_spline([(S, V[:, 0])]), r"values\[:, None\]"),
    ("length mismatch", lambda: fit_smoothing_spline([(S, V[:-1])]), r"shape \(10, d\)"),
    ("d mismatch", lambda: fit_smoothing_spline([(S, V), (S, V[:, :2])]), "demo 1: values have d = 2"),
    ("nan value", lambda: fit_smoothing_spline([(S, np.where(S[:, None] > 0.5, np.nan, V))]), "finite"),
    ("nan site", lambda: fit_smoothing_spline([(np.r_[S[:-1], np.nan], V)]), "demo 0 s: .*finite"),
    ("too few", lambda: fit_smoothing_spline([(S[:3], V[:3])]), "at least 4 samples"),
    ("one site", lambda: fit_smoothing_spline([(np.zeros(5), V[:5])]), "2 distinct sites"),
    ("no demos", lambda: fit_smoothing_spline([]), "no demonstrations"),
    ("outside domain", lambda: fit_smoothing_spline([(S, V)], domain=(0.0, 0.9)), "outside the domain"),
    ("bad domain", lambda: fit_smoothing_spline([(S, V)], domain=(1.0, 0.0)), "start < end"),
    ("lam zero", lambda: fit_smoothing_spline([(S, V)], 0.0), "lam must be"),
    ("lam nan", lambda: fit_smoothing_spline([(S, V)], float("nan")), "lam must be"),
    ("n_knots", lambda: fit_smoothing_spline([(S, V)], n_knots=-1), "n_knots"),
    (
        "point shape",
        lambda: fit_smoothing_spline([(S, V)], point_constraints=[(0.5, [0.0, 0.0])]),
        r"point constraint 0: expected shape \(3,\)",
    ),
    ("point outside", lambda: fit_smoothing_spline([(S, V)], point_constraints=[(1.5, V[0])]), "outside"),
    (
        "point twice",
        lambda: fit_smoothing_spline([(S, V)], point_constraints=[(0.5, V[0]), (0.5, V[1])]),
        "same site",
    ),
    ("radius", lambda: fit_smoothing_spline([(S, V)], distance_constraints=[(0.5, V[0], 0.0)]), "radius"),
    (
        "sphere form",
        lambda: fit_smoothing_spline([(S, V)], distance_constraints=[(0.5, V[0])]),
        r"\(s_k, centre_k, radius_k\)",
    ),
    (
        "sphere vs point",
        lambda: fit_smoothing_spline(
            [(S, V)], point_constraints=[(0.5, V[0])], distance_constraints=[(0.5, V[0] + 0.1, 0.01)]
        ),
        "cannot hold",
    ),
    (
        "balls too close",  # feasible, but a 2 cm jump within 2e-9 of the domain is beyond round-off
        lambda: fit_smoothing_spline(
            [(S, V)], 1e-3, distance_constraints=[(0.5, V[5] + 0.01, 1e-6), (0.5 + 2e-9, V[5] - 0.01, 1e-6)]
        ),
        "too close together",
    ),
    ("paper columns", lambda: fit_paper_spline([np.zeros((10, 2))]), r"demo 0: expected an \(N_j, 3\)"),
    ("paper nan", lambda: fit_paper_spline([np.column_stack([S, np.full(10, np.nan), S])]), "finite"),
    ("time constant", lambda: normalised_time(np.ones(5)), "span no time"),
    ("time back", lambda: normalised_time(np.array([0.0, 2.0, 1.0])), r"t\[2\]"),
]


@pytest.mark.parametrize("call, match", [(c, m) for _, c, m in BAD_FITS], ids=[n for n, _, _ in BAD_FITS])
def test_bad_input_raises_spline_error(call, match):
    with pytest.raises(SplineError, match=match) as info:
        call()
    assert isinstance(info.value, PrvdError)


def test_evaluation_outside_the_domain_or_of_a_bad_order_is_refused():
    fit = fit_smoothing_spline([(S, V)], 1e-3)
    assert isinstance(fit, SmoothingSpline) and fit.dim == 3
    with pytest.raises(SplineError, match=r"outside the domain \[0, 1\]"):
        fit(1.01)
    with pytest.raises(SplineError, match="finite"):
        fit(np.nan)
    with pytest.raises(SplineError, match="order"):
        fit.derivative(0.5, order=4)
