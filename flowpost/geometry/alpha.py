"""Alpha-shape envelope of a cloud of points (Mollon et al. 2012, Appendix A2).

The cloud (normally the eight corners of every brick) is triangulated by Delaunay; the tetrahedra
whose circumscribed sphere has a radius below ``alpha`` are kept. Their union is the non-convex
envelope of the flow: its volume is the flow's volume, its boundary the flow's outline, and a point
is inside the flow when it is inside one of the kept tetrahedra. With ``alpha = inf`` it is the
convex hull.

The triangulation is by default flowpost's own Bowyer-Watson kernel with exact predicates
(``flowpost.geometry._delaunay_kernels``), several times faster than Qhull and exact on cospherical input
without jitter; ``kernel="qhull"`` uses ``scipy.spatial.Delaunay``, as does ``alpha = inf``.
docs/algorithms.md (A2) has the proofs.

Convention: a tetrahedron is kept when its circumradius R < alpha (the paper's alpha, a length).
CGAL and gudhi parametrise the same shapes by alpha^2 = R^2; VTK's ``Delaunay3D`` and OVITO use the
length directly (their "alpha" / probe radius).
"""

from __future__ import annotations

import logging
from dataclasses import dataclass, field

import numpy as np
import xarray as xr
from numpy.typing import ArrayLike
from scipy.spatial import Delaunay, QhullError

from flowpost.core.checks import as_alpha, as_array, as_points
from flowpost.geometry import _alpha_kernels as _k
from flowpost.geometry import _delaunay_kernels as _dk

__all__ = ["AlphaShape", "alpha_shape", "alpha_volume_curve", "KERNELS", "QHULL_OPTIONS",
           "triangulate"]

_log = logging.getLogger(__name__)

#: Qhull options for the triangulation: Qbb scales the paraboloid lift, Qc keeps coplanar
#: (duplicate) points out of the vertices, Qz adds a point at infinity, which makes cospherical
#: input (the 8 corners of a box, a perfect lattice) well conditioned, Q12 tolerates wide facets.
#: Triangulated output (Qt, always on in scipy) may hold flat tetrahedra where points are
#: cospherical; they are detected and handled (see :class:`AlphaShape`).
QHULL_OPTIONS = "Qbb Qc Qz Q12"

#: Delaunay codes :func:`alpha_shape` can use: "exact" (the Numba Bowyer-Watson kernel of
#: flowpost.geometry._delaunay_kernels, exact predicates; finite alpha only) and "qhull"
KERNELS = ("exact", "qhull")

#: above this many times the cloud's extent, a finite alpha goes to Qhull: the enclosing
#: tetrahedron of the exact kernel would lie so far out that its coordinates lose the cloud
_EXACT_MAX_ALPHA = 1e6

#: points closer than this times the largest coordinate are one point for the exact kernel (as
#: Qhull's Qc merges them): copies of a corner rounded differently by neighbouring bricks
MERGE_TOL = 1e-13


@dataclass(frozen=True)
class _Triangulation:
    vertices: np.ndarray  # (N', 3) m: the points, then (exact kernel) 4 enclosing vertices
    simplices: np.ndarray  # (K, 4) int64 into vertices; the first n_real use points only
    neighbors: np.ndarray  # (K, 4) int64, -1 on the outer boundary
    n_real: int
    six_v: np.ndarray  # (K,) signed 6 x volume
    radius: np.ndarray  # (K,) circumradius, m (inf for the enclosing tetrahedra)
    flat: np.ndarray  # (K,) bool


def triangulate(points, alpha: float = np.inf, kernel: str = "exact") -> _Triangulation | None:
    """Delaunay triangulation with per-tetrahedron geometry; None when the cloud spans no volume.

    Parameters
    ----------
    points : (N, 3) ndarray of float, m
    alpha : float, m
        Only the tetrahedra with circumradius < alpha need be Delaunay ones: with a finite alpha
        the exact kernel triangulates inside an enclosing tetrahedron more than 2 alpha away
        (the tetrahedra touching it come last and have radius inf). ``inf`` (the convex hull)
        always uses Qhull.
    kernel : {"exact", "qhull"}
        "exact" falls back to Qhull, with a warning, should its final check fail (it cannot with
        exact predicates: a guard) or a triangulation need more than ~N tetrahedra per point.

    Examples
    --------
    >>> tri = triangulate(np.eye(4, 3))
    >>> float(tri.radius[0]) > 0, triangulate(np.zeros((3, 3))) is None
    (True, True)
    """
    points = as_points(points, "points")
    if kernel not in KERNELS:
        raise ValueError(f"kernel is {kernel!r}; expected one of {KERNELS}")
    if len(points) < 4 or not _spans_volume(points):
        return None
    extent = float(np.ptp(points, axis=0).max())
    if kernel == "exact" and np.isfinite(alpha) and alpha <= _EXACT_MAX_ALPHA * extent:
        tri = _triangulate_exact(points, alpha)
        if tri is not None:
            return tri
        _log.warning("exact Delaunay kernel gave up on %d points; using Qhull", len(points))
    return _triangulate_qhull(points)


def _triangulate_qhull(points: np.ndarray) -> _Triangulation | None:
    try:
        tri = Delaunay(points, qhull_options=QHULL_OPTIONS)
    except QhullError:
        return None
    simplices = np.ascontiguousarray(tri.simplices, dtype=np.int64)
    six_v, radius, flat = _k.tetra_geometry(points, simplices)
    neighbors = np.ascontiguousarray(tri.neighbors, dtype=np.int64)
    return _Triangulation(points, simplices, neighbors, len(simplices), six_v, radius, flat)


def _triangulate_exact(points: np.ndarray, alpha: float) -> _Triangulation | None:
    order = _dk.brio_order(points)
    merge = MERGE_TOL * float(np.abs(points).max())
    pts = np.ascontiguousarray(points[order])
    per_point, buf = _dk.TETS_PER_POINT, 4096
    while True:
        ext, tets, nbr, _dup, status = _dk.delaunay(pts, alpha, merge, per_point, buf)
        if status != 1 or per_point > len(points):
            break
        # a triangulation far from the ~7 tetrahedra per point of a spread cloud (points on a
        # curve or a sphere): larger buffers, again
        per_point, buf = 4 * per_point, 8 * buf
    if status != 0:
        return None
    # rows 0-3 of ext are the enclosing vertices, row k >= 4 is points[order[k - 4]]; a
    # duplicate point is never a vertex
    simplices, neighbors, n_real, six_v, radius, flat = _dk.finish(ext, tets, nbr, order)
    vertices = np.vstack([points, ext[:4]])
    return _Triangulation(vertices, simplices, neighbors, n_real, six_v, radius, flat)


def _spans_volume(points: np.ndarray) -> bool:
    centred = points - points.mean(axis=0)
    sv = np.linalg.svd(centred[: min(len(points), 100_000)], compute_uv=False)
    return bool(len(sv) == 3 and sv[2] > 1e-10 * sv[0])


@dataclass(frozen=True, eq=False)
class AlphaShape:
    """The union of the Delaunay tetrahedra of ``points`` with circumradius < ``alpha``.

    Attributes
    ----------
    points : (N, 3) ndarray of float, m
        The cloud.
    alpha : float, m
        The radius bound.
    simplices : (K, 4) ndarray of int
        Kept tetrahedra (indices into ``points``), flat ones excluded, positively oriented:
        ``det(p1 - p0, p2 - p0, p3 - p0) > 0``.
    volume : float, m^3
        Sum of the kept tetrahedra's volumes.
    boundary_faces : (M, 3) ndarray of int
        Triangles that bound the shape, each with a normal (right-hand rule) pointing out of it.
    area : float, m^2
        Total area of ``boundary_faces``.
    n_components : int
        Number of regions connected through shared faces.

    Notes
    -----
    Flat tetrahedra (zero volume, where Qhull split cospherical points) carry the radius of their
    circumscribed circle: they are "filled" with their neighbours, so that they neither open holes
    in the boundary nor cut a region in two, but they add no volume and are not in ``simplices``.
    """

    points: np.ndarray
    alpha: float
    simplices: np.ndarray
    volume: float
    boundary_faces: np.ndarray
    area: float
    n_components: int
    _triangulation: _Triangulation | None = field(default=None, repr=False)
    _filled: np.ndarray | None = field(default=None, repr=False)

    def contains(self, query: ArrayLike) -> np.ndarray:
        """Whether each query point lies in a kept tetrahedron.

        Parameters
        ----------
        query : (Q, 3) ndarray of float, m

        Returns
        -------
        (Q,) ndarray of bool
        """
        return self.locate(query) >= 0

    def locate(self, query: ArrayLike) -> np.ndarray:
        """Index into the Delaunay simplices of the filled tetrahedron holding each query point.

        Returns (Q,) int64, -1 outside the shape. Points on a shared face may be given either side.
        """
        return self.locate_barycentric(query)[0]

    def locate_barycentric(self, query: ArrayLike) -> tuple[np.ndarray, np.ndarray]:
        """:meth:`locate` and the barycentric coordinates (Q, 4) of each point (NaN outside).

        The coordinates refer to the vertices of ``delaunay_simplices[index]``.
        """
        query = as_points(query, "query")
        if self._triangulation is None or len(query) == 0:
            return np.full(len(query), -1, dtype=np.int64), np.full((len(query), 4), np.nan)
        tri = self._triangulation
        # walks start from the previous answer: visiting the queries along a space-filling
        # curve keeps each walk to a few steps whatever order they come in
        order = _morton_order(query)
        s, bary = _k.locate(
            tri.vertices, tri.simplices, tri.neighbors,
            tri.six_v, tri.flat, np.ascontiguousarray(query[order]),
            max(1, min(64, len(query) // 256)),
        )
        s[order] = s.copy()
        bary[order] = bary.copy()
        inside = s >= 0
        inside[inside] = self._filled[s[inside]] & ~tri.flat[s[inside]]
        s[~inside] = -1
        bary[~inside] = np.nan
        return s, bary

    @property
    def delaunay_simplices(self) -> np.ndarray:
        """(K_all, 4) int64: the tetrahedra of the triangulation, kept or not.

        With Qhull, all of them; with the exact kernel, those not touching its enclosing
        tetrahedron, which include every tetrahedron of circumradius < alpha (the hull's large
        slivers may be missing). :meth:`locate` indexes these rows.
        """
        if self._triangulation is None:
            return np.zeros((0, 4), np.int64)
        tri = self._triangulation
        return tri.simplices[: tri.n_real]

    def to_pyvista(self):
        """The kept tetrahedra as a ``pyvista.UnstructuredGrid`` (cell type TETRA)."""
        import pyvista as pv

        return pv.UnstructuredGrid({pv.CellType.TETRA: self.simplices}, self.points)

    def surface(self):
        """The boundary as a ``pyvista.PolyData`` of outward triangles."""
        import pyvista as pv

        faces = np.hstack([np.full((len(self.boundary_faces), 1), 3), self.boundary_faces])
        return pv.PolyData(self.points, faces=faces.ravel())


def _morton_order(points: np.ndarray) -> np.ndarray:
    """Indices sorting points along a 3-D Morton (Z-order) curve (stable among equal codes)."""
    return np.argsort(_k.morton_codes(np.ascontiguousarray(points, dtype=np.float64)), kind="stable")


def _empty(points: np.ndarray, alpha: float) -> AlphaShape:
    return AlphaShape(points, alpha, np.zeros((0, 4), np.int64), 0.0, np.zeros((0, 3), np.int64),
                      0.0, 0)


def alpha_shape(points: ArrayLike, alpha: float, *, kernel: str = "exact") -> AlphaShape:
    """Alpha-shape envelope: the Delaunay tetrahedra with circumradius < ``alpha``.

    Parameters
    ----------
    points : (N, 3) ndarray of float, m
        The cloud, e.g. the corners of every brick, ``corners.reshape(-1, 3)``.
    alpha : float, m
        Largest circumradius kept, > 0; ``numpy.inf`` gives the convex hull. The paper uses
        0.05 m for 31 mm bricks and advises about twice the largest particle dimension; use
        :func:`alpha_volume_curve` to choose.
    kernel : {"exact", "qhull"}
        The Delaunay code. "exact" (the default): flowpost's Bowyer-Watson kernel with exact
        predicates, several times faster than Qhull; ``alpha = inf`` always goes to Qhull. Both
        give the same kept tetrahedra on points in general position, and the same volume on
        cospherical points (a lattice), whose Delaunay triangulation is not unique.

    Returns
    -------
    AlphaShape
        Fewer than 4 points, or points on a plane or a line, give an empty shape (volume 0).

    Examples
    --------
    >>> import numpy as np
    >>> g = np.linspace(0.0, 1.0, 5)
    >>> cube = np.stack(np.meshgrid(g, g, g), -1).reshape(-1, 3)
    >>> shape = alpha_shape(cube, alpha=0.5)
    >>> round(shape.volume, 9), round(shape.area, 9), shape.n_components
    (1.0, 6.0, 1)
    >>> bool(shape.contains([[0.5, 0.5, 0.5]])[0]), bool(shape.contains([[1.5, 0.5, 0.5]])[0])
    (True, False)
    """
    points = as_points(points, "points")
    alpha = as_alpha(alpha)
    tri = triangulate(points, alpha, kernel)
    if tri is None:
        return _empty(points, alpha)
    return _shape(points, alpha, tri)


def _shape(points: np.ndarray, alpha: float, tri: _Triangulation) -> AlphaShape:
    simplices = tri.simplices
    neighbors = tri.neighbors
    filled = tri.radius < alpha
    solid = filled & ~tri.flat
    faces, areas = _k.boundary_faces(tri.vertices, simplices, neighbors, filled, tri.flat,
                                     tri.six_v)
    n_components, _ = _k.count_components(neighbors, filled, solid)
    kept = simplices[solid]
    # positive orientation (det(b - a, c - a, d - a) > 0), as VTK expects of a TETRA cell
    negative = tri.six_v[solid] < 0
    kept[negative] = kept[negative][:, [0, 1, 3, 2]]
    return AlphaShape(
        points=points,
        alpha=alpha,
        simplices=kept,
        volume=float(np.abs(tri.six_v[solid]).sum() / 6.0),
        boundary_faces=faces,
        area=float(areas.sum()),
        n_components=int(n_components),
        _triangulation=tri,
        _filled=filled,
    )


def alpha_volume_curve(points: ArrayLike, alphas: ArrayLike) -> xr.Dataset:
    """Volume and number of regions of the alpha shape against alpha (to choose alpha).

    One triangulation serves every alpha. A good alpha is the smallest one at which the envelope is
    one region and the volume has stopped falling fast (paper, A2: about twice the largest
    particle dimension).

    Parameters
    ----------
    points : (N, 3) ndarray of float, m
    alphas : (A,) ndarray of float, m
        Values > 0 (inf allowed).

    Returns
    -------
    xarray.Dataset over ``alpha`` (m)
        ``volume`` (m^3), ``n_components``, and ``hull_volume`` (m^3, attrs): the convex hull's.

    Examples
    --------
    >>> import numpy as np
    >>> g = np.linspace(0.0, 1.0, 5)
    >>> cube = np.stack(np.meshgrid(g, g, g), -1).reshape(-1, 3)
    >>> curve = alpha_volume_curve(cube, [0.1, 0.5, np.inf])
    >>> curve.volume.values.round(9).tolist(), curve.n_components.values.tolist()
    ([0.0, 1.0, 1.0], [0, 1, 1])
    """
    points = as_points(points, "points")
    alphas = as_array(alphas, "alphas", shape=(None,), finite=False)
    for i, a in enumerate(alphas):
        as_alpha(a, f"alphas[{i}]")
    # one triangulation for every alpha, the convex hull's included: Qhull
    tri = triangulate(points, kernel="qhull")
    volume = np.zeros(len(alphas))
    n_components = np.zeros(len(alphas), dtype=np.int64)
    hull = 0.0
    if tri is not None:
        neighbors = tri.neighbors
        vol6 = np.abs(tri.six_v)
        hull = float(vol6[~tri.flat].sum() / 6.0)
        for j, a in enumerate(alphas):
            filled = tri.radius < a
            solid = filled & ~tri.flat
            volume[j] = vol6[solid].sum() / 6.0
            n_components[j] = _k.count_components(neighbors, filled, solid)[0]
    return xr.Dataset(
        {
            "volume": ("alpha", volume, {"units": "m^3"}),
            "n_components": ("alpha", n_components, {"units": "1"}),
        },
        coords={"alpha": ("alpha", alphas, {"units": "m"})},
        attrs={"hull_volume": hull},
    )
