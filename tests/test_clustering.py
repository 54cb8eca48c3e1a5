"""Colour clustering: Hermite polynomials, the Gram-Charlier HOS measure (eq. 2), k-means."""

import itertools
import math

import numpy as np
import pytest
from numpy.polynomial import hermite_e as npherm
from scipy import stats

from prvd.errors import PrvdError, UnknownNameError
from prvd.vision.clustering import (
    CLUSTERING_METHODS,
    EuclideanKMeans,
    HOSClustering,
    MahalanobisKMeans,
    hermite_e,
    make_clusterer,
    multi_indices,
)


def accuracy(labels: np.ndarray, truth: np.ndarray, c: int) -> float:
    """Fraction of pixels labelled correctly under the best matching of cluster ids."""
    return max(np.mean(np.asarray(p)[labels] == truth) for p in itertools.permutations(range(c)))


# -- Hermite polynomials ----------------------------------------------------------------------


def test_hermite_e_matches_closed_forms_recurrence_and_numpy():
    x = np.linspace(-4.0, 4.0, 41)
    closed = {0: np.ones_like(x), 1: x, 2: x**2 - 1, 3: x**3 - 3 * x, 4: x**4 - 6 * x**2 + 3}
    for n, expected in closed.items():
        np.testing.assert_allclose(hermite_e(n, x), expected, atol=1e-12)
    for n in range(1, 11):
        np.testing.assert_allclose(
            hermite_e(n + 1, x), x * hermite_e(n, x) - n * hermite_e(n - 1, x), rtol=1e-12, atol=1e-9
        )
        np.testing.assert_allclose(hermite_e(n, x), npherm.hermeval(x, [0] * n + [1]), rtol=1e-10, atol=1e-8)


def test_hermite_e_orthogonal_under_standard_normal():
    # Gauss-HermiteE quadrature with 12 nodes is exact for degree <= 23 under exp(-x²/2).
    nodes, weights = npherm.hermegauss(12)
    weights = weights / math.sqrt(2 * math.pi)
    table = np.stack([hermite_e(n, nodes) for n in range(8)])
    gram = (table * weights) @ table.T
    np.testing.assert_allclose(gram, np.diag([math.factorial(n) for n in range(8)]), atol=1e-9)


def test_product_hermite_orthogonal_under_standard_normal_3d():
    # E[He_α(Z) He_β(Z)] = α! δ_αβ for Z ~ N(0, I₃), by the tensor-product quadrature.
    nodes, weights = npherm.hermegauss(6)
    weights = weights / math.sqrt(2 * math.pi)
    grid = np.array(list(itertools.product(range(6), repeat=3)))
    z = nodes[grid]  # (216, 3)
    w = np.prod(weights[grid], axis=1)
    alphas = multi_indices(0, 4)
    assert len(alphas) == math.comb(4 + 3, 3)  # all 35 monomial degrees <= 4 in 3-D
    basis = np.stack(
        [np.prod([hermite_e(int(a), z[:, i]) for i, a in enumerate(al)], axis=0) for al in alphas]
    )
    gram = (basis * w) @ basis.T
    alpha_factorial = [math.prod(math.factorial(int(a)) for a in al) for al in alphas]
    np.testing.assert_allclose(gram, np.diag(alpha_factorial), atol=1e-9)


def test_multi_indices_counts_and_orders():
    idx = multi_indices(3, 5)
    assert len(idx) == math.comb(5, 2) + math.comb(6, 2) + math.comb(7, 2)
    assert len({tuple(r) for r in idx}) == len(idx)
    assert np.all(np.diff(idx.sum(axis=1)) >= 0)
    assert set(idx.sum(axis=1)) == {3, 4, 5}


# -- The HOS measure on Gaussian and on skewed data ---------------------------------------------


def _gaussian_pair(n: int, seed: int):
    rng = np.random.default_rng(seed)
    cov_a = np.array([[60.0, 20.0, 5.0], [20.0, 40.0, -8.0], [5.0, -8.0, 25.0]])
    cov_b = np.array([[30.0, -6.0, 0.0], [-6.0, 20.0, 4.0], [0.0, 4.0, 50.0]])
    a = rng.multivariate_normal([60.0, 60.0, 160.0], cov_a, n)
    b = rng.multivariate_normal([190.0, 150.0, 60.0], cov_b, n)
    return np.vstack([a, b]), np.array([[60.0, 60.0, 160.0], [190.0, 150.0, 60.0]])


def test_hos_correction_vanishes_on_gaussian_data():
    n = 20_000
    X, init = _gaussian_pair(n, seed=3)
    hos = HOSClustering(n_clusters=2, order=4).fit(X, init_centers=init)
    maha = MahalanobisKMeans(n_clusters=2).fit(X, init_centers=init)
    assert np.array_equal(np.bincount(hos.labels_), [n, n])
    np.testing.assert_allclose(hos.centers_, maha.centers_, atol=1e-9)
    np.testing.assert_allclose(hos.covariances_, maha.covariances_, atol=1e-9)

    # Under N(0, I) the He_α(y) are uncorrelated with mean 0 and variance α!, so the sample
    # coefficients are c_α = sqrt(α!/n) z_α with z ≈ N(0, I_K): each within 5 standard errors,
    # and |z|² below the 1 - 1e-4 quantile of χ²_K.
    alpha_factorial = np.array([math.prod(math.factorial(int(a)) for a in al) for al in hos.multi_indices_])
    K = len(alpha_factorial)
    r = math.sqrt(stats.chi2.ppf(1 - 1e-4, K))
    for coef in hos.hermite_coefficients_:
        z = coef / np.sqrt(alpha_factorial / n)
        assert np.all(np.abs(z) < 5)
        assert np.linalg.norm(z) < r

    # Then d_HOS = -log N(x; μ, R) - log(1 + C) = ½ d_Mahalanobis + (3/2) log 2π - log(1 + C)
    # with C(y) = Σ_α z_α He_α(y) / sqrt(α! n), so |C(y)| <= |z| s(y) <= r s(y) by Cauchy-Schwarz,
    # s(y)² = Σ_α He_α(y)² / (α! n).
    for k in range(2):
        Xq = X[hos.labels_ == k][::5]
        d_hos = hos.dissimilarity(Xq)[:, k]
        d_gauss = 0.5 * maha.dissimilarity(Xq)[:, k] + 1.5 * math.log(2 * math.pi)
        # The same symmetric whitening y = R^{-1/2}(x - μ) as the clusterer.
        evals, evecs = np.linalg.eigh(hos.covariances_[k])
        y = (Xq - hos.centers_[k]) @ (evecs / np.sqrt(evals)) @ evecs.T
        he = np.stack([hermite_e(j, y) for j in range(5)])  # (5, N, 3)
        a = hos.multi_indices_
        basis = he[a[:, 0], :, 0] * he[a[:, 1], :, 1] * he[a[:, 2], :, 2]  # (K, N)
        bound = r * np.sqrt((1 / (alpha_factorial * n)) @ basis**2)
        inside = bound < 0.5
        assert inside.mean() > 0.9
        gap = np.abs(d_hos - d_gauss)
        assert np.all(gap[inside] <= -np.log1p(-bound[inside]) + 1e-9)
        # Typically |C| ~ s(y) ~ sqrt(K/n).
        assert np.median(gap) < math.sqrt(K / n)


def test_hos_coefficients_are_skewness_and_excess_kurtosis():
    # For a whitened gamma(k) variable E[He_3] = skewness 2/√k and E[He_4] = excess kurtosis 6/k.
    n, k = 40_000, 8.0
    rng = np.random.default_rng(5)
    X = np.column_stack([100 + 6 * rng.gamma(k, 1.0, n), rng.normal(90, 5, n), rng.normal(90, 5, n)])
    hos = HOSClustering(n_clusters=1, order=4).fit(X)
    row = {tuple(int(a) for a in al): j for j, al in enumerate(hos.multi_indices_)}
    coef = hos.hermite_coefficients_[0]
    # Standard errors of sample skewness and kurtosis (Gaussian-approximation 6/n and 24/n,
    # inflated x4 for the gamma's heavier tails).
    assert abs(coef[row[3, 0, 0]] - 2 / math.sqrt(k)) < 5 * math.sqrt(4 * 6 / n)
    assert abs(coef[row[4, 0, 0]] - 6 / k) < 5 * math.sqrt(4 * 24 / n)
    for alpha in [(0, 3, 0), (0, 0, 3), (1, 1, 1), (2, 1, 0), (0, 4, 0), (2, 2, 0)]:
        assert abs(coef[row[alpha]]) < 5 * math.sqrt(4 * math.prod(map(math.factorial, alpha)) / n)


def test_hos_density_integrates_to_one():
    # Every Hermite term of order >= 1 integrates to 0 against N(μ, R), so ∫ exp(-d_k) dx = 1
    # (up to the clamp, which a mildly skewed cluster barely reaches).
    rng = np.random.default_rng(2)
    n = 20_000
    X = np.column_stack([80 + 4 * rng.gamma(6.0, 1.0, n), rng.normal(90, 6, n), rng.normal(120, 4, n)])
    hos = HOSClustering(n_clusters=1).fit(X)
    sd = np.sqrt(np.diag(hos.covariances_[0]))
    axes = [np.linspace(m - 7 * s, m + 7 * s, 61) for m, s in zip(hos.centers_[0], sd)]
    grid = np.stack(np.meshgrid(*axes, indexing="ij"), axis=-1).reshape(-1, 3)
    cell = np.prod([ax[1] - ax[0] for ax in axes])
    mass = np.sum(np.exp(-hos.dissimilarity(grid)[:, 0])) * cell
    assert abs(mass - 1.0) < 0.02


def _skewed_pair(n: int, seed: int):
    """A dim marker with a shadow tail (left-skewed R) beside a bright one with a highlight tail.

    The bright cluster B is gamma(2) shaded along R: its density rises from a hard edge at
    R ≈ 119, right where the dim cluster A sits. A Gaussian fit of B puts much mass across
    A (the Gaussian is symmetric about B's mean 140), the skewed fit does not.
    """
    rng = np.random.default_rng(seed)
    r_a = 120 - 3 / math.sqrt(3) * (rng.gamma(3.0, 1.0, n) - 3)  # mean 120, sd 3, skew -1.15
    r_b = 140 + 15 / math.sqrt(2) * (rng.gamma(2.0, 1.0, n) - 2)  # mean 140, sd 15, skew +1.41
    a = np.column_stack([r_a, rng.normal(90, 4, n), rng.normal(90, 4, n)])
    b = np.column_stack([r_b, rng.normal(90, 4, n), rng.normal(90, 4, n)])
    X = np.clip(np.vstack([a, b]), 0, 255)
    return X, np.repeat([0, 1], n), np.array([[120.0, 90.0, 90.0], [140.0, 90.0, 90.0]])


@pytest.mark.parametrize("seeded", [True, False])
def test_hos_beats_mahalanobis_on_skewed_colours(seeded):
    X, truth, init = _skewed_pair(2000, seed=0)
    init = init if seeded else None
    acc = {m: accuracy(make_clusterer(m, 2).fit(X, init).predict(X), truth, 2) for m in CLUSTERING_METHODS}
    assert acc["hos"] - acc["mahalanobis"] > 0.01
    assert acc["mahalanobis"] > acc["euclidean"]

    # Neither beats the Bayes classifier of the true densities (a check of the data, too).
    g_a = stats.gamma(3.0, scale=1 / math.sqrt(3))
    g_b = stats.gamma(2.0, scale=1 / math.sqrt(2))
    log_a = g_a.logpdf((120 - X[:, 0]) / 3 + 3 / math.sqrt(3)) - math.log(3)
    log_b = g_b.logpdf((X[:, 0] - 140) / 15 + 2 / math.sqrt(2)) - math.log(15)
    bayes = np.mean((log_b > log_a).astype(int) == truth)
    assert acc["hos"] <= bayes + 0.01


# -- k-means --------------------------------------------------------------------------------


def test_euclidean_kmeans_recovers_separated_centres():
    rng = np.random.default_rng(7)
    centres = np.array([[40.0, 40.0, 200.0], [200.0, 40.0, 40.0], [40.0, 200.0, 40.0], [200.0, 200.0, 200.0]])
    n, sd = 1500, 6.0
    X = np.vstack([rng.normal(c, sd, (n, 3)) for c in centres])
    km = EuclideanKMeans(n_clusters=4, seed=1).fit(X)
    order = [int(np.argmin(np.sum((km.centers_ - c) ** 2, axis=1))) for c in centres]
    assert sorted(order) == [0, 1, 2, 3]
    # Each centre is a mean of n points: standard error sd/√n per channel; allow 5 of them.
    np.testing.assert_allclose(km.centers_[order], centres, atol=5 * sd / math.sqrt(n))
    assert accuracy(km.labels_, np.repeat(np.arange(4), n), 4) == 1.0


def test_mahalanobis_beats_euclidean_on_elongated_clusters():
    # A cluster elongated along R (sd 25) next to a compact one 60 levels away on R: the
    # Euclidean bisector cuts A's tail (Φ(-1.2) ≈ 11% of A), the Mahalanobis boundary does not.
    rng = np.random.default_rng(0)
    n = 2000
    a = rng.normal([100.0, 100.0, 100.0], [25.0, 3.0, 3.0], (n, 3))
    b = rng.normal([160.0, 100.0, 100.0], [3.0, 3.0, 3.0], (n, 3))
    X, truth = np.vstack([a, b]), np.repeat([0, 1], n)
    acc_e = accuracy(EuclideanKMeans(2).fit(X).predict(X), truth, 2)
    acc_m = accuracy(MahalanobisKMeans(2).fit(X).predict(X), truth, 2)
    assert acc_e < 0.95
    assert acc_m > 0.98
    assert acc_m - acc_e > 0.05


# -- interface, robustness, determinism ------------------------------------------------------


def test_make_clusterer_unknown_name_lists_valid_methods():
    with pytest.raises(UnknownNameError) as err:
        make_clusterer("kmedoids")
    assert "euclidean, hos, mahalanobis" in str(err.value)
    assert isinstance(err.value, PrvdError)
    for name, cls in zip(CLUSTERING_METHODS, (HOSClustering, MahalanobisKMeans, EuclideanKMeans)):
        assert type(make_clusterer(name, 3)) is cls


@pytest.mark.parametrize("method", CLUSTERING_METHODS)
def test_same_seed_same_labels(method):
    X, _, _ = _skewed_pair(1500, seed=4)
    X = np.vstack([X, np.random.default_rng(9).uniform(0, 255, (1500, 3))])
    first = make_clusterer(method, 4, seed=11).fit(X)
    second = make_clusterer(method, 4, seed=11).fit(X)
    assert np.array_equal(first.labels_, second.labels_)
    assert np.array_equal(first.centers_, second.centers_)
    assert np.array_equal(first.predict(X), first.labels_)


@pytest.mark.parametrize("method", CLUSTERING_METHODS)
def test_empty_and_flat_clusters_stay_finite(method):
    # One cluster is a single flat colour (singular covariance, uint8 input) and one initial
    # centre is far from every pixel (an empty cluster at the start).
    rng = np.random.default_rng(1)
    flat = np.tile(np.array([[250, 10, 10]], dtype=np.uint8), (300, 1))
    noisy = np.clip(rng.normal([60, 120, 60], 8, (1200, 3)), 0, 255).astype(np.uint8)
    X = np.vstack([flat, noisy])
    init = np.array([[250.0, 10.0, 10.0], [60.0, 120.0, 60.0], [0.0, 0.0, 255.0]])
    model = make_clusterer(method, 3).fit(X, init_centers=init)
    d = model.dissimilarity(X)
    assert np.all(np.isfinite(d)) and np.all(np.isfinite(model.centers_))
    labels = model.predict(X)
    assert np.all(labels[:300] == labels[0])
    assert not np.any(np.isin(labels[300:], labels[0]))
    image = X[:1500].reshape(30, 50, 3)
    assert np.array_equal(model.predict_image(image), labels[:1500].reshape(30, 50))


def test_bad_input_raises_prvd_errors():
    with pytest.raises(PrvdError, match=r"\(N, 3\)"):
        EuclideanKMeans(2).fit(np.zeros((10, 4)))
    with pytest.raises(PrvdError, match="not fitted"):
        HOSClustering(2).predict(np.zeros((10, 3)))
    with pytest.raises(PrvdError, match="order"):
        HOSClustering(2, order=2)
    with pytest.raises(PrvdError, match="init_centers"):
        MahalanobisKMeans(2).fit(np.random.default_rng(0).uniform(0, 255, (50, 3)), np.zeros((3, 3)))
    with pytest.raises(PrvdError, match="NaN"):
        EuclideanKMeans(2).fit(np.full((10, 3), np.nan))


# -- the fast paths: distinct colours and the polynomial form ------------------------------------


def _three_clusters(seed: int):
    """Integer colours: a flat one (σ at the ridge's floor, √(1/12) level), a left-skewed and a
    right-skewed one, and their initial centres."""
    rng = np.random.default_rng(seed)
    n = 3000
    flat = np.tile([[250.0, 12.0, 10.0]], (400, 1))
    a = np.column_stack([120 - 3 * (rng.gamma(3.0, 1.0, n) - 3), rng.normal(90, 4, n), rng.normal(90, 4, n)])
    b = np.column_stack([140 + 10 * (rng.gamma(2.0, 1.0, n) - 2), rng.normal(60, 3, n),
                         rng.normal(200, 6, n)])
    X = np.clip(np.round(np.vstack([flat, a, b])), 0, 255)
    return X, np.array([[250.0, 12.0, 10.0], [120.0, 90.0, 90.0], [140.0, 60.0, 200.0]])


def test_polynomial_form_equals_eq2_evaluated_per_pixel():
    X, init = _three_clusters(0)
    hos = HOSClustering(3).fit(X, init_centers=init)
    assert np.any(hos.hermite_coefficients_ != 0)
    queries = np.vstack([X, np.random.default_rng(1).uniform(0, 255, (4000, 3))])
    fast = hos.dissimilarity(queries)
    direct = HOSClustering._direct_dissimilarity(hos, queries)
    # Cancellation among the expanded monomial terms (class docs): each of the P = 35 terms is at
    # most |coefficient| <= (127.5/σ_min)^4 in magnitude (|x̃| <= 1), each rounded to ~1e-16.
    sigma_min = float(np.sqrt(np.linalg.eigvalsh(hos.covariances_).min()))
    bound = 35 * 1e-16 * (127.5 / sigma_min) ** 4
    assert np.max(np.abs(fast - direct)) <= bound, (np.max(np.abs(fast - direct)), bound)
    assert np.array_equal(np.argmin(fast, axis=1), np.argmin(direct, axis=1))
    # And the whole fit: the same partition and moments with either evaluation.
    slow = HOSClustering(3, fast=False).fit(X, init_centers=init)
    # Colours merged by 4-level bins move no centre by more than a fraction of a bin and leave
    # the partition of these well-separated clusters as it is.
    binned = HOSClustering(3, bin_levels=4).fit(X, init_centers=init)
    exact = HOSClustering(3, bin_levels=1).fit(X, init_centers=init)
    assert np.array_equal(binned.labels_, exact.labels_)
    np.testing.assert_allclose(binned.centers_, exact.centers_, atol=0.5)
    assert np.array_equal(slow.labels_, hos.labels_)
    np.testing.assert_allclose(slow.hermite_coefficients_, hos.hermite_coefficients_, atol=1e-9)


@pytest.mark.parametrize("method", CLUSTERING_METHODS)
def test_pixels_of_one_colour_weigh_as_many(method):
    # Integer colours are merged into distinct colours with counts; shifted by half a level
    # they are not (no colour is an integer), so both fits must agree up to the shift.
    X, init = _three_clusters(2)
    exact = {"bin_levels": 1} if method == "hos" else {}  # equal colours only
    merged = make_clusterer(method, 3, **exact).fit(X, init_centers=init)
    listed = make_clusterer(method, 3, **exact).fit(X + 0.5, init_centers=init + 0.5)
    assert np.array_equal(merged.labels_, listed.labels_)
    np.testing.assert_allclose(merged.centers_ + 0.5, listed.centers_, atol=1e-9)
    if method != "euclidean":
        np.testing.assert_allclose(merged.covariances_, listed.covariances_, atol=1e-9)
    assert np.array_equal(merged.predict(X), listed.predict(X + 0.5))


def test_hos_cycle_jump_gives_the_partition_of_every_step():
    """Broad overlapping clusters leave the inner loop cycling; jumping to the cycle's last
    step must reach the partition and moments that running every step reaches, in fewer."""
    rng = np.random.default_rng(4)
    centres = rng.uniform(60, 195, (4, 3))
    X = np.clip(np.round(np.concatenate([rng.normal(c, 30, (500, 3)) for c in centres])), 0, 255)
    jumped = HOSClustering(8, seed=0).fit(X)
    stepped = HOSClustering(8, seed=0)
    stepped._jump_cycles = False
    stepped.fit(X)
    assert jumped.n_iter_ < stepped.n_iter_
    np.testing.assert_array_equal(jumped.labels_, stepped.labels_)
    np.testing.assert_array_equal(jumped.centers_, stepped.centers_)
    np.testing.assert_array_equal(jumped.hermite_coefficients_, stepped.hermite_coefficients_)


@pytest.mark.parametrize(("bin_levels", "n"), [(1, 5000), (4, 5000), (4, 70000)])
def test_distinct_colours_match_numpy_unique(bin_levels, n):
    """The histogram (4-level bins, a frame's worth of pixels) and sort paths both give
    np.unique's bins, counts and inverse, and each bin's mean colour."""
    from prvd.vision.clustering import _distinct_colours

    X = np.random.default_rng(1).integers(0, 256, (n, 3)).astype(float)
    colours, counts, inverse = _distinct_colours(X, bin_levels)
    q = X.astype(int) // bin_levels
    codes, ref_inverse, ref_counts = np.unique(q[:, 0] * 65536 + q[:, 1] * 256 + q[:, 2],
                                               return_inverse=True, return_counts=True)
    np.testing.assert_array_equal(inverse, ref_inverse)
    np.testing.assert_array_equal(counts, ref_counts)
    sums = np.stack([np.bincount(ref_inverse, weights=X[:, ch]) for ch in range(3)], axis=1)
    means = sums / ref_counts[:, None]
    np.testing.assert_allclose(colours, means, rtol=0, atol=1e-9)


def test_hos_expansion_of_moved_clusters_equals_a_full_expansion():
    """Within Steps III-IV only the clusters whose centres moved are expanded again; their
    columns, and the others kept, must be those a full expansion gives, bit for bit."""
    rng = np.random.default_rng(2)
    X = np.clip(np.round(np.concatenate([rng.normal(m, 12, (400, 3)) for m in (60, 130, 200)])), 0, 255)
    h = HOSClustering(3, seed=0).fit(X)
    centres = h.centers_.copy()
    centres[1] += [0.7, -0.3, 0.2]
    h.centers_ = centres
    h._expand()  # the moved cluster only
    partial = h._coefficients.copy()
    h._expanded = None
    h._expand()  # every cluster
    np.testing.assert_array_equal(partial, h._coefficients)
