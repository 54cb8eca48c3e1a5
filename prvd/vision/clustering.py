"""Colour clustering of pixels: Euclidean k-means, Mahalanobis k-means and the paper's HOS clustering.

All three share one interface, :class:`ColourClusterer`: ``fit`` on an (N, 3) array of RGB
colours, then ``dissimilarity`` (N, c), ``predict`` (N,) or ``predict_image`` (H, W). They
segment the coloured glove markers of a demonstration (Section III of the paper, which
compares exactly these three, Fig. 4).

The HOS (higher-order statistics) similarity is eq. (2) of the paper, a Gram-Charlier A
series of each cluster's colour density; see :class:`HOSClustering` for the exact formula.

Colours are RGB in [0, 255] (uint8 or float). Every method is deterministic for a given
``seed``. Two things keep the cost down without changing a result:

- Pixels of one colour are one point: integer colours (8-bit images) are reduced to the
  distinct colours present, each weighted by its pixel count, before fitting and before
  classifying. A rendered frame holds a few hundred to a few ten thousand distinct colours
  against 307 200 pixels.
- The HOS dissimilarity of every cluster is one polynomial of total degree m in the colour
  (the Gaussian exponent has degree 2, the Gram-Charlier correction degree m), so the fit
  expands each cluster's polynomials once per moment update and evaluates all clusters with
  one matrix product of the pixels' monomials (35 of them for m = 4) by the (35, 2c)
  coefficient matrix, instead of whitening and building Hermite tables per cluster.

Measured on one core in CPU time (``examples/benchmark_tracking.py``, fit on 20 000 pixels of a
640x480 frame, c = 11, then classify the frame; a shared machine, so a spread): on a clean
render HOS takes 1.5-1.6x the time of scikit-learn's KMeans on the same pixels; on a ``lab``
frame (sensor noise, so few equal colours) 2.5-2.9x, where the per-pixel evaluation without
colour bins takes 50x. On noisy pixels HOS's alternation of moments and partitions needs
~50 inner steps (of them a 4-level bin's few thousand colours cost ~0.4 ms a step, most of it
expanding the polynomials) against KMeans's few, and merging a frame's 307 200 pixels into
bins ~6 ms (see :class:`HOSClustering`).
"""

from __future__ import annotations

import functools
import itertools
import math

import numpy as np

from ..errors import PrvdError, UnknownNameError

CLUSTERING_METHODS = ("hos", "mahalanobis", "euclidean")

# Colour data are quantised to integer levels, so a channel variance below the quantisation
# variance 1/12 [level²] carries no information; the relative term keeps the ridge scale-free.
_RIDGE_RELATIVE = 1e-3
_RIDGE_ABSOLUTE = 1.0 / 12.0

# A Gram-Charlier series is truncated and can go negative; the bracket of eq. (2) is clamped
# to this floor so that its logarithm stays finite (at most -log(1e-3) ≈ 6.9 nats of penalty).
_GC_FLOOR = 1e-3

# A cluster needs this many pixels for its covariance to be re-estimated (else it keeps the
# previous one), and this many for its higher-order coefficients (else they are zero, i.e. the
# cluster is modelled as Gaussian): 4th-order sample moments of a few dozen pixels are noise.
_MIN_COV_SAMPLES = 4
_MIN_HOS_SAMPLES = 50

# The HOS loops stop once no centroid moves more than this [level] in a step (see
# HOSClustering): a quarter of a quantisation level, a sixteenth of a colour-table bin.
DEFAULT_TOL = 0.25
# HOS merges 8-bit colours in bins of 4 levels, the resolution of the tracker's colour table
# (prvd.vision.colour_model): a noisy frame's 20 000 pixels are ~20 000 distinct colours but
# a few thousand bins.
HOS_BIN_LEVELS = 4

# Colours binned to at most this many bits a channel are merged through a histogram of every
# bin (2^18 of them for 6 bits) instead of a sort: 2 ms against 18 ms for a 640x480 frame.
_TABLE_BITS = 6
_TABLE_MIN_PIXELS = 1 << 16  # fewer pixels sort faster than a histogram of 2^18 bins is cleared

# Pixels are classified in blocks of this many rows, so temporaries stay in cache.
_CHUNK = 1 << 15


def hermite_e(n: int, x: np.ndarray | float) -> np.ndarray:
    """The probabilists' Hermite polynomial He_n(x).

    Evaluated by the three-term recurrence He_0 = 1, He_1 = x,
    He_{k+1}(x) = x He_k(x) - k He_{k-1}(x). They are orthogonal under the standard normal
    density: E[He_j(Z) He_k(Z)] = k! δ_jk for Z ~ N(0, 1).

    Args:
        n: Order, n >= 0.
        x: Points, any shape (dimensionless).

    Returns:
        He_n(x), float array of the shape of ``x``.

    Raises:
        PrvdError: If ``n`` is negative or not an integer.
    """
    if isinstance(n, bool) or not isinstance(n, (int, np.integer)) or n < 0:
        raise PrvdError(f"Hermite order must be a non-negative integer, got {n!r}")
    x = np.asarray(x, dtype=float)
    prev, cur = np.ones_like(x), x.copy()
    if n == 0:
        return prev
    for k in range(1, n):
        prev, cur = cur, x * cur - k * prev
    return cur


def _hermite_table(order: int, y: np.ndarray) -> np.ndarray:
    """He_0(y) ... He_order(y) stacked on a new leading axis: shape (order + 1, *y.shape)."""
    table = np.empty((order + 1, *y.shape))
    table[0] = 1.0
    if order >= 1:
        table[1] = y
    for k in range(1, order):
        np.multiply(y, table[k], out=table[k + 1])
        table[k + 1] -= k * table[k - 1]
    return table


def multi_indices(order_min: int, order_max: int, dim: int = 3) -> np.ndarray:
    """All multi-indices α ∈ ℕ^dim with order_min <= |α| = Σ α_i <= order_max.

    Sorted by total order, then lexicographically descending, e.g. for order 3 in 3-D:
    (3,0,0), (2,1,0), (2,0,1), (1,2,0), ..., (0,0,3). There are C(n + dim - 1, dim - 1)
    indices of order n (10 of order 3 and 15 of order 4 in 3-D).

    Args:
        order_min: Smallest total order, >= 0.
        order_max: Largest total order, >= order_min.
        dim: Number of variables, >= 1.

    Returns:
        (K, dim) int array, one multi-index a row.

    Raises:
        PrvdError: If the orders or ``dim`` are out of range.
    """
    if not (0 <= order_min <= order_max) or dim < 1:
        raise PrvdError(
            f"multi_indices needs 0 <= order_min <= order_max and dim >= 1, "
            f"got order_min={order_min}, order_max={order_max}, dim={dim}"
        )
    rows = [
        alpha
        for n in range(order_min, order_max + 1)
        for alpha in sorted(itertools.product(range(n + 1), repeat=dim), reverse=True)
        if sum(alpha) == n
    ]
    return np.array(rows, dtype=int).reshape(-1, dim)


def _as_colours(X: np.ndarray, what: str = "X") -> np.ndarray:
    """(N, 3) float64 colours, checked."""
    arr = np.asarray(X)
    if arr.ndim != 2 or arr.shape[1] != 3:
        raise PrvdError(f"{what} must be an (N, 3) array of RGB colours, got shape {arr.shape}")
    if not (np.issubdtype(arr.dtype, np.integer) or np.issubdtype(arr.dtype, np.floating)):
        raise PrvdError(f"{what} must hold numbers (uint8 or float RGB), got dtype {arr.dtype}")
    arr = arr.astype(float, copy=False)
    if not np.all(np.isfinite(arr)):
        raise PrvdError(f"{what} holds NaN or infinite colours")
    return arr


def _ridge(cov: np.ndarray) -> np.ndarray:
    """``cov`` plus the regularising ridge (1e-3 · trace/3 + 1/12) · I, in [level²]."""
    lam = _RIDGE_RELATIVE * np.trace(cov) / 3.0 + _RIDGE_ABSOLUTE
    return cov + lam * np.eye(3)


def _whiteners(covs: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """(c, 3, 3) symmetric inverse square roots R_k^{-1/2} (by eigh) and (c,) log det R_k of a
    stack of SPD covariances."""
    evals, evecs = np.linalg.eigh(covs)
    if not np.all(evals > 0):  # cannot happen after _ridge; a guard against misuse.
        raise PrvdError(f"covariance is not positive definite (eigenvalues {evals.tolist()})")
    W = (evecs / np.sqrt(evals)[:, None, :]) @ np.swapaxes(evecs, 1, 2)
    return W, np.sum(np.log(evals), axis=1)


def _distinct_colours(X: np.ndarray, bin_levels: int = 1) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """The distinct colours of X, their pixel counts and each pixel's colour index.

    Only integer colours in [0, 255] (8-bit images, as uint8 or float) are merged; other data
    is returned as it is, every pixel its own point of weight 1. With ``bin_levels`` > 1
    (a power of two) the colours are merged by bins of that many levels a channel, each bin
    standing at the mean colour of its pixels.

    Returns:
        (U, 3) colours, (U,) counts (float) and (N,) index into the U colours.
    """
    n = len(X)
    if n == 0 or X.min() < 0 or X.max() > 255:
        return X, np.ones(n), np.arange(n)
    levels = X.astype(np.int32)
    if not np.array_equal(levels, X):  # not integer colours
        return X, np.ones(n), np.arange(n)
    shift = int(bin_levels).bit_length() - 1
    q = levels >> shift
    bits = 8 - shift
    code = (q[:, 0] << (2 * bits)) | (q[:, 1] << bits) | q[:, 2]
    if bits <= _TABLE_BITS and n >= _TABLE_MIN_PIXELS:
        # Many pixels in few bins: a histogram over all the bins and a lookup, no sort.
        histogram = np.bincount(code, minlength=1 << (3 * bits))
        codes = np.flatnonzero(histogram)
        counts = histogram[codes].astype(float)
        lookup = np.empty(len(histogram), dtype=np.intp)
        lookup[codes] = np.arange(len(codes))
        inverse = lookup[code]
    else:
        # A plain sort and a binary search: several times faster than np.unique's stable argsort.
        ordered = np.sort(code)
        first = np.flatnonzero(np.concatenate([[True], ordered[1:] != ordered[:-1]]))
        codes = ordered[first]
        counts = np.diff(np.append(first, n)).astype(float)
        inverse = np.searchsorted(codes, code)
    if shift == 0:
        colours = np.stack([codes >> 16, (codes >> 8) & 255, codes & 255], axis=1).astype(float)
    else:
        colours = np.stack([np.bincount(inverse, weights=X[:, ch], minlength=len(codes)) for ch in range(3)],
                           axis=1) / counts[:, None]
    return colours, counts, inverse


def _state_key(labels: np.ndarray, misfit: np.ndarray) -> bytes:
    """A hashable fingerprint of an iteration's partition and misfits (equal arrays, equal keys)."""
    return labels.tobytes() + misfit.tobytes()


def _kmeans_pp(X: np.ndarray, w: np.ndarray, c: int, rng: np.random.Generator) -> np.ndarray:
    """k-means++ seeding (Arthur & Vassilvitskii 2007): (c, 3) centres drawn from X.

    Each colour counts with its weight ``w`` (pixels of that colour), exactly as if its
    pixels were listed one by one.
    """
    centers = np.empty((c, 3))
    cum_w = np.cumsum(w)
    first = int(np.searchsorted(cum_w, rng.random() * cum_w[-1], side="right"))
    centers[0] = X[min(first, len(X) - 1)]
    d2 = np.sum((X - centers[0]) ** 2, axis=1)
    for k in range(1, c):
        mass = d2 * w
        total = mass.sum()
        if total > 0:
            idx = int(np.searchsorted(np.cumsum(mass), rng.random() * total, side="right"))
            idx = min(idx, len(X) - 1)
        else:  # every point coincides with a centre already.
            idx = int(rng.integers(len(X)))
        centers[k] = X[idx]
        d2 = np.minimum(d2, np.sum((X - centers[k]) ** 2, axis=1))
    return centers


def _sq_euclidean(X: np.ndarray, centers: np.ndarray) -> np.ndarray:
    """(N, c) squared Euclidean distances in [level²]."""
    out = np.empty((len(X), len(centers)))
    for k, mu in enumerate(centers):
        diff = X - mu
        out[:, k] = np.einsum("ij,ij->i", diff, diff)
    return out


def _centroids(
    X: np.ndarray, w: np.ndarray, labels: np.ndarray, c: int, misfit: np.ndarray
) -> tuple[np.ndarray, np.ndarray]:
    """Centroids of the partition; an empty cluster is re-seeded at the worst-fitting colour.

    Args:
        X: (N, 3) colours.
        w: (N,) pixel count of each colour.
        labels: (N,) labels in [0, c).
        c: Number of clusters.
        misfit: (N,) dissimilarity of each colour to its own cluster; the colours with the
            largest misfit re-seed the empty clusters, one colour each.

    Returns:
        (c, 3) centres and the (c,) pixel counts (0 for re-seeded clusters).
    """
    counts = np.bincount(labels, weights=w, minlength=c)
    sums = np.stack([np.bincount(labels, weights=w * X[:, ch], minlength=c) for ch in range(3)], axis=1)
    centers = sums / np.maximum(counts, 1e-300)[:, None]
    empty = np.flatnonzero(counts == 0)
    if len(empty):
        worst = np.argsort(-misfit, kind="stable")[: len(empty)]
        centers[empty] = X[worst]
    return centers, counts


def _lloyd(
    X: np.ndarray, w: np.ndarray, centers: np.ndarray, max_iter: int
) -> tuple[np.ndarray, np.ndarray, int]:
    """Lloyd's k-means iterations from ``centers`` until the partition stops changing."""
    c = len(centers)
    d = _sq_euclidean(X, centers)
    labels = np.argmin(d, axis=1)
    n_iter = 0
    while n_iter < max_iter:
        n_iter += 1
        misfit = d[np.arange(len(X)), labels]
        centers, _ = _centroids(X, w, labels, c, misfit)
        d = _sq_euclidean(X, centers)
        new = np.argmin(d, axis=1)
        if np.array_equal(new, labels):
            break
        labels = new
    return centers, labels, n_iter


class ColourClusterer:
    """Base class: a clustering of RGB colours into ``n_clusters`` classes.

    Subclasses implement ``_fit`` and ``_dissimilarity``. After :meth:`fit`,
    ``centers_`` (c, 3) holds the cluster centres in [level] (RGB, 0-255) and ``labels_``
    (N,) the training partition.

    Args:
        n_clusters: Number of clusters c, >= 1 (4 in the paper's experiments).
        seed: Seed of the k-means++ seeding; equal seeds give equal results.
        max_iter: Maximum number of (inner) iterations, >= 1.
    """

    name = "base"
    bin_levels = 1  # colours merged in bins of this many levels (1: only equal colours)

    def __init__(self, n_clusters: int = 4, seed: int = 0, max_iter: int = 100):
        if isinstance(n_clusters, bool) or not isinstance(n_clusters, (int, np.integer)) or n_clusters < 1:
            raise PrvdError(f"n_clusters must be a positive integer, got {n_clusters!r}")
        if isinstance(max_iter, bool) or not isinstance(max_iter, (int, np.integer)) or max_iter < 1:
            raise PrvdError(f"max_iter must be a positive integer, got {max_iter!r}")
        self.n_clusters = int(n_clusters)
        self.seed = int(seed)
        self.max_iter = int(max_iter)
        self.centers_: np.ndarray | None = None
        self.labels_: np.ndarray | None = None
        self.n_iter_: int = 0

    def __repr__(self) -> str:
        return f"{type(self).__name__}(n_clusters={self.n_clusters}, seed={self.seed})"

    # -- public interface -------------------------------------------------------------------

    def fit(self, X: np.ndarray, init_centers: np.ndarray | None = None) -> ColourClusterer:
        """Cluster the colours ``X``.

        Args:
            X: (N, 3) RGB colours in [0, 255], uint8 or float, N >= n_clusters.
            init_centers: Optional (c, 3) initial centres in [level] (e.g. the markers'
                nominal colours); cluster k then starts at ``init_centers[k]``. Without it
                the centres are seeded by k-means++ with ``seed``.

        Returns:
            ``self``, fitted.

        Raises:
            PrvdError: If ``X`` or ``init_centers`` is malformed or X has fewer than c pixels.
        """
        X = _as_colours(X)
        if len(X) < self.n_clusters:
            raise PrvdError(f"cannot make {self.n_clusters} clusters from {len(X)} pixels")
        if init_centers is not None:
            init_centers = _as_colours(init_centers, "init_centers")
            if len(init_centers) != self.n_clusters:
                raise PrvdError(
                    f"init_centers must have shape ({self.n_clusters}, 3), got {init_centers.shape}"
                )
        colours, weights, inverse = _distinct_colours(X, self.bin_levels)
        self.labels_ = self._fit(colours, weights, init_centers)[inverse]
        return self

    def dissimilarity(self, X: np.ndarray) -> np.ndarray:
        """Dissimilarity of each colour to each cluster; lower means more similar.

        Args:
            X: (N, 3) RGB colours in [0, 255].

        Returns:
            (N, c) float array (units depend on the method, see the subclass).

        Raises:
            PrvdError: If the clusterer is not fitted or ``X`` is malformed.
        """
        self._check_fitted()
        return self._chunked_dissimilarity(_as_colours(X))

    def predict(self, X: np.ndarray) -> np.ndarray:
        """(N,) int labels in [0, c): the cluster of least dissimilarity of each colour."""
        self._check_fitted()
        colours, _, inverse = _distinct_colours(_as_colours(X), self.bin_levels)
        out = np.empty(len(colours), dtype=np.intp)
        for start in range(0, len(colours), _CHUNK):
            out[start : start + _CHUNK] = np.argmin(self._dissimilarity(colours[start : start + _CHUNK]),
                                                    axis=1)
        return out[inverse]

    def predict_image(self, image: np.ndarray) -> np.ndarray:
        """Label every pixel of an (H, W, 3) RGB image; returns (H, W) int labels in [0, c)."""
        image = np.asarray(image)
        if image.ndim != 3 or image.shape[2] != 3:
            raise PrvdError(f"image must be an (H, W, 3) RGB array, got shape {image.shape}")
        return self.predict(image.reshape(-1, 3)).reshape(image.shape[:2])

    # -- for subclasses ---------------------------------------------------------------------

    def _fit(self, X: np.ndarray, w: np.ndarray, init_centers: np.ndarray | None) -> np.ndarray:
        """Fits on distinct colours ``X`` (U, 3) of pixel counts ``w`` (U,); returns their labels."""
        raise NotImplementedError

    def _chunked_dissimilarity(self, X: np.ndarray) -> np.ndarray:
        out = np.empty((len(X), self.n_clusters))
        for start in range(0, len(X), _CHUNK):
            out[start : start + _CHUNK] = self._dissimilarity(X[start : start + _CHUNK])
        return out

    def _dissimilarity(self, X: np.ndarray) -> np.ndarray:
        raise NotImplementedError

    def _check_fitted(self) -> None:
        if self.centers_ is None:
            raise PrvdError(f"{type(self).__name__} is not fitted; call fit(X) first")

    def _initial_partition(
        self, X: np.ndarray, w: np.ndarray, init_centers: np.ndarray | None
    ) -> tuple[np.ndarray, np.ndarray]:
        """Step I of the paper: centres by Euclidean distances, each pixel to the nearest.

        With ``init_centers`` these are the centres; otherwise Euclidean k-means from a
        k-means++ seeding gives them.

        Returns:
            (N,) labels and (N,) squared distance of each pixel to its centre in [level²].
        """
        if init_centers is None:
            rng = np.random.default_rng(self.seed)
            init_centers, _, _ = _lloyd(X, w, _kmeans_pp(X, w, self.n_clusters, rng), self.max_iter)
        d = _sq_euclidean(X, init_centers)
        labels = np.argmin(d, axis=1)
        return labels, d[np.arange(len(X)), labels]


class EuclideanKMeans(ColourClusterer):
    """Plain k-means (Lloyd's algorithm): d_k(x) = ||x - μ_k||² in [level²].

    An empty cluster is re-seeded at the pixel farthest from its centre.
    """

    name = "euclidean"

    def _fit(self, X: np.ndarray, w: np.ndarray, init_centers: np.ndarray | None) -> np.ndarray:
        if init_centers is None:
            init_centers = _kmeans_pp(X, w, self.n_clusters, np.random.default_rng(self.seed))
        self.centers_, labels, self.n_iter_ = _lloyd(X, w, init_centers.copy(), self.max_iter)
        return labels

    def _dissimilarity(self, X: np.ndarray) -> np.ndarray:
        return _sq_euclidean(X, self.centers_)


def _gaussians(
    X: np.ndarray,
    w: np.ndarray,
    labels: np.ndarray,
    c: int,
    misfit: np.ndarray,
    previous_covs: np.ndarray | None,
) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Mean, ridged covariance and count of every cluster of a partition.

    A cluster with fewer than ``_MIN_COV_SAMPLES`` pixels keeps its previous covariance,
    or, on the first estimate, takes the pooled within-cluster covariance; an empty
    cluster is re-seeded at the worst-fitting pixel (largest ``misfit``).
    """
    centers, counts = _centroids(X, w, labels, c, misfit)
    diff = X - centers[labels]
    weighted = diff * w[:, None]
    pooled = _ridge(weighted.T @ diff / w.sum())
    covs = np.empty((c, 3, 3))
    for k in range(c):
        if counts[k] >= _MIN_COV_SAMPLES:
            mine = labels == k
            covs[k] = _ridge(weighted[mine].T @ diff[mine] / counts[k])
        else:
            covs[k] = previous_covs[k] if previous_covs is not None else pooled
    return centers, covs, counts


class MahalanobisKMeans(ColourClusterer):
    """k-means with a covariance per cluster (a hard-assignment Gaussian mixture).

    d_k(x) = (x - μ_k)^T R_k^{-1} (x - μ_k) + log det R_k, dimensionless (R_k in [level²]),
    i.e. twice the Gaussian negative log-likelihood minus the constant 3 log 2π. Step I is
    the same as the HOS clustering's (Euclidean k-means, or ``init_centers``), then the means
    and covariances are re-estimated and the pixels reassigned until the partition stops
    changing or ``max_iter`` iterations pass.

    Covariances carry the ridge (1e-3 · trace(R)/3 + 1/12) · I [level²] so that flat-coloured
    (singular) clusters stay invertible; 1/12 is the variance of integer quantisation. A
    cluster with fewer than 4 pixels keeps its previous covariance; an empty one is
    re-seeded at the worst-fitting pixel.

    Attributes:
        centers_: (c, 3) means μ_k in [level].
        covariances_: (c, 3, 3) covariances R_k in [level²] (ridge included).
    """

    name = "mahalanobis"

    def __init__(self, n_clusters: int = 4, seed: int = 0, max_iter: int = 100):
        super().__init__(n_clusters, seed, max_iter)
        self.covariances_: np.ndarray | None = None

    def _fit(self, X: np.ndarray, w: np.ndarray, init_centers: np.ndarray | None) -> np.ndarray:
        c = self.n_clusters
        labels, misfit = self._initial_partition(X, w, init_centers)
        covs = None
        self.n_iter_ = 0
        while self.n_iter_ < self.max_iter:
            self.n_iter_ += 1
            self.centers_, covs, _ = _gaussians(X, w, labels, c, misfit, covs)
            self._set_covariances(covs)
            d = self._chunked_dissimilarity(X)
            new = np.argmin(d, axis=1)
            misfit = d[np.arange(len(X)), new]
            if np.array_equal(new, labels):
                break
            labels = new
        return labels

    def _set_covariances(self, covs: np.ndarray) -> None:
        self.covariances_ = covs
        self._whiteners, self._logdets = _whiteners(covs)

    def _dissimilarity(self, X: np.ndarray) -> np.ndarray:
        out = np.empty((len(X), self.n_clusters))
        for k in range(self.n_clusters):
            y = (X - self.centers_[k]) @ self._whiteners[k]
            out[:, k] = np.einsum("ij,ij->i", y, y) + self._logdets[k]
        return out


class HOSClustering(ColourClusterer):
    """The paper's HOS-based clustering (Section III, eq. 2, Steps I-VII).

    Similarity measure. For cluster k with mean μ_k, covariance R_k [level²] and whitened
    colour y = R_k^{-1/2} (x - μ_k) (symmetric inverse square root, by eigh), the colour
    density is the Gram-Charlier A series

        p_k(x) = N(x; μ_k, R_k) · (1 + Σ_{n=3}^{m} Σ_{|α|=n} (1/α!) E_k[He_α(y)] He_α(y))

    with the multivariate (product) Hermite polynomials He_α(y) = Π_i He_{α_i}(y_i) over the
    multi-indices α ∈ ℕ³ of total order |α| = n, α! = Π_i α_i!, and He_j the probabilists'
    Hermite polynomials (:func:`hermite_e`). Because E[He_α He_β] = α! δ_αβ under N(0, I),
    the coefficients E_k[He_α(y)] are the standardised moment (cumulant, for n <= 5)
    coefficients of the whitened cluster; orders 1 and 2 vanish by whitening. The
    dissimilarity is the negative log density,

        d_k(x) = -log N(x; μ_k, R_k) - log max(1 + C_k(y), 1e-3),
        -log N(x; μ_k, R_k) = ½ yᵀy + ½ log det(2π R_k),

    where C_k(y) is the double sum above. A truncated Gram-Charlier series can go negative,
    so the bracket is clamped to the floor 1e-3. On Gaussian data C_k ≈ 0 and d_k is half the
    :class:`MahalanobisKMeans` dissimilarity plus (3/2) log 2π.

    Mapping onto eq. (2). The paper prints
    "−log N(µ, R)[1 + Σ_{n=3}^{m} E{H_nᵀ(R^{-1/2}(X − µ))} H_n(R^{-1/2}(X − µ))]"; its symbols
    were lost in extraction and its details are deferred to its reference [15], so the
    standard Gram-Charlier form is used: H_n is the vector of all n-th order multivariate
    Hermite polynomials He_α, |α| = n, the expectation E{H_n} is taken over the cluster's
    whitened colours, and the inner product E{H_n}ᵀ H_n over the multi-indices carries the
    1/α! weights that make the expansion exact for the moments up to order m (the basis is
    orthogonal with norms α!). The leading "−log" applies to the whole product.

    Algorithm (Steps of the paper):
        I. Initial centres by Euclidean distances: Euclidean k-means from a k-means++
           seeding, or ``init_centers`` as given; each pixel goes to the nearest centre.
        II. Initialise the joint moments of every cluster (covariance R_k and the Hermite
           coefficients E_k[He_α(y)] of orders 3..m) from that partition.
        III. Recompute the centres μ_k as the centroids of the partitions.
        IV. Reassign every pixel with d_k (R_k and coefficients fixed); repeat III-IV until
           the partition is unchanged or ``max_iter`` inner iterations pass.
        V. Recompute the moments (μ_k, R_k, coefficients) from the partitions.
        VI. Recompute the partitions with d_k; repeat III-VI until unchanged or
           ``max_outer`` outer iterations pass.
        VII. Keep the centres and the moments.

    "Unchanged" means that no cluster's centroid moved by more than ``tol`` [level] with the
    new partition (the partition itself, when ``tol`` = 0). On a noisy background the exact
    partition keeps creeping (a few pixels a step swap between two background clusters, or
    flip back and forth for ever) and the loops would run their full 20 x 10 iterations,
    while a marker's cluster, being small, moves far when it gains or loses pixels. An inner
    loop that returns to a partition it had (with the same misfits) is in a cycle that would
    repeat to ``max_iter``: it stops there with the partition the last step would have
    reached, so the result is that of running every step (a ``lab`` frame: 48 steps instead
    of 78, the same labels).

    Robustness: covariances carry the ridge (1e-3 · trace(R)/3 + 1/12) · I [level²]; a cluster
    with fewer than 4 pixels keeps its previous covariance, an empty one is re-seeded at the
    worst-fitting pixel, and a cluster with fewer than 50 pixels gets zero higher-order
    coefficients (it is treated as Gaussian).

    Evaluation. With ``fast`` (the default) d_k is evaluated as a polynomial: in the scaled
    colour x̃ = (x − 127.5)/127.5 ∈ [−1, 1]³, y = A_k x̃ + b_k is affine, so ½ yᵀy and C_k(y)
    are polynomials of total degree 2 and m in x̃. Their coefficients over the monomials
    x̃^β, |β| <= m, are expanded exactly (products of the affine forms through the Hermite
    recurrence) whenever the moments change, and d_k of all clusters is then one product of
    the pixels' monomials with the stacked coefficients. Cancellation among the expanded
    terms costs at most about 1e-16 · (127.5/σ_min)^m of absolute accuracy (1e-5 for
    σ_min = 0.3 levels, the ridge's floor, and m = 4), far below any decision margin.
    ``fast=False`` evaluates eq. (2) per pixel and cluster as written above (the reference
    the polynomial form is tested against).

    Args:
        n_clusters: Number of clusters c.
        seed: Seed of the k-means++ seeding.
        max_iter: Maximum inner iterations (Steps III-IV) per outer iteration.
        order: Order m of the expansion, >= 3.
        max_outer: Maximum outer iterations (Steps III-VI).
        fast: Evaluate d_k as one polynomial per cluster (see Evaluation).
        tol: Largest centroid move in [level] for a partition to count as unchanged, >= 0.
        bin_levels: 8-bit colours are merged in bins of this many levels a channel (1, 2, 4
            or 8) before fitting and classifying, each bin at its pixels' mean colour: 1 merges
            equal colours only (exact); 4 is the resolution of the tracker's colour table.

    Attributes:
        centers_: (c, 3) means μ_k in [level].
        covariances_: (c, 3, 3) covariances R_k in [level²] (ridge included).
        multi_indices_: (K, 3) multi-indices α of orders 3..m (see :func:`multi_indices`).
        hermite_coefficients_: (c, K) coefficients E_k[He_α(y)], column j for
            ``multi_indices_[j]``.
        n_outer_: Outer iterations run.
    """

    name = "hos"
    _jump_cycles = True  # False runs every cycling inner step (for the tests)

    def __init__(
        self, n_clusters: int = 4, seed: int = 0, max_iter: int = 20, order: int = 4, max_outer: int = 10,
        fast: bool = True, tol: float = DEFAULT_TOL, bin_levels: int = HOS_BIN_LEVELS,
    ):
        super().__init__(n_clusters, seed, max_iter)
        if isinstance(order, bool) or not isinstance(order, (int, np.integer)) or order < 3:
            raise PrvdError(f"HOS order m must be an integer >= 3, got {order!r}")
        if isinstance(max_outer, bool) or not isinstance(max_outer, (int, np.integer)) or max_outer < 1:
            raise PrvdError(f"max_outer must be a positive integer, got {max_outer!r}")
        if isinstance(tol, bool) or not isinstance(tol, (int, float)) or not 0.0 <= tol < math.inf:
            raise PrvdError(f"tol must be a centroid move >= 0 in [level], got {tol!r}")
        if bin_levels not in (1, 2, 4, 8):
            raise PrvdError(f"bin_levels must be 1, 2, 4 or 8 levels a bin, got {bin_levels!r}")
        self.bin_levels = int(bin_levels)
        self.order = int(order)
        self.max_outer = int(max_outer)
        self.fast = bool(fast)
        self.tol = float(tol)
        self.multi_indices_ = multi_indices(3, self.order, 3)
        factorials = np.array([math.factorial(a) for a in range(self.order + 1)], dtype=float)
        self._alpha_factorial = np.prod(factorials[self.multi_indices_], axis=1)
        # The α grouped by (α_0, α_1), to evaluate C as Σ He_α0(y_0) He_α1(y_1) Σ_α2 w_α He_α2(y_2).
        groups: dict[tuple[int, int], list[int]] = {}
        for j, (a0, a1, _) in enumerate(self.multi_indices_):
            groups.setdefault((int(a0), int(a1)), []).append(j)
        self._groups = [(a0, a1, np.array(rows)) for (a0, a1), rows in groups.items()]
        # The α listed group by group, and where each group starts, to sum within the groups.
        self._group_order = np.concatenate([rows for _, _, rows in self._groups])
        self._group_starts = np.cumsum([0] + [len(rows) for _, _, rows in self._groups[:-1]])
        self._group_first = np.array([a0 for a0, _, _ in self._groups])
        self._group_second = np.array([a1 for _, a1, _ in self._groups])
        # Products worth forming: He_0 = 1, and an inner sum of a group of order m is a constant.
        both = (self._group_first > 0) & (self._group_second > 0)
        self._outer_product = np.flatnonzero(both)
        self._outer_first = np.flatnonzero(self._group_second == 0)  # He_α0(y0) alone
        self._outer_second = np.flatnonzero((self._group_first == 0) & (self._group_second > 0))
        degree = self._group_first + self._group_second
        self._correction_product = np.flatnonzero((degree > 0) & (degree < self.order))
        self._correction_outer = np.flatnonzero(degree == self.order)  # the inner sum is a constant
        self._correction_inner = np.flatnonzero(degree == 0)  # the outer product is 1
        self._poly = _polynomials(self.order)
        self._coefficients: np.ndarray | None = None  # (P, 2c) of ½ yᵀy and C_k in x̃
        self._expanded: tuple[np.ndarray, np.ndarray, np.ndarray] | None = None  # what they expand
        self.covariances_: np.ndarray | None = None
        self.hermite_coefficients_: np.ndarray | None = None
        self.n_outer_: int = 0

    def _fit(self, X: np.ndarray, w: np.ndarray, init_centers: np.ndarray | None) -> np.ndarray:
        c = self.n_clusters
        # The monomials of the training colours, once: every assignment is then one product.
        monomials = self._poly.monomials(_scaled(X)) if self.fast else None
        # Step I.
        labels, misfit = self._initial_partition(X, w, init_centers)
        # Step II.
        self._estimate_moments(X, w, labels, misfit, None)
        self.n_iter_ = self.n_outer_ = 0

        # The centroids of the last few partitions: the convergence test's "after" is the next
        # Step III's centroids, and its "before" the last one's unless a cluster was empty (only
        # then does the misfit, which re-seeds it, matter).
        recent: list[tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]] = []

        def centroids(partition: np.ndarray, misfits: np.ndarray) -> np.ndarray:
            for lab, mis, centres, counts in recent:
                if lab is partition and (mis is misfits or counts.all()):
                    return centres
            centres, counts = _centroids(X, w, partition, c, misfits)
            recent.append((partition, misfits, centres, counts))
            del recent[:-3]
            return centres

        def unchanged(new: np.ndarray, old: np.ndarray) -> bool:
            moved = new != old
            if not moved.any():
                return True
            if self.tol == 0.0:
                return False
            before = centroids(old, misfit)
            after = centroids(new, misfit)
            return float(np.max(np.abs(after - before))) <= self.tol

        while self.n_outer_ < self.max_outer:
            self.n_outer_ += 1
            # With the moments fixed, an inner step maps (labels, misfit) to the next pair and
            # nothing else: a pair seen before starts a cycle that repeats to max_iter (noise
            # leaves a few pixels flipping between two clusters), so the loop jumps to the
            # pair the last of the max_iter steps would reach.
            seen = {_state_key(labels, misfit): 0} if self._jump_cycles else None
            states = [(labels, misfit)]
            for step in range(1, self.max_iter + 1):
                # Step III (covariances and coefficients stay fixed in the inner loop).
                self.centers_ = centroids(labels, misfit)
                self._expand()
                # Step IV.
                new, misfit = self._assign(X, monomials)
                self.n_iter_ += 1
                done = unchanged(new, labels)
                labels = new
                if done:
                    break
                if seen is None:
                    continue
                key = _state_key(labels, misfit)
                if key in seen:
                    first = seen[key]
                    labels, misfit = states[first + (self.max_iter - first) % (step - first)]
                    break
                seen[key] = step
                states.append((labels, misfit))
            # Step V.
            self._estimate_moments(X, w, labels, misfit, self.covariances_)
            # Step VI.
            new, misfit = self._assign(X, monomials)
            done = unchanged(new, labels)
            labels = new
            if done:
                break
        # Step VII: centres and moments are the attributes.
        return labels

    def _assign(self, X: np.ndarray, monomials: np.ndarray | None) -> tuple[np.ndarray, np.ndarray]:
        if monomials is not None:
            d = np.empty((len(X), self.n_clusters))
            for start in range(0, len(X), _CHUNK):
                d[start : start + _CHUNK] = self._polynomial_dissimilarity(monomials[start : start + _CHUNK])
        else:
            d = self._chunked_dissimilarity(X)
        labels = np.argmin(d, axis=1)
        return labels, d[np.arange(len(X)), labels]

    def _estimate_moments(
        self, X: np.ndarray, w: np.ndarray, labels: np.ndarray, misfit: np.ndarray,
        previous_covs: np.ndarray | None,
    ) -> None:
        """Means, covariances and Hermite coefficients E_k[He_α(y)] of every cluster."""
        centers, covs, counts = _gaussians(X, w, labels, self.n_clusters, misfit, previous_covs)
        self.centers_ = centers
        self._set_covariances(covs)
        coefs = np.zeros((self.n_clusters, len(self.multi_indices_)))
        a = self.multi_indices_
        for k in range(self.n_clusters):
            if counts[k] >= _MIN_HOS_SAMPLES:
                mine = labels == k
                y = (X[mine] - centers[k]) @ self._whiteners[k]
                table = _hermite_table(self.order, y.T)  # (m+1, 3, n_k)
                basis = table[a[:, 0], 0] * table[a[:, 1], 1] * table[a[:, 2], 2]  # (K, n_k)
                coefs[k] = basis @ w[mine] / counts[k]
        self.hermite_coefficients_ = coefs
        self._expand()

    def _set_covariances(self, covs: np.ndarray) -> None:
        self.covariances_ = covs
        self._whiteners, logdets = _whiteners(covs)
        self._half_logdets = 0.5 * (logdets + 3.0 * math.log(2.0 * math.pi))  # ½ log det(2π R_k)

    def _expand(self) -> None:
        """The coefficients over the monomials of x̃ of ½ yᵀy and C_k(y), every cluster k.

        Within Steps III-IV only the centres move, and after a few steps most clusters keep
        theirs: a cluster whose centre, whitener and coefficients are those of the last
        expansion keeps its columns (every step below works cluster by cluster, so the
        columns come out the same either way)."""
        if not self.fast or self.hermite_coefficients_ is None:
            return
        c = self.n_clusters
        last = self._expanded
        if last is not None and last[0] is self._whiteners and last[1] is self.hermite_coefficients_:
            ks = np.flatnonzero(np.any(self.centers_ != last[2], axis=1))
        else:
            ks = np.arange(c)
            self._coefficients = np.empty((self._poly.P, 2 * c))
        if len(ks):
            quadratic, correction = self._expansion(ks)
            self._coefficients[:, ks] = quadratic.T
            self._coefficients[:, c + ks] = correction.T
        self._expanded = (self._whiteners, self.hermite_coefficients_, self.centers_.copy())

    def _expansion(self, ks: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """(len(ks), P) coefficients of ½ yᵀy and of C_k(y) over the monomials of x̃, clusters ks."""
        P = self._poly
        c = len(ks)
        W = self._whiteners[ks]
        # y = W (x - μ) with x = 127.5 (x̃ + 1): y = A x̃ + b, A = 127.5 W, b = W (127.5 - μ);
        # lin[i, k] is the affine polynomial y_i of cluster k.
        lin = np.zeros((3, c, P.P))
        lin[:, :, 0] = (W * (_OFFSET - self.centers_[ks])[:, None, :]).sum(axis=2).T
        lin[:, :, P.unit] = _SCALE * np.swapaxes(W, 0, 1)
        he = np.stack(P.hermite(lin.reshape(3 * c, P.P))).reshape(self.order + 1, 3, c, P.P)  # He_n(y_i)
        weights = self.hermite_coefficients_[ks] / self._alpha_factorial  # (c, K)
        # C = Σ over the groups (α0, α1) of He_α0(y0) He_α1(y1) · Σ_α2 w_α He_α2(y2), all
        # groups and clusters in two stacked products.
        a = self.multi_indices_[self._group_order]
        terms = weights.T[self._group_order, :, None] * he[a[:, 2], 2]  # (K, c, P): w_α He_α2(y2)
        inner = np.add.reduceat(terms, self._group_starts, axis=0)  # (G, c, P)
        outer = np.empty_like(inner)
        g = self._outer_product
        first, second = he[self._group_first[g], 0], he[self._group_second[g], 1]
        outer[g] = P.mul(first.reshape(-1, P.P), second.reshape(-1, P.P),
                         (self.order - 1, self.order - 1)).reshape(len(g), c, P.P)
        outer[self._outer_first] = he[self._group_first[self._outer_first], 0]
        outer[self._outer_second] = he[self._group_second[self._outer_second], 1]
        g = self._correction_product
        correction = P.mul(outer[g].reshape(-1, P.P), inner[g].reshape(-1, P.P),
                           (self.order - 1, self.order - 1)).reshape(len(g), c, P.P).sum(axis=0)
        g = self._correction_outer
        correction += (outer[g] * inner[g][:, :, :1]).sum(axis=0)
        correction += inner[self._correction_inner].sum(axis=0)
        flat = lin.reshape(3 * c, P.P)
        quadratic = 0.5 * P.mul(flat, flat, (1, 1)).reshape(3, c, P.P).sum(axis=0)
        return quadratic, correction

    def _polynomial_dissimilarity(self, monomials: np.ndarray) -> np.ndarray:
        c = self.n_clusters
        v = monomials @ self._coefficients
        return v[:, :c] + self._half_logdets - np.log(np.maximum(1.0 + v[:, c:], _GC_FLOOR))

    def gram_charlier_correction(self, X: np.ndarray) -> np.ndarray:
        """The unclamped correction C_k(y) of the Gram-Charlier bracket (see the class docs).

        Evaluated per pixel and cluster from the Hermite tables, whatever ``fast`` says.

        Args:
            X: (N, 3) RGB colours in [0, 255].

        Returns:
            (N, c) values of Σ_{n=3}^{m} Σ_{|α|=n} (1/α!) E_k[He_α(y)] He_α(y), dimensionless.

        Raises:
            PrvdError: If the clusterer is not fitted or ``X`` is malformed.
        """
        self._check_fitted()
        X = _as_colours(X)
        out = np.empty((len(X), self.n_clusters))
        for k in range(self.n_clusters):
            for start in range(0, len(X), _CHUNK):
                y = (X[start : start + _CHUNK] - self.centers_[k]) @ self._whiteners[k]
                out[start : start + _CHUNK, k] = self._correction(k, y.T)
        return out

    def _correction(self, k: int, yt: np.ndarray) -> np.ndarray:
        """C_k at whitened colours ``yt`` (3, n): per-axis He_j(y_i) once, then products."""
        table = _hermite_table(self.order, yt)  # (m+1, 3, n)
        weights = self.hermite_coefficients_[k] / self._alpha_factorial
        out = np.zeros(yt.shape[1])
        a2 = self.multi_indices_[:, 2]
        for a0, a1, rows in self._groups:
            if not np.any(weights[rows]):
                continue
            inner = weights[rows] @ table[a2[rows], 2]
            inner *= table[a0, 0]
            inner *= table[a1, 1]
            out += inner
        return out

    def _dissimilarity(self, X: np.ndarray) -> np.ndarray:
        if self.fast:
            return self._polynomial_dissimilarity(self._poly.monomials(_scaled(X)))
        return self._direct_dissimilarity(X)

    def _direct_dissimilarity(self, X: np.ndarray) -> np.ndarray:
        """d_k per pixel and cluster from the whitened colours and Hermite tables (eq. 2 as written)."""
        out = np.empty((len(X), self.n_clusters))
        for k in range(self.n_clusters):
            yt = ((X - self.centers_[k]) @ self._whiteners[k]).T  # (3, n), R^{-1/2} symmetric.
            bracket = 1.0 + self._correction(k, yt)
            out[:, k] = (
                0.5 * np.einsum("in,in->n", yt, yt)
                + self._half_logdets[k]
                - np.log(np.maximum(bracket, _GC_FLOOR))
            )
        return out


# The polynomial form works in x̃ = (x - _OFFSET) / _SCALE, the RGB cube mapped onto [-1, 1]³, so
# that no monomial of a colour exceeds 1 in magnitude.
_OFFSET = 127.5
_SCALE = 127.5


def _scaled(X: np.ndarray) -> np.ndarray:
    return (X - _OFFSET) / _SCALE


class _Polynomials:
    """Polynomials of total degree <= m in 3 variables, many at once.

    A polynomial is its coefficient vector over the monomials x^β of :func:`multi_indices`
    (0, m) (P = C(m + 3, 3) of them); a stack of c polynomials is a (c, P) array. Products
    whose degree would exceed m are never formed here (every product below is of Hermite
    polynomials whose orders add up to at most m).
    """

    def __init__(self, order: int):
        self.order = order
        self.exponents = multi_indices(0, order)
        index = {tuple(int(v) for v in e): i for i, e in enumerate(self.exponents)}
        self.P = len(self.exponents)
        self.unit = [index[tuple(int(i == j) for j in range(3))] for i in range(3)]
        left, right, target = [], [], []
        for i, a in enumerate(self.exponents):
            for j, b in enumerate(self.exponents):
                s = tuple(int(v) for v in a + b)
                if sum(s) <= order:
                    left.append(i)
                    right.append(j)
                    target.append(index[s])
        # The pairs sorted by the monomial they make, so that a product is one sum over runs
        # of pairs; per bound on the factors' degrees, only the pairs that can be non-zero.
        degree = self.exponents.sum(axis=1)
        left, right, target = np.array(left), np.array(right), np.array(target)
        self._pairs = {}
        for da in range(order + 1):
            for db in range(order + 1):
                keep = (degree[left] <= da) & (degree[right] <= db)
                order_ = np.argsort(target[keep], kind="stable")
                made = target[keep][order_]
                targets = np.unique(made)
                self._pairs[da, db] = (left[keep][order_], right[keep][order_],
                                       np.searchsorted(made, targets), targets)

    def affine(self, constant: np.ndarray, linear: np.ndarray) -> np.ndarray:
        """(c, P) polynomials constant + linear @ x from (c,) and (c, 3)."""
        out = np.zeros((len(constant), self.P))
        out[:, 0] = constant
        out[:, self.unit] = linear
        return out

    def mul(self, a: np.ndarray, b: np.ndarray, degrees: tuple[int, int] | None = None) -> np.ndarray:
        """(c, P) products of two (c, P) stacks, of total degrees at most ``degrees`` if given."""
        left, right, starts, targets = self._pairs[degrees or (self.order, self.order)]
        sums = np.add.reduceat(a[:, left] * b[:, right], starts, axis=1)
        if len(targets) == self.P:
            return sums
        out = np.zeros((len(a), self.P))
        out[:, targets] = sums
        return out

    def hermite(self, y: np.ndarray) -> list[np.ndarray]:
        """He_0(y) ... He_m(y) of a stack of affine polynomials y (c, P), by the recurrence."""
        one = np.zeros_like(y)
        one[:, 0] = 1.0
        out = [one, y]
        for n in range(1, self.order):
            out.append(self.mul(y, out[n], (1, n)) - n * out[n - 1])
        return out

    def monomials(self, X: np.ndarray) -> np.ndarray:
        """(N, P) values of every monomial at points (N, 3)."""
        powers = np.empty((self.order + 1, 3, len(X)))
        powers[0] = 1.0
        powers[1] = X.T
        for n in range(2, self.order + 1):
            np.multiply(powers[n - 1], X.T, out=powers[n])
        e = self.exponents
        return (powers[e[:, 0], 0] * powers[e[:, 1], 1] * powers[e[:, 2], 2]).T


@functools.cache
def _polynomials(order: int) -> _Polynomials:
    """The :class:`_Polynomials` of an order, built once (its product tables take ~7 ms)."""
    return _Polynomials(order)


_CLASSES: dict[str, type[ColourClusterer]] = {
    "hos": HOSClustering,
    "mahalanobis": MahalanobisKMeans,
    "euclidean": EuclideanKMeans,
}


def make_clusterer(method: str, n_clusters: int = 4, **kwargs) -> ColourClusterer:
    """A clusterer by name.

    Args:
        method: One of :data:`CLUSTERING_METHODS`: "hos", "mahalanobis" or "euclidean".
        n_clusters: Number of clusters c.
        **kwargs: Constructor arguments of the class (``seed``, ``max_iter``, and for "hos"
            ``order`` and ``max_outer``).

    Returns:
        An unfitted :class:`ColourClusterer`.

    Raises:
        UnknownNameError: If ``method`` is not a known method.
    """
    try:
        cls = _CLASSES[method]
    except (KeyError, TypeError):
        raise UnknownNameError("clustering method", method, CLUSTERING_METHODS) from None
    return cls(n_clusters=n_clusters, **kwargs)


__all__ = [
    "CLUSTERING_METHODS",
    "ColourClusterer",
    "EuclideanKMeans",
    "HOSClustering",
    "MahalanobisKMeans",
    "hermite_e",
    "make_clusterer",
    "multi_indices",
]
