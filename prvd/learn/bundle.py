"""The trajectory bundle: the 3-D envelope of all demonstrations of one feature.

Section II of the paper: "the trajectory bundle can be defined to be the 3-D envelope
(given by the convex hull) of all trajectories for a particular end-effector during the
multiple demonstrations of the task execution". :class:`TrajectoryBundle` holds

- ``hull``: exactly that, the convex hull (``scipy.spatial.ConvexHull``) of every point of
  every demonstration of the feature (the TCP, the thumb, ...);
- ``sections``: a finer, time-resolved envelope, the *tube*. Section k is the convex hull
  of the J demonstrations' points at aligned moment k (``Alignment.points[k]``, see
  :mod:`prvd.learn.align`), so it says where the feature may be at that moment of the task
  rather than anywhere during it.

With J <= 3 demonstrations, or aligned points that happen to be coplanar, the hull of a
moment's points is flat and has no interior. Every section is therefore made 3-D as the
Minkowski sum with a small ball of radius ``min_radius``, implemented as the convex hull of
the aligned points each offset by the 14 vertices of a tetrakis hexahedron inscribed in that
ball (the 8 cube corners (±1, ±1, ±1)/√3 and the 6 axis points ±eᵢ, times ``min_radius``).
The polyhedron is inscribed, so a section never leaves the exact Minkowski sum (and hence
the hull inflated by ``min_radius``); its inradius is 1/√(5 − 2√3) ≈ 0.807 of the circumradius,
so every aligned point lies at least 0.807 ``min_radius`` inside its section. The offset is
applied to every section, whatever J, so sections do not change character with the number
of demonstrations; ``min_radius = 0`` gives the bare hulls and fails on flat ones. The
overall hull is the bare hull of the points; only if those span no volume at all (every
demonstration in one plane) is it inflated the same way (``hull_inflated``).

The union of the sections is not their sum of volumes (consecutive sections overlap
heavily), and the hull of consecutive section pairs overlaps its neighbours just as much, so
no tube volume is offered; ``section_volumes`` gives the volume of each section.

Signed distances (``distance_to_boundary``, ``tube_distance``) are exact. The hull is
{x : nᵢ·x + bᵢ <= 0} with unit outward normals nᵢ (Qhull's ``equations``). For a point inside,
the largest ball around it that fits in the hull touches the nearest facet plane, so the
distance is −maxᵢ(nᵢ·p + bᵢ). For a point outside, the maximum plane offset only bounds the
distance from below; the exact distance is the distance to the nearest point of the
boundary, found as the minimum over the hull's triangles of the point–triangle distance
(projection onto the plane when it falls inside the triangle, else the nearest point of its
three edges, which covers the vertices).

:meth:`TrajectoryBundle.nearest_inside` projects points onto the hull (or a section) eroded by
``margin``: the polytope {x : nᵢ·x + bᵢ <= −margin}, built with Qhull's halfspace intersection
around the hull's Chebyshev centre; the nearest point of a convex polytope to an outside
point lies on its boundary, found as above.
"""

from __future__ import annotations

import itertools
import os
from collections.abc import Sequence
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np
from scipy.optimize import linprog
from scipy.spatial import ConvexHull, HalfspaceIntersection, QhullError
from scipy.spatial.distance import cdist

from .align import Alignment, LearnError, align_demonstrations

BUNDLE_FORMAT = "prvd-bundle/1"

# The 14 vertices of a tetrakis hexahedron inscribed in the unit sphere: cube corners and
# octahedron vertices (module doc). Its inradius 1/sqrt(5 - 2 sqrt 3) is the minimum depth,
# in units of min_radius, of an aligned point inside its tube section.
_BALL_VERTICES = np.vstack([
    np.array(list(itertools.product((-1.0, 1.0), repeat=3))) / np.sqrt(3.0),
    np.eye(3),
    -np.eye(3),
])
BALL_INRADIUS = 1.0 / np.sqrt(5.0 - 2.0 * np.sqrt(3.0))

# Points within this distance of a facet plane, relative to the hull's extent, count as on
# it: Qhull's equations carry rounding errors of a few ulp of the coordinates.
_ON_BOUNDARY_RELATIVE = 1e-10

# Query points are processed in blocks of about this many (point, triangle) pairs, so the
# (block, F, 3) temporaries stay small.
_PAIRS_PER_BLOCK = 1 << 16

_KEYS = ("format", "points", "demo_index", "min_radius", "hull_inflated", "hull_vertices",
         "hull_simplices", "hull_equations", "tube_vertices", "tube_vertex_offsets",
         "tube_equations", "tube_equation_offsets", "reference", "s_ref", "s_demo",
         "aligned_points", "alignment_cost")


def _inflate(points: np.ndarray, radius: float) -> np.ndarray:
    """Every point offset by the 14 ball vertices of the given radius: (14 N, 3)."""
    return (points[:, None, :] + radius * _BALL_VERTICES[None]).reshape(-1, 3)


def _convex_hull(points: np.ndarray, what: str) -> ConvexHull:
    try:
        return ConvexHull(points)
    except QhullError as e:
        first = str(e).strip().splitlines()[0] if str(e).strip() else "Qhull failed"
        raise LearnError(f"{what}: the points span no volume ({len(points)} points; {first}); "
                         "use min_radius > 0 to give it thickness") from None


def _tolerance(hull: ConvexHull) -> float:
    extent = float(np.ptp(hull.points[hull.vertices], axis=0).max())
    return _ON_BOUNDARY_RELATIVE * max(extent, 1.0)


def _query_points(p: np.ndarray) -> tuple[np.ndarray, tuple[int, ...]]:
    p = np.asarray(p, dtype=float)
    if p.ndim == 0 or p.shape[-1] != 3:
        raise LearnError(f"query points must have shape (..., 3), got {p.shape}")
    if not np.all(np.isfinite(p)):
        raise LearnError("query points must be finite")
    return p.reshape(-1, 3), p.shape[:-1]


def _offsets(hull: ConvexHull, p: np.ndarray) -> np.ndarray:
    """(Q, F) signed distances nᵢ·p + bᵢ of points from the facet planes, > 0 outside."""
    return p @ hull.equations[:, :3].T + hull.equations[:, 3]


def _closest_on_boundary(hull: ConvexHull, p: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """The nearest boundary point of the hull to each of the (Q, 3) points outside it, and its distance.

    Only two kinds of triangle can hold the nearest point x*, and only those that are both
    are tried: (1) those whose plane has p on its outer side (p − x* is a non-negative
    combination of the normals nᵢ of the facets through x*, and (p − x*)·(p − x*) > 0, so
    nᵢ·(p − x*) > 0 for one of them); (2) those whose bounding sphere (centre c, radius R)
    comes within the distance U of the nearest hull vertex, since the distance to a triangle
    is at least ‖p − c‖ − R and ‖p − x*‖ <= U.
    """
    tri = hull.points[hull.simplices]  # (F, 3, 3)
    A, B, C = tri[:, 0], tri[:, 1], tri[:, 2]
    normal, b = hull.equations[:, :3], hull.equations[:, 3]
    e0, e1 = B - A, C - A
    d00 = np.einsum("fi,fi->f", e0, e0)
    d01 = np.einsum("fi,fi->f", e0, e1)
    d11 = np.einsum("fi,fi->f", e1, e1)
    denom = d00 * d11 - d01 * d01
    edges = [(A, B - A), (B, C - B), (C, A - C)]
    edge_len2 = [np.maximum(np.einsum("fi,fi->f", d, d), np.finfo(float).tiny) for _, d in edges]
    centre = tri.mean(axis=1)
    radius = np.linalg.norm(tri - centre[:, None], axis=-1).max(axis=1)
    corners = hull.points[hull.vertices]

    block = max(1, _PAIRS_PER_BLOCK // len(tri))
    closest = np.empty_like(p)
    dist = np.empty(len(p))
    for start in range(0, len(p), block):
        pb = p[start:start + block]
        off = pb @ normal.T + b  # (q, F)
        # Candidates (doc string); each point's most offending facet too, against rounding.
        bound = cdist(pb, corners).min(axis=1, keepdims=True)
        near = cdist(pb, centre) - radius <= bound * (1.0 + 1e-9)
        seen = ((off > 0.0) & near) | (off >= off.max(axis=1, keepdims=True))
        qi, fi = np.nonzero(seen)
        x, o = pb[qi], off[qi, fi]
        foot = x - o[:, None] * normal[fi]  # projection onto the facet plane
        r = foot - A[fi]
        d20 = np.einsum("pi,pi->p", r, e0[fi])
        d21 = np.einsum("pi,pi->p", r, e1[fi])
        with np.errstate(divide="ignore", invalid="ignore"):  # degenerate slivers: edges decide
            v = (d11[fi] * d20 - d01[fi] * d21) / denom[fi]
            w = (d00[fi] * d21 - d01[fi] * d20) / denom[fi]
            in_triangle = (v >= 0.0) & (w >= 0.0) & (v + w <= 1.0)
        best = foot
        best_d2 = np.where(in_triangle, o * o, np.inf)
        for (P0, d), l2 in zip(edges, edge_len2):
            P0, d = P0[fi], d[fi]
            t = np.clip(np.einsum("pi,pi->p", x - P0, d) / l2[fi], 0.0, 1.0)
            on_edge = P0 + t[:, None] * d
            d2 = np.sum((x - on_edge) ** 2, axis=-1)
            better = d2 < best_d2
            best = np.where(better[:, None], on_edge, best)
            best_d2 = np.where(better, d2, best_d2)
        table = np.full(off.shape, np.inf)
        table[qi, fi] = best_d2
        pair = np.full(off.shape, -1, dtype=np.intp)
        pair[qi, fi] = np.arange(len(qi))
        rows = np.arange(len(pb))
        f = np.argmin(table, axis=1)
        closest[start:start + block] = best[pair[rows, f]]
        dist[start:start + block] = np.sqrt(table[rows, f])
    return closest, dist


def _signed_distance(hull: ConvexHull, p: np.ndarray) -> np.ndarray:
    """Exact signed distance to the hull's boundary, > 0 inside (module doc)."""
    worst = _offsets(hull, p).max(axis=1)
    out = np.empty(len(p))
    inside = worst <= 0.0
    out[inside] = -worst[inside]
    if np.any(~inside):
        out[~inside] = -_closest_on_boundary(hull, p[~inside])[1]
    return out


def _chebyshev_centre(equations: np.ndarray) -> tuple[np.ndarray, float]:
    """Centre and radius of the largest ball in {x : n·x + b <= 0} (unit normals), by LP."""
    A = np.hstack([equations[:, :3], np.ones((len(equations), 1))])
    res = linprog(c=[0.0, 0.0, 0.0, -1.0], A_ub=A, b_ub=-equations[:, 3],
                  bounds=[(None, None)] * 3 + [(0.0, None)], method="highs")
    if res.status != 0:
        raise LearnError(f"no Chebyshev centre for the hull: linprog says {res.message!r}")
    return res.x[:3], float(res.x[3])


def _eroded(hull: ConvexHull, margin: float, what: str) -> ConvexHull:
    """The hull shrunk by ``margin`` [m]: {x : nᵢ·x + bᵢ <= −margin}."""
    # Coplanar triangles of one Qhull facet share its plane; keep each plane once.
    equations = np.unique(np.round(hull.equations, 12), axis=0)
    centre, inradius = _chebyshev_centre(equations)
    if margin >= inradius * (1.0 - 1e-9):
        raise LearnError(f"{what}: margin {margin:.6g} m leaves nothing inside; it must be below the "
                         f"inradius {inradius:.6g} m")
    halfspaces = equations.copy()
    halfspaces[:, 3] += margin
    try:
        vertices = HalfspaceIntersection(halfspaces, centre).intersections
        return ConvexHull(vertices)
    except QhullError:
        raise LearnError(f"{what}: the region at margin {margin:.6g} m is flat (inradius "
                         f"{inradius:.6g} m); use a smaller margin") from None


def _hull_arrays(hull: ConvexHull) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Vertices (V, 3), simplices (F, 3) indexing those vertices, equations (F, 4)."""
    local = np.full(len(hull.points), -1, dtype=np.intp)
    local[hull.vertices] = np.arange(len(hull.vertices))
    return hull.points[hull.vertices], local[hull.simplices], hull.equations


@dataclass(frozen=True, eq=False)
class TrajectoryBundle:
    """Hull and tube of the demonstrations of one feature (module doc).

    Build with :meth:`from_demos` or :meth:`load`. Positions are in world [m].

    Attributes:
        points: (P, 3) every point of every demonstration, demonstrations one after another.
        demo_index: (P,) int, the demonstration each point comes from.
        hull: The paper's trajectory bundle, ``scipy.spatial.ConvexHull`` of ``points``
            (``volume`` in [m³]; ``equations`` rows (n, b) with unit outward n, n·x + b <= 0
            inside).
        sections: K tube sections, ``ConvexHull`` of each aligned moment's points offset by the
            ``min_radius`` polyhedron.
        alignment: The alignment the sections follow.
        min_radius: Radius of the ball the sections are thickened by, in [m].
        hull_inflated: Whether ``hull`` had to be thickened too (all points in one plane).
    """

    points: np.ndarray
    demo_index: np.ndarray
    hull: ConvexHull
    sections: tuple[ConvexHull, ...]
    alignment: Alignment
    min_radius: float
    hull_inflated: bool = False
    _eroded_cache: dict = field(default_factory=dict, init=False, repr=False)

    @classmethod
    def from_demos(
        cls,
        paths: Sequence[np.ndarray],
        alignment: Alignment | None = None,
        min_radius: float = 0.002,
    ) -> TrajectoryBundle:
        """The bundle of one feature's demonstrations.

        Args:
            paths: J arrays (N_j, 3) of the feature's world positions in [m], N_j >= 2, finite.
            alignment: Their alignment (:func:`prvd.learn.align.align_demonstrations` of the
                same paths, in the same order); None: computed with its defaults.
            min_radius: Ball radius in [m] that every tube section is thickened by (module
                doc), >= 0; the default 2 mm is about the depth accuracy of the vision stage.

        Returns:
            The bundle.

        Raises:
            LearnError: On no demonstrations, malformed paths, an alignment of other
                demonstrations, a negative ``min_radius`` or, with ``min_radius = 0``, flat hulls.
        """
        if len(paths) == 0:
            raise LearnError("a trajectory bundle needs at least one demonstration, got none")
        arrays = []
        for j, p in enumerate(paths):
            p = np.asarray(p, dtype=float)
            if p.ndim != 2 or p.shape[1] != 3 or p.shape[0] < 2:
                raise LearnError(f"demonstration {j}: path must be (N, 3) with N >= 2, got shape {p.shape}")
            if not np.all(np.isfinite(p)):
                raise LearnError(f"demonstration {j}: path must be finite (fill lost samples first)")
            arrays.append(p)
        min_radius = float(min_radius)
        if not np.isfinite(min_radius) or min_radius < 0.0:
            raise LearnError(f"min_radius must be a finite length >= 0 in m, got {min_radius}")
        J = len(arrays)
        if alignment is None:
            alignment = align_demonstrations(arrays)
        elif alignment.points.ndim != 3 or alignment.points.shape[1:] != (J, 3):
            raise LearnError(f"alignment is of other demonstrations: its points are "
                             f"{alignment.points.shape}, expected (K, {J}, 3) for {J} paths")

        points = np.concatenate(arrays)
        demo_index = np.repeat(np.arange(J), [len(p) for p in arrays])
        try:
            hull, inflated = ConvexHull(points), False
        except QhullError:  # every point in one plane (or line): thicken like the sections
            if min_radius == 0.0:
                raise LearnError(f"bundle hull: the {len(points)} points of the demonstrations span no "
                                 "volume; use min_radius > 0 to give it thickness") from None
            hull, inflated = _convex_hull(_inflate(points, min_radius), "bundle hull"), True
        sections = tuple(
            _convex_hull(_inflate(pk, min_radius) if min_radius > 0.0 else pk, f"tube section {k}")
            for k, pk in enumerate(alignment.points)
        )
        return cls(points=points, demo_index=demo_index, hull=hull, sections=sections,
                   alignment=alignment, min_radius=min_radius, hull_inflated=inflated)

    # --- the hull ----------------------------------------------------------------------

    @property
    def volume(self) -> float:
        """Volume of the hull in [m³]."""
        return float(self.hull.volume)

    @property
    def n_demos(self) -> int:
        """Number of demonstrations J."""
        return self.alignment.n_demos

    def contains(self, p: np.ndarray) -> np.ndarray | bool:
        """Whether points lie in the hull (its boundary included, to rounding).

        Args:
            p: (..., 3) points in [m].

        Returns:
            (...) bool; a bool for a single point.
        """
        return self._contains(self.hull, p)

    def distance_to_boundary(self, p: np.ndarray) -> np.ndarray | float:
        """Exact signed distance to the hull's boundary: > 0 inside, < 0 outside (module doc).

        Args:
            p: (..., 3) points in [m].

        Returns:
            (...) distances in [m]; a float for a single point.
        """
        return self._distance(self.hull, p)

    # --- the tube ----------------------------------------------------------------------

    @property
    def n_sections(self) -> int:
        """Number of tube sections K (the alignment's reference samples)."""
        return len(self.sections)

    @property
    def section_volumes(self) -> np.ndarray:
        """(K,) volume of each tube section in [m³] (their sum is not a tube volume)."""
        return np.array([s.volume for s in self.sections])

    def tube_contains(self, k: int, p: np.ndarray) -> np.ndarray | bool:
        """Whether points lie in tube section ``k`` (see :meth:`contains`)."""
        return self._contains(self._section(k), p)

    def tube_distance(self, k: int, p: np.ndarray) -> np.ndarray | float:
        """Exact signed distance in [m] to the boundary of tube section ``k``, > 0 inside."""
        return self._distance(self._section(k), p)

    # --- projection --------------------------------------------------------------------

    def nearest_inside(self, p: np.ndarray, k: int | None = None, margin: float = 0.0) -> np.ndarray:
        """The nearest point at least ``margin`` inside the hull (or tube section ``k``).

        Points already that deep are returned unchanged; others go to the nearest point of
        the region eroded by ``margin`` (module doc), so the result's distance to the
        boundary is >= margin up to rounding.

        Args:
            p: (..., 3) points in [m].
            k: Tube section index; None: the hull.
            margin: Depth in [m], >= 0 and below the region's inradius.

        Returns:
            (..., 3) points in [m].

        Raises:
            LearnError: On a bad section index, a negative margin or one the region cannot hold.
        """
        hull = self.hull if k is None else self._section(k)
        what = "bundle hull" if k is None else f"tube section {k}"
        margin = float(margin)
        if not np.isfinite(margin) or margin < 0.0:
            raise LearnError(f"margin must be a finite depth >= 0 in m, got {margin}")
        flat, shape = _query_points(p)
        if margin > 0.0:
            key = (k, margin)
            if key not in self._eroded_cache:
                self._eroded_cache[key] = _eroded(hull, margin, what)
            hull = self._eroded_cache[key]
        out = flat.copy()
        outside = _offsets(hull, flat).max(axis=1) > 0.0
        if np.any(outside):
            out[outside] = _closest_on_boundary(hull, flat[outside])[0]
        return out.reshape(*shape, 3)

    # --- files -------------------------------------------------------------------------

    def save(self, path: str | Path) -> Path:
        """Writes the bundle as npz (``bundle.npz`` inside ``path`` if it is a folder), atomically.

        Arrays: ``points``, ``demo_index``, ``min_radius``, ``hull_inflated``, the hull's
        ``hull_vertices`` (V, 3), ``hull_simplices`` (F, 3) into them and ``hull_equations``
        (F, 4); the tube sections' vertices and equations concatenated, section k being rows
        ``tube_vertex_offsets[k]:tube_vertex_offsets[k + 1]`` of ``tube_vertices`` (and
        likewise for ``tube_equations``); and the alignment (``reference``, ``s_ref``,
        ``s_demo``, ``aligned_points``, ``alignment_cost``).

        Returns:
            The file written.

        Raises:
            LearnError: If the folder to write into does not exist.
        """
        path = Path(path)
        if path.is_dir():
            path = path / "bundle.npz"
        if not path.parent.is_dir():
            raise LearnError(f"{path}: folder {path.parent} does not exist")
        hv, hs, he = _hull_arrays(self.hull)
        tube_v = [s.points[s.vertices] for s in self.sections]
        tube_e = [s.equations for s in self.sections]
        arrays = dict(
            format=np.array(BUNDLE_FORMAT), points=self.points, demo_index=self.demo_index,
            min_radius=np.array(self.min_radius), hull_inflated=np.array(self.hull_inflated),
            hull_vertices=hv, hull_simplices=hs, hull_equations=he,
            tube_vertices=np.concatenate(tube_v),
            tube_vertex_offsets=np.cumsum([0] + [len(v) for v in tube_v]),
            tube_equations=np.concatenate(tube_e),
            tube_equation_offsets=np.cumsum([0] + [len(e) for e in tube_e]),
            reference=np.array(self.alignment.reference), s_ref=self.alignment.s_ref,
            s_demo=self.alignment.s_demo, aligned_points=self.alignment.points,
            alignment_cost=self.alignment.cost,
        )
        tmp = path.with_name(f".{path.name}.partial")  # open() gives 0666 less the umask; mkstemp 0600
        try:
            with open(tmp, "wb") as f:
                np.savez_compressed(f, **arrays)
            os.replace(tmp, path)
        except BaseException:
            tmp.unlink(missing_ok=True)
            raise
        return path

    @classmethod
    def load(cls, path: str | Path) -> TrajectoryBundle:
        """Reads a bundle written by :meth:`save` (a file, or a folder holding ``bundle.npz``).

        The hulls are rebuilt by Qhull from the stored vertices (the same polytopes; their
        triangulation may differ from the stored equations' order).

        Raises:
            LearnError: If the file is missing or is not a ``prvd-bundle/1`` file.
        """
        path = Path(path)
        if path.is_dir():
            path = path / "bundle.npz"
        if not path.is_file():
            raise LearnError(f"{path}: no such bundle file")
        try:
            with np.load(path, allow_pickle=False) as npz:
                missing = set(_KEYS) - set(npz.files)
                if missing:
                    raise LearnError(f"{path}: not a trajectory bundle, lacks {', '.join(sorted(missing))}")
                a = {key: npz[key] for key in _KEYS}
        except (OSError, ValueError) as e:
            raise LearnError(f"{path}: not a readable npz file ({e})") from None
        if str(a["format"]) != BUNDLE_FORMAT:
            raise LearnError(f"{path}: format {str(a['format'])!r}, expected {BUNDLE_FORMAT!r}")
        vo = a["tube_vertex_offsets"]
        sections = tuple(_convex_hull(a["tube_vertices"][vo[k]:vo[k + 1]], f"{path}: tube section {k}")
                         for k in range(len(vo) - 1))
        alignment = Alignment(reference=int(a["reference"]), s_ref=a["s_ref"], s_demo=a["s_demo"],
                              points=a["aligned_points"], cost=a["alignment_cost"])
        return cls(points=a["points"], demo_index=a["demo_index"],
                   hull=_convex_hull(a["hull_vertices"], f"{path}: hull"), sections=sections,
                   alignment=alignment, min_radius=float(a["min_radius"]),
                   hull_inflated=bool(a["hull_inflated"]))

    # --- helpers -----------------------------------------------------------------------

    def _section(self, k: int) -> ConvexHull:
        if isinstance(k, bool) or not isinstance(k, (int, np.integer)) or not 0 <= k < len(self.sections):
            raise LearnError(f"tube section index must be an integer in 0..{len(self.sections) - 1}, "
                             f"got {k!r}")
        return self.sections[int(k)]

    @staticmethod
    def _contains(hull: ConvexHull, p: np.ndarray) -> np.ndarray | bool:
        flat, shape = _query_points(p)
        inside = _offsets(hull, flat).max(axis=1) <= _tolerance(hull)
        return bool(inside[0]) if shape == () else inside.reshape(shape)

    @staticmethod
    def _distance(hull: ConvexHull, p: np.ndarray) -> np.ndarray | float:
        flat, shape = _query_points(p)
        d = _signed_distance(hull, flat)
        return float(d[0]) if shape == () else d.reshape(shape)

    def __repr__(self) -> str:
        return (f"TrajectoryBundle({self.n_demos} demos, {len(self.points)} points, "
                f"hull {self.volume * 1e6:.1f} cm³, {self.n_sections} sections, "
                f"min_radius {self.min_radius * 1e3:.1f} mm)")
