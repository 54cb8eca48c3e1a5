"""Comparing colour clustering methods on synthetic demos against the truth masks.

Every method is fitted on the same pixel sample of each demo's first stereo pair, with the
same number of clusters and the same initial centres (the markers' nominal colours and
Euclidean k-means background seeds), then classifies every pixel of the same frames with
the fitted clusterer itself (no lookup table). Scores per method and marker: pixel
precision, recall, F1 and IoU against the truth masks, the distance between the centroids
of the largest detected blob and of the truth mask in [px], and the time to classify one
frame.

Demo sets of several imaging conditions are compared condition by condition
(:func:`compare_by_condition`): demo dirs are grouped by the conditions their ``meta.json``
records (``conditions``' ``name``, a preset such as ``clean``, ``lab`` or ``hard`` or the
conditions file's name; a demo without one is ``clean``), and each group gets its own table
and figure.

The outside baseline, scikit-learn's ``GaussianMixture`` (``sklearn-gmm``), is set up on the
same footing as the others:

- the same number of components as the others have clusters, full covariances, and EM runs
  whose first starts from the shared centres: each sample given to its nearest centre (the
  others' Step I), with that partition's weights and covariances. Given only ``means_init``,
  sklearn takes the weights and covariances from an unrelated k-means partition numbered at
  random, so the component seeded at a marker's colour starts with, say, the table's
  covariance and swaps places or collapses: that gave F1 0.01–0.09 on the middle and wrist
  markers of the default set;
- ``GMM_N_INIT - 1`` further runs keep the markers' seeds and draw the background seeds anew
  (k-means++ over the samples nearest a background seed); the run with the highest mean
  log-likelihood is kept;
- covariances carry the quantisation variance 1/12 [level²] (``reg_covar``), the others'
  ridge: a flat rendered colour would otherwise hold a collapsed component;
- each component belongs to the shared initial centre nearest its mean, so the mixture has
  one class per centre, the class seeded at a marker's colour is that marker's, and a pixel
  goes to the class of largest posterior summed over its components (EM may spend two
  components on one marker, its lit and its shaded side).

Every method runs on one core (BLAS limited to one thread) and classifies each distinct
colour of a frame once, so the times compare. On the default set (``prvd generate``
defaults, 5 demos, 6 frames each) the GMM's four EM runs fit in well under a second per
demo, and a frame took it 1.3–2.5 times as long as the others (two runs on a busy 2-core
machine).
"""

from __future__ import annotations

import csv
import time
from collections.abc import Callable, Sequence
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from ..demo import DemoReader
from ..errors import DatasetError, PrvdError
from .blobs import find_blobs
from .clustering import CLUSTERING_METHODS, make_clusterer
from .colour_model import MarkerColourModel

BASELINE = "sklearn-gmm"
DEFAULT_CONDITION = "clean"  # a demo whose meta.json records no conditions


# The baseline's setup, so that it is compared on the same footing as the other methods.
GMM_N_INIT = 4  # EM runs: the shared centres, then new background seeds; the best likelihood wins
# Added to every covariance's diagonal [level²]: the variance of integer quantisation, the
# clusterers' own floor (clustering.py's ridge). Without it a component collapses onto one
# flat colour (a rendered background of identical pixels), whose likelihood is unbounded.
GMM_REG_COVAR = 1.0 / 12.0
GMM_MAX_ITER = 200  # EM iterations per run (sklearn's tolerance 1e-3 on the mean log-likelihood)


class _GaussianMixtureClusterer:
    """scikit-learn's GaussianMixture behind the clusterer interface, set up like the other
    methods (see the module docstring).

    Attributes (after ``fit``):
        gmm: The fitted GaussianMixture of the best run.
        best_run_: Index of that run (0: from the shared centres).
        component_class_: (c,) class (shared centre) of each component.
        centers_: (c, 3) each class's centre in [RGB levels]: its components' means weighted
            by their weights, or its seed when it has none.
    """

    def __init__(self, n_clusters: int, seed: int = 0, n_init: int = GMM_N_INIT, n_markers: int = 0, **_):
        self.n_clusters, self.seed, self.n_init, self.n_markers = n_clusters, seed, n_init, n_markers

    def fit(self, X, init_centers=None):
        from sklearn.mixture import GaussianMixture

        X = np.asarray(X, dtype=float)
        runs = []
        for run in range(self.n_init):
            kw = dict(covariance_type="full", reg_covar=GMM_REG_COVAR, max_iter=GMM_MAX_ITER,
                      random_state=self.seed + run, n_init=1)
            if init_centers is not None:
                centres = np.asarray(init_centers, dtype=float)
                if run > 0:
                    centres = _reseeded_background(X, centres, self.n_markers, self.seed + run)
                kw.update(_shared_start(X, centres),
                          init_params="random_from_data")  # unused: every parameter is given
            else:
                kw.update(init_params="k-means++")
            gmm = GaussianMixture(self.n_clusters, **kw).fit(X)
            runs.append((gmm.lower_bound_, -run, gmm))
        best = max(runs, key=lambda r: r[:2])
        self.best_run_, self.gmm = -best[1], best[2]
        means = self.gmm.means_
        if init_centers is None:
            self.component_class_ = np.arange(self.n_clusters)
            self.centers_ = means
            return self
        init_centers = np.asarray(init_centers, dtype=float)
        self.component_class_ = np.argmin(
            np.linalg.norm(means[:, None] - init_centers[None], axis=2), axis=1)
        # A class's centre: its components' means, weighted; an empty class keeps its seed.
        self.centers_ = init_centers.copy()
        for k in range(self.n_clusters):
            mine = self.component_class_ == k
            if mine.any():
                w = self.gmm.weights_[mine]
                self.centers_[k] = w @ means[mine] / w.sum()
        return self

    def predict(self, X):
        """(N,) class of each colour of X (N, 3); each distinct 8-bit colour is evaluated once,
        as the project's clusterers do."""
        X = np.asarray(X, dtype=float)
        colours, inverse = X, None
        if len(X) and X.min() >= 0 and X.max() <= 255 and np.array_equal(X, np.floor(X)):
            q = X.astype(np.int64)
            codes, inverse = np.unique((q[:, 0] << 16) | (q[:, 1] << 8) | q[:, 2], return_inverse=True)
            colours = np.stack([codes >> 16, (codes >> 8) & 255, codes & 255], axis=1).astype(float)
        posterior = self.gmm.predict_proba(colours)
        by_class = np.zeros((posterior.shape[0], self.n_clusters))
        np.add.at(by_class.T, self.component_class_, posterior.T)
        labels = np.argmax(by_class, axis=1)
        return labels if inverse is None else labels[inverse.ravel()]


def _reseeded_background(X: np.ndarray, centres: np.ndarray, n_markers: int, seed: int) -> np.ndarray:
    """The shared centres with the background ones (after the first ``n_markers``) replaced
    by a k-means++ seeding of the samples nearest them."""
    from sklearn.cluster import kmeans_plusplus

    d = ((X[:, None, :] - centres[None]) ** 2).sum(axis=2)
    background = X[np.argmin(d, axis=1) >= n_markers]
    seeds, _ = kmeans_plusplus(background, len(centres) - n_markers, random_state=seed)
    return np.concatenate([centres[:n_markers], seeds])


def _shared_start(X: np.ndarray, centres: np.ndarray) -> dict:
    """Weights, means and precisions of the partition of ``X`` by nearest centre (Step I).

    An empty cell keeps its centre with the pooled covariance and a one-sample weight.
    """
    d = ((X[:, None, :] - centres[None]) ** 2).sum(axis=2)
    labels = np.argmin(d, axis=1)
    counts = np.bincount(labels, minlength=len(centres)).astype(float)
    pooled = np.cov((X - centres[labels]).T, bias=True) + GMM_REG_COVAR * np.eye(3)
    covs = np.empty((len(centres), 3, 3))
    for k in range(len(centres)):
        diff = X[labels == k] - centres[k]
        covs[k] = diff.T @ diff / counts[k] + GMM_REG_COVAR * np.eye(3) if counts[k] >= 4 else pooled
    weights = np.maximum(counts, 1.0)
    return {"weights_init": weights / weights.sum(), "means_init": centres,
            "precisions_init": np.linalg.inv(covs)}


def _clusterer_factory(method: str, n_markers: int):
    if method == BASELINE:
        return lambda n_clusters, seed=0, **_: _GaussianMixtureClusterer(n_clusters, seed,
                                                                          n_markers=n_markers)
    return lambda n_clusters, seed=0, **kw: make_clusterer(method, n_clusters=n_clusters, seed=seed, **kw)


@dataclass(frozen=True)
class MethodScore:
    """Scores of one method on one marker (pooled over the compared frames and views)."""

    method: str
    marker: str
    precision: float
    recall: float
    f1: float
    iou: float
    centroid_error_px: float
    ms_per_frame: float


def compare_clustering(
    demo_dirs: Sequence[str | Path],
    methods: Sequence[str] = (*CLUSTERING_METHODS, BASELINE),
    frames_per_demo: int = 6,
    seed: int = 0,
    on_demo: Callable[[], None] | None = None,
) -> tuple[list[MethodScore], dict]:
    """Scores each clustering method on synthetic demos.

    Args:
        demo_dirs: Demo dirs with truth masks.
        methods: Methods to compare.
        frames_per_demo: Frames per demo, spread evenly over it, both views each.
        seed: Seed of the pixel sample and of the clusterers.
        on_demo: Called after each demo.

    Returns:
        The scores, and the material of a Fig. 4-like figure (first frame and each
        method's label image).

    Raises:
        PrvdError: ``frames_per_demo`` is not an integer >= 1, or no demo dirs are given.
        DatasetError: A demo's views are empty, or hold fewer frames than its meta.json says.
    """
    if isinstance(frames_per_demo, bool) or not isinstance(frames_per_demo, (int, np.integer)) \
            or frames_per_demo < 1:
        raise PrvdError(f"frames_per_demo must be an integer >= 1 (frames scored per demo), "
                        f"got {frames_per_demo!r}")
    if not demo_dirs:
        raise PrvdError("compare_clustering needs at least one demo dir")
    from threadpoolctl import threadpool_limits  # comes with scikit-learn

    # Every method on one core, so that the times compare (and two BLAS threads per process
    # do not fight over a shared machine's cores).
    with threadpool_limits(limits=1):
        return _compare_clustering(demo_dirs, methods, frames_per_demo, seed, on_demo)


def _compare_clustering(demo_dirs, methods, frames_per_demo, seed, on_demo) -> tuple[list[MethodScore], dict]:
    counts: dict[str, dict] = {}
    times: dict[str, list[float]] = {m: [] for m in methods}
    figure: dict = {}
    for d in demo_dirs:
        demo = DemoReader(d)
        cams = demo.cameras[:2]
        n = demo.n_frames
        wanted = set(np.linspace(0, n - 1, frames_per_demo).round().astype(int).tolist())
        frames_by_k = _read_frames(demo, cams, wanted | {0})
        M = len(demo.markers)
        models = {}
        for method in methods:
            models[method] = MarkerColourModel.fit(frames_by_k[0], demo.markers, method=method, seed=seed,
                                                   clusterer_factory=_clusterer_factory(method, M))
        for method, model in models.items():
            c = counts.setdefault(method, {"tp": np.zeros(M), "fp": np.zeros(M), "fn": np.zeros(M),
                                           "cerr": [[] for _ in range(M)]})
            lut = np.zeros(model.clusterer.n_clusters, dtype=np.uint8)
            for i, cl in enumerate(model.marker_clusters, start=1):
                lut[cl] = i
            for k in sorted(wanted):
                for cam, image in zip(cams, frames_by_k[k]):
                    start = time.perf_counter()
                    labels = np.asarray(model.clusterer.predict(image.reshape(-1, 3).astype(float)))
                    times[method].append(time.perf_counter() - start)
                    predicted = lut[labels.reshape(image.shape[:2])]
                    truth = demo.mask(cam, k)
                    if k == min(wanted) and cam == cams[0] and d == demo_dirs[0]:
                        figure.setdefault("image", image)
                        figure.setdefault("truth", truth)
                        figure.setdefault("colours", np.array([m.rgb for m in demo.markers]))
                        figure[method] = predicted
                    for i in range(M):
                        p, t = predicted == i + 1, truth == i + 1
                        c["tp"][i] += np.sum(p & t)
                        c["fp"][i] += np.sum(p & ~t)
                        c["fn"][i] += np.sum(~p & t)
                        if t.any():
                            blobs = find_blobs(p, min_area=1)
                            ys, xs = np.nonzero(t)
                            c["cerr"][i].append(np.linalg.norm(blobs[0].centroid - [xs.mean(), ys.mean()])
                                                if blobs else np.nan)
        if on_demo:
            on_demo()
    names = DemoReader(demo_dirs[0]).markers.names
    scores = []
    for method in methods:
        c = counts[method]
        for i, name in enumerate(names):
            tp, fp, fn = c["tp"][i], c["fp"][i], c["fn"][i]
            precision = tp / (tp + fp) if tp + fp else 0.0
            recall = tp / (tp + fn) if tp + fn else 0.0
            f1 = 2 * precision * recall / (precision + recall) if precision + recall else 0.0
            iou = tp / (tp + fp + fn) if tp + fp + fn else 0.0
            cerr = np.array(c["cerr"][i], dtype=float)
            cerr_value = float(np.nanmean(cerr)) if np.isfinite(cerr).any() else float("nan")
            scores.append(MethodScore(method, name, float(precision), float(recall), float(f1),
                                      float(iou), cerr_value, 1e3 * float(np.mean(times[method]))))
    return scores, figure


def _read_frames(demo: DemoReader, cams: Sequence[str], wanted: set[int]) -> dict[int, list[np.ndarray]]:
    """Frames ``wanted`` of each view, after checking that every view holds the demo's frames.

    Raises:
        DatasetError: A view is empty or ends before the frames that meta.json counts.
    """
    if demo.n_frames < 1:
        raise DatasetError(f"{demo.path / 'meta.json'}: frames: {demo.n_frames}; a demo to score has "
                           "at least one frame")
    frames: dict[int, list[np.ndarray]] = {k: [] for k in wanted}
    for cam in cams:
        count = 0
        for k, image in enumerate(demo.frames(cam)):
            if k in frames:
                frames[k].append(image)
            count = k + 1
        if count < demo.n_frames:
            source = demo.view_source(cam)
            what = "holds no frames" if count == 0 else f"holds {count} frames"
            raise DatasetError(f"{source}: {what}, but {demo.path / 'meta.json'} counts {demo.n_frames}; "
                               "each view needs every frame of the demo (regenerate or re-record it)")
    return frames


def demo_condition(demo_dir: str | Path) -> str:
    """The imaging conditions a demo was made under, from its ``meta.json``.

    ``conditions.name`` (or ``conditions.preset``; or ``conditions`` itself when it is a
    string): a preset name, or a conditions file, named by its stem. ``clean`` when the demo
    records none.

    Raises:
        DatasetError: ``demo_dir`` is not a readable demo dir.
    """
    conditions = DemoReader(demo_dir).meta.get("conditions")
    name = conditions
    if isinstance(conditions, dict):
        name = next((conditions[k] for k in ("name", "preset") if isinstance(conditions.get(k), str)), None)
    if not isinstance(name, str) or not name.strip():
        return DEFAULT_CONDITION
    name = name.strip()
    return Path(name).stem if name.lower().endswith(".json") else name


def group_by_condition(demo_dirs: Sequence[str | Path]) -> dict[str, list[Path]]:
    """Demo dirs by condition (:func:`demo_condition`), conditions in order of first appearance."""
    groups: dict[str, list[Path]] = {}
    for d in demo_dirs:
        groups.setdefault(demo_condition(d), []).append(Path(d))
    return groups


def condition_files(condition: str) -> tuple[str, str]:
    """The table and figure file names of a condition: ``clustering_<condition>.csv`` and
    ``.png``, with characters other than letters, digits, ``-`` and ``_`` as ``_``."""
    safe = "".join(ch if ch.isalnum() or ch in "-_" else "_" for ch in condition)
    return f"clustering_{safe}.csv", f"clustering_{safe}.png"


def compare_by_condition(
    demo_dirs: Sequence[str | Path],
    methods: Sequence[str] = (*CLUSTERING_METHODS, BASELINE),
    frames_per_demo: int = 6,
    seed: int = 0,
    on_demo: Callable[[], None] | None = None,
) -> dict[str, tuple[list[MethodScore], dict]]:
    """:func:`compare_clustering` on each condition's demos (:func:`group_by_condition`).

    Returns:
        Per condition, its scores and figure material.
    """
    return {condition: compare_clustering(dirs, methods, frames_per_demo, seed, on_demo)
            for condition, dirs in group_by_condition(demo_dirs).items()}


def write_scores_csv(scores: Sequence[MethodScore], path: str | Path) -> None:
    with open(path, "w", newline="") as f:
        w = csv.writer(f)
        w.writerow(["method", "marker", "precision", "recall", "f1", "iou", "centroid_error_px",
                    "ms_per_frame"])
        for s in scores:
            w.writerow([s.method, s.marker, f"{s.precision:.4f}", f"{s.recall:.4f}", f"{s.f1:.4f}",
                        f"{s.iou:.4f}", f"{s.centroid_error_px:.3f}", f"{s.ms_per_frame:.2f}"])


def format_table(scores: Sequence[MethodScore]) -> str:
    lines = [f"{'method':12s} {'marker':8s} {'prec':>6s} {'recall':>6s} {'F1':>6s} {'IoU':>6s} "
             f"{'centroid px':>11s} {'ms/frame':>8s}"]
    for s in scores:
        lines.append(f"{s.method:12s} {s.marker:8s} {s.precision:6.3f} {s.recall:6.3f} {s.f1:6.3f} "
                     f"{s.iou:6.3f} {s.centroid_error_px:11.2f} {s.ms_per_frame:8.1f}")
    return "\n".join(lines)


def save_figure(figure: dict, methods: Sequence[str], path: str | Path, margin: int = 40) -> None:
    """A frame beside each method's segmentation, like the paper's Fig. 4.

    The panels are cropped to the hand (the truth markers' extent plus ``margin`` px) and
    show each marker's pixels in its nominal colour on black.
    """
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    truth = figure["truth"]
    ys, xs = np.nonzero(truth)
    h, w = truth.shape
    if len(xs):
        x0, x1 = max(0, xs.min() - margin), min(w, xs.max() + margin + 1)
        y0, y1 = max(0, ys.min() - margin), min(h, ys.max() + margin + 1)
    else:
        x0, y0, x1, y1 = 0, 0, w, h
    palette = np.vstack([[0, 0, 0], figure["colours"]]).astype(np.uint8)
    panels = [("frame", figure["image"]), ("truth masks", palette[truth])]
    panels += [(m, palette[figure[m]]) for m in methods if m in figure]
    fig, axes = plt.subplots(1, len(panels), figsize=(2.6 * len(panels), 2.9))
    for ax, (title, img) in zip(np.atleast_1d(axes), panels):
        ax.imshow(img[y0:y1, x0:x1], interpolation="nearest")
        ax.set_title(title)
        ax.axis("off")
    fig.tight_layout()
    fig.savefig(path, dpi=120)
    plt.close(fig)
