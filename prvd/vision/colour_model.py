"""Which pixels belong to which marker: a colour clustering fitted once, applied anywhere.

The clustering (Euclidean, Mahalanobis or HOS) is fitted on a pixel sample of the first
stereo pair with one cluster per marker, seeded at the marker's nominal colour, and a few
background clusters, seeded by Euclidean k-means. Marker pixels are rare in a frame, so the
sample takes every pixel near a nominal marker colour (up to a cap) and a random draw of the
rest. The fitted classifier is then tabulated on a 64³ grid of RGB bins (4 levels a bin), so
classifying a window or a whole frame is one table lookup a pixel, at the same cost for
every method. At the fit the table is filled for the fitted images' bins and those within
``NEIGHBOUR_BINS`` of them, at once; any other bin is classified the first time a pixel falls
in it.

A marker's colour may be absent from the images the model is fitted on (the marker is out
of view, or markers.json gives a colour that no marker on the glove has). Its cluster then
settles on whatever colour lies nearest, a block or the shade of another marker. So each
cluster seeded at a marker colour belongs to the marker whose nominal colour is nearest its
fitted centre, if within ``NEAR_NOMINAL`` (a marker may own several: its own, and the seed
of an absent marker that settled on its brighter side), or to the marker whose candidate
pixels (within ``NEAR_NOMINAL`` of its colour) it holds for the most part (a marker shaded
deep on one side pulls its cluster's centre towards dark; under the lab lights the white
index marker's cluster settles on the grey table beside it); a background cluster belongs to
no marker. A pixel of a marker's cluster is the marker's within ``PIXEL_GATE`` of the
cluster's centre, or, for a cluster owned by its share of the candidates, of the median of
the marker's candidate pixels. Whatever the clusters, a pixel within ``CORE_RADIUS`` of a
marker's nominal colour (and nearer it than any other marker's) is that marker's. A marker
is *present* if it owns a cluster or its colour core holds pixels, and at least
``MIN_PRESENT_PIXELS`` pixels are taken as it; an absent marker gets no pixels at all.
:meth:`MarkerColourModel.candidates` counts the pixels of a later frame near an absent
marker's colour, so that a tracker can fit again once the marker shows up.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np

from ..errors import PrvdError
from ..markers import MarkerSet
from .clustering import EuclideanKMeans, make_clusterer

BIN = 4  # RGB levels per table bin
NEAR_NOMINAL = 90.0  # [RGB units] a pixel this close to a nominal colour is a candidate
MAX_CANDIDATES = 12000
MAX_BACKGROUND = 12000
# A pixel of a marker's cluster farther than this [RGB units] from the cluster centre is not
# taken as that marker: it keeps a broad cluster (shaded sides of a marker pull its covariance
# towards dark) from claiming dark, dull surfaces.
PIXEL_GATE = 100.0
# A pixel this close [RGB units] to a marker's nominal colour (and nearer it than to any other
# marker's) is that marker's whatever cluster it falls in: a background cluster can straddle a
# marker and an object of a near colour (the lit wrist marker and the tan block under the lab
# lights). Lit markers render within ~25 of their nominal colour (medians measured on the
# clean and lab presets); the objects of the scenes keep 90 and more away.
CORE_RADIUS = 45.0
# Fewest pixels (both fitted views together) that make a marker's cluster a marker: the image
# of a 10 mm marker 2 m from a 640x480 camera with a 48 deg field of view is ~16 px.
MIN_PRESENT_PIXELS = 12


UNKNOWN = -1  # a table bin not classified yet
# At a fit the bins within this many bins (per channel, 4 RGB levels each) of the fitted images'
# are classified at once (~65k bins on the lab pick_place demo): later frames then find two
# thirds fewer unseen bins, and the classification of a demo costs 0.11 s instead of 0.19 s
# (CPU; 0.16 s with 5 bins, 0.28 s filling the whole table; on clean 0.01 s either way).
NEIGHBOUR_BINS = 3


@dataclass
class MarkerColourModel:
    """A fitted colour classifier and the cluster of each marker.

    Attributes:
        method: Clustering method name.
        clusterer: The fitted clusterer.
        marker_clusters: Cluster index of each marker, in markers.json order.
        table: (64³,) cluster label of every RGB bin (index r·4096 + g·64 + b of the bin),
            ``UNKNOWN`` until a pixel falls in it.
        marker_table: (64³,) uint8 marker label (1-based, 0 for none) of every bin: the
            bin's cluster is the marker's and the bin lies within ``PIXEL_GATE`` of its
            centre.
        present: (M,) bool: whether each marker's colour was found (module docstring); an
            absent marker has no bins.
        nominal: (M, 3) nominal colours of the markers in [RGB units].
        cluster_owner: (c,) the marker (0-based) owning each cluster, -1 for none.
        gate_centre: (c, 3) the colour [RGB units] a pixel of each cluster must lie within
            ``PIXEL_GATE`` of to be its owner's: the cluster's centre, or, for a cluster
            owned by its share of a marker's candidate pixels but centred far from the
            marker's colour, the median of those pixels.
    """

    method: str
    clusterer: object
    marker_clusters: list[int]
    table: np.ndarray
    marker_table: np.ndarray
    present: np.ndarray
    nominal: np.ndarray
    cluster_owner: np.ndarray
    gate_centre: np.ndarray

    @classmethod
    def fit(
        cls,
        images: Sequence[np.ndarray],
        markers: MarkerSet,
        method: str = "hos",
        n_background: int = 6,
        seed: int = 0,
        clusterer_factory=None,
        **kwargs,
    ) -> MarkerColourModel:
        """Fits the model on RGB images (H, W, 3) uint8, e.g. the first stereo pair.

        Args:
            images: RGB images to sample pixels from.
            markers: The marker set (nominal colours seed the marker clusters).
            method: "hos", "mahalanobis" or "euclidean".
            n_background: Clusters for everything that is not a marker.
            seed: Seed of the pixel sample and of the clustering.
            clusterer_factory: ``factory(n_clusters, seed=...)`` making the clusterer instead
                of ``method`` (for outside baselines).
            **kwargs: Passed to the clusterer (e.g. ``order`` for HOS).
        """
        rng = np.random.default_rng(seed)
        pixels = np.concatenate([np.asarray(im).reshape(-1, 3) for im in images]).astype(np.float32)
        nominal = np.array([m.rgb for m in markers], dtype=np.float32)
        d2 = np.full(len(pixels), np.inf, dtype=np.float32)
        for rgb in nominal:
            d2 = np.minimum(d2, ((pixels - rgb) ** 2).sum(axis=1))
        near = np.flatnonzero(d2 < NEAR_NOMINAL**2)
        far = np.flatnonzero(d2 >= NEAR_NOMINAL**2)
        if len(near) > MAX_CANDIDATES:
            near = rng.choice(near, MAX_CANDIDATES, replace=False)
        if len(far) > MAX_BACKGROUND:
            far = rng.choice(far, MAX_BACKGROUND, replace=False)
        if len(far) < n_background:
            raise PrvdError("the images hold too few background pixels to fit a colour model")
        sample = pixels[np.concatenate([near, far])].astype(float)
        background = EuclideanKMeans(n_clusters=n_background, seed=seed).fit(sample[len(near):]).centers_
        c = len(markers) + n_background
        clusterer = (clusterer_factory(c, seed=seed, **kwargs) if clusterer_factory
                     else make_clusterer(method, n_clusters=c, seed=seed, **kwargs))
        clusterer.fit(sample, init_centers=np.concatenate([nominal, background]))
        centres = np.asarray(clusterer.centers_)
        M = len(nominal)
        # The owner of each marker-seeded cluster: the marker of the nominal colour nearest
        # its centre, within NEAR_NOMINAL (module docstring).
        owner = np.full(c, -1)
        for j in range(M):
            gaps = np.linalg.norm(nominal - centres[j], axis=1)
            if gaps.min() <= NEAR_NOMINAL:
                owner[j] = int(np.argmin(gaps))
        # ... or the marker whose candidate pixels (nearest its nominal colour, within
        # NEAR_NOMINAL) mostly fall in it: a marker shaded deep on one side pulls its cluster's
        # centre far towards dark while its lit pixels still sit in it.
        candidates = sample[: len(near)]
        gate_centre = centres.astype(float).copy()
        if len(candidates) and hasattr(clusterer, "predict"):
            nearest = np.argmin(((candidates[:, None, :] - nominal[None]) ** 2).sum(axis=2), axis=1)
            assigned = np.asarray(clusterer.predict(candidates))
            for k in range(M):
                mine = assigned[nearest == k]
                if len(mine) < MIN_PRESENT_PIXELS:
                    continue
                j = int(np.bincount(mine, minlength=c).argmax())
                if j < M and owner[j] < 0 and np.mean(mine == j) >= 0.5:
                    owner[j] = k
                    # Such a cluster's centre lies between the marker and the background it
                    # also holds (the lab's white index marker and the grey table share one);
                    # its pixels are the marker's only near the marker's own pixels.
                    gate_centre[j] = np.median(candidates[nearest == k], axis=0)
        # Each marker's main cluster: its own seed if it kept it, else its owned cluster
        # nearest its colour, else (absent) the free cluster nearest its colour.
        marker_clusters: list[int] = []
        for k, rgb in enumerate(nominal):
            order = [int(j) for j in np.argsort(np.linalg.norm(centres - rgb, axis=1))]
            owned = [j for j in order if owner[j] == k]
            if owner[k] == k:
                marker_clusters.append(k)
            elif owned:
                marker_clusters.append(owned[0])
            else:
                marker_clusters.append(next(j for j in order if j not in marker_clusters))
        table = np.full(64**3, UNKNOWN, dtype=np.int16)
        marker_table = np.zeros(64**3, dtype=np.uint8)
        core = np.zeros(M, int)  # candidate pixels in each marker's colour core
        if len(candidates):
            d2 = ((candidates[:, None, :] - nominal[None]) ** 2).sum(axis=2)
            core = np.bincount(np.argmin(d2, axis=1)[d2.min(axis=1) <= CORE_RADIUS**2], minlength=M)
        model = cls(method, clusterer, marker_clusters, table, marker_table,
                    np.array([(owner == k).any() or core[k] >= MIN_PRESENT_PIXELS for k in range(M)]),
                    nominal.astype(float), owner, gate_centre)
        counts = np.bincount(np.concatenate([model.marker_labels(np.asarray(im)).ravel() for im in images]),
                             minlength=M + 1)
        model.present &= counts[1:] >= MIN_PRESENT_PIXELS
        model.marker_table[np.isin(model.marker_table, np.flatnonzero(~model.present) + 1)] = 0
        model._fill_around_seen()
        return model

    def candidates(self, image: np.ndarray, step: int = 4) -> np.ndarray:
        """(M,) pixels of ``image``, every ``step``-th row and column, within ``NEAR_NOMINAL``
        of each marker's nominal colour and nearer it than any other marker's: a cheap look
        for an absent marker's colour. Cost: ~2 ms for a 640x480 frame at step 4."""
        pixels = np.asarray(image)[::step, ::step].reshape(-1, 3).astype(np.float32)
        nominal = self.nominal.astype(np.float32)
        d2 = np.stack([((pixels - rgb) ** 2).sum(axis=1) for rgb in nominal])  # (M, n)
        nearest = np.argmin(d2, axis=0)
        near = d2[nearest, np.arange(len(pixels))] < NEAR_NOMINAL**2
        return np.bincount(nearest[near], minlength=len(nominal))

    def _bins(self, image: np.ndarray) -> np.ndarray:
        """Flat table index of every pixel, classifying the bins not seen before."""
        q = np.asarray(image, dtype=np.uint8) >> 2
        idx = q[..., 0].astype(np.intp) << 12
        idx |= q[..., 1].astype(np.intp) << 6
        idx |= q[..., 2]
        fresh = self.table[idx] == UNKNOWN
        if fresh.any():  # most windows fall in bins seen before: no sort of their indices
            self._classify(np.unique(idx[fresh]))
        return idx

    def _classify(self, unknown: np.ndarray) -> None:
        """Fills the table's bins ``unknown`` (flat indices, distinct)."""
        rgb = np.stack([unknown >> 12, (unknown >> 6) & 63, unknown & 63], axis=1) * BIN + (BIN - 1) / 2.0
        labels = np.asarray(self.clusterer.predict(rgb), dtype=np.int16)
        self.table[unknown] = labels
        owner = self.cluster_owner[labels]
        near = np.linalg.norm(rgb - self.gate_centre[labels], axis=1) <= PIXEL_GATE
        # The core of each marker's colour is the marker's whatever the cluster.
        gaps = np.linalg.norm(rgb[:, None, :] - self.nominal[None], axis=2)
        nearest = np.argmin(gaps, axis=1)
        core = gaps[np.arange(len(rgb)), nearest] <= CORE_RADIUS
        owner = np.where(core, nearest, np.where(near, owner, -1))
        mine = owner >= 0
        mine[mine] = self.present[owner[mine]]
        self.marker_table[unknown[mine]] = owner[mine] + 1

    def _fill_around_seen(self, reach: int = NEIGHBOUR_BINS) -> None:
        """Classifies, in one pass, every bin within ``reach`` bins (per channel) of a bin
        already seen: later frames' colours scatter about the fitted ones (noise, shading), and
        classifying them window by window costs a clusterer call each."""
        seen = (self.table != UNKNOWN).reshape(64, 64, 64)
        grown = seen.copy()
        for axis in range(3):  # a box dilation is separable: one axis at a time
            base = grown.copy()
            for d in range(1, reach + 1):
                lo = [slice(None)] * 3
                hi = [slice(None)] * 3
                lo[axis], hi[axis] = slice(d, None), slice(None, -d)
                grown[tuple(lo)] |= base[tuple(hi)]
                grown[tuple(hi)] |= base[tuple(lo)]
        fresh = np.flatnonzero(grown.ravel() & ~seen.ravel())
        if fresh.size:
            self._classify(fresh)

    def labels(self, image: np.ndarray) -> np.ndarray:
        """Cluster label (h, w) of every pixel of an RGB image or crop (h, w, 3) uint8."""
        return self.table[self._bins(image)]

    def marker_centre(self, marker: int) -> np.ndarray:
        """(3,) RGB centre of the cluster of marker ``marker`` (0-based)."""
        return np.asarray(self.clusterer.centers_[self.marker_clusters[marker]], dtype=float)

    def marker_mask(self, image: np.ndarray, marker: int) -> np.ndarray:
        """Boolean mask (h, w) of the pixels taken as marker ``marker`` (0-based)."""
        return self.marker_labels(image) == marker + 1

    def marker_labels(self, image: np.ndarray) -> np.ndarray:
        """(h, w) uint8: 0 background, i for the i-th marker (1-based), like the truth masks."""
        return self.marker_table[self._bins(image)]
