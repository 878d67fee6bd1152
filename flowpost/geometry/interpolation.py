"""Tetrahedral interpolation of particle-attached values (Mollon et al. 2012, Appendix A4).

The alpha shape of the particle centres splits the flow into tetrahedra whose corners are
particles; a point inside a kept tetrahedron gets the linear (barycentric) interpolation of the
values at its four corners, a point outside gets NaN. Sampling it on a regular grid in a plane
gives continuous maps such as the velocity fields of Fig. 8.
"""

from __future__ import annotations

import numpy as np
import xarray as xr
from numpy.typing import ArrayLike

from flowpost.core.checks import as_alpha, as_array, as_points, as_positive
from flowpost.geometry.alpha import AlphaShape, alpha_shape

__all__ = ["interpolate", "interpolation_nodes", "plane_field"]

_PLANES = {"x": (0, (1, 2)), "y": (1, (0, 2)), "z": (2, (0, 1))}
_AXES = "xyz"


def interpolate(centres: ArrayLike, values: ArrayLike, query_points: ArrayLike, alpha: float,
                shape: AlphaShape | None = None) -> np.ndarray:
    """Linear interpolation of particle values inside the alpha shape of the particle centres.

    Parameters
    ----------
    centres : (N, 3) ndarray of float, m
        Particle centres (the interpolation nodes).
    values : (N,) or (N, k) ndarray of float
        Value(s) attached to each particle (any unit; NaN allowed and propagated).
    query_points : (Q, 3) ndarray of float, m
        Where to evaluate.
    alpha : float, m
        Alpha-shape radius bound (> 0, inf for the convex hull); tetrahedra of circumradius
        >= alpha are holes.
    shape : AlphaShape, optional
        ``alpha_shape(centres, alpha)`` already built (to evaluate many query sets); it must have
        been built from these centres with this alpha.

    Returns
    -------
    (Q,) or (Q, k) ndarray of float
        Interpolated values; NaN outside the kept tetrahedra. Inside a tetrahedron with corner
        values v_i and barycentric coordinates l_i, the value is sum(l_i v_i), so a field linear in
        position is reproduced exactly.

    Examples
    --------
    >>> import numpy as np
    >>> tet = np.array([[0.0, 0, 0], [1, 0, 0], [0, 1, 0], [0, 0, 1]])
    >>> interpolate(tet, tet @ [1.0, 2.0, 3.0], [[0.25, 0.25, 0.25], [2.0, 2.0, 2.0]], alpha=10.0)
    array([1.5, nan])
    """
    centres = as_points(centres, "centres")
    vals = np.asarray(values)
    if vals.ndim not in (1, 2):
        raise ValueError(f"values has shape {vals.shape}; expected (N,) or (N, k)")
    vals = as_array(vals, "values", shape=(len(centres),) + vals.shape[1:], finite=False)
    query_points = as_points(query_points, "query_points")
    alpha = as_alpha(alpha)
    shape = _shape_of(centres, alpha, shape)
    simplex, bary = shape.locate_barycentric(query_points)
    inside = simplex >= 0
    out_shape = (len(query_points),) + vals.shape[1:]
    out = np.full(out_shape, np.nan)
    if inside.any():
        corners = shape.delaunay_simplices[simplex[inside]]  # (q, 4)
        lam = bary[inside]
        if vals.ndim == 1:
            out[inside] = np.einsum("qi,qi->q", lam, vals[corners])
        else:
            out[inside] = np.einsum("qi,qik->qk", lam, vals[corners])
    return out


def interpolation_nodes(centres, query_points, alpha: float,
                        shape: AlphaShape | None = None) -> np.ndarray:
    """The particles whose values :func:`interpolate` reads at ``query_points``.

    They are the corners of the kept tetrahedra that hold the query points: a value that is not
    among them cannot change the result (not even as NaN), so a costly per-particle value (the
    solid fraction) need only be computed there. Parameters as :func:`interpolate`.

    Returns
    -------
    (M,) ndarray of int64
        Sorted indices into ``centres``.

    Examples
    --------
    >>> import numpy as np
    >>> pts = np.array([[0.0, 0, 0], [1, 0, 0], [0, 1, 0], [0, 0, 1], [5, 5, 5]])
    >>> interpolation_nodes(pts, [[0.1, 0.1, 0.1]], alpha=1.0).tolist()
    [0, 1, 2, 3]
    """
    centres = as_points(centres, "centres")
    query_points = as_points(query_points, "query_points")
    shape = _shape_of(centres, as_alpha(alpha), shape)
    simplex = shape.locate(query_points)
    return np.unique(shape.delaunay_simplices[simplex[simplex >= 0]])


def _shape_of(centres: np.ndarray, alpha: float, shape: AlphaShape | None) -> AlphaShape:
    """``shape`` checked to be ``alpha_shape(centres, alpha)``, or that shape built."""
    if shape is None:
        return alpha_shape(centres, alpha)
    if not isinstance(shape, AlphaShape) or shape.alpha != alpha or not (
        shape.points.shape == centres.shape and np.array_equal(shape.points, centres)
    ):
        raise ValueError("shape was not built from these centres with this alpha; expected "
                         "alpha_shape(centres, alpha)")
    return shape


def plane_field(centres: ArrayLike, values: ArrayLike, plane: str = "z", offset: float = 0.0,
                spacing: float = 0.005, alpha: float = 0.05,
                extent: tuple[tuple[float, float], tuple[float, float]] | None = None
                ) -> xr.DataArray:
    """Interpolated particle values on a regular grid in an axis-aligned plane.

    Parameters
    ----------
    centres : (N, 3) ndarray of float, m
    values : (N,) or (N, k) ndarray of float
    plane : {"x", "y", "z"}
        The axis normal to the plane (``"z"``: the X-Y symmetry plane of the flow, Fig. 8).
    offset : float, m
        Position of the plane along that axis.
    spacing : float, m
        Grid step in both in-plane directions, > 0.
    alpha : float, m
        Alpha-shape radius bound of :func:`interpolate`.
    extent : ((float, float), (float, float)), optional
        Ranges of the two in-plane axes (in x, y, z order), m. Default: the centres' bounding box.

    Returns
    -------
    xarray.DataArray
        Dims are the two in-plane axes (e.g. ``("y", "x")`` for ``plane="z"``, so it plots with y
        up), plus ``"component"`` for (N, k) values; NaN outside the flow. Coordinates in m; the
        normal axis is a scalar coordinate.

    Examples
    --------
    >>> import numpy as np
    >>> g = np.linspace(0.0, 1.0, 5)
    >>> pts = np.stack(np.meshgrid(g, g, g), -1).reshape(-1, 3)
    >>> f = plane_field(pts, pts[:, 0] + 2 * pts[:, 1], plane="z", offset=0.5, spacing=0.5,
    ...                 alpha=1.0)
    >>> f.dims, f.values.round(12).tolist()
    (('y', 'x'), [[0.0, 0.5, 1.0], [1.0, 1.5, 2.0], [2.0, 2.5, 3.0]])
    """
    centres = as_points(centres, "centres")
    if plane not in _PLANES:
        raise ValueError(f"plane is {plane!r}; expected 'x', 'y' or 'z'")
    try:
        offset = float(offset)
    except (TypeError, ValueError):
        raise ValueError(f"offset is {offset!r}; expected a number (m)") from None
    if not np.isfinite(offset):
        raise ValueError(f"offset is {offset}; expected a finite number (m)")
    spacing = as_positive(spacing, "spacing")
    normal, (a, b) = _PLANES[plane]
    if extent is None:
        if len(centres) == 0:
            raise ValueError("centres is empty; give extent to sample an empty field")
        lo, hi = centres.min(axis=0), centres.max(axis=0)
        extent = ((lo[a], hi[a]), (lo[b], hi[b]))
    ext = as_array(extent, "extent", shape=(2, 2))
    if np.any(ext[:, 1] < ext[:, 0]):
        raise ValueError(f"extent is {ext.tolist()}; expected ((low, high), (low, high))")
    ga = ext[0, 0] + spacing * np.arange(int(np.floor((ext[0, 1] - ext[0, 0]) / spacing + 1e-9)) + 1)
    gb = ext[1, 0] + spacing * np.arange(int(np.floor((ext[1, 1] - ext[1, 0]) / spacing + 1e-9)) + 1)
    mesh_b, mesh_a = np.meshgrid(gb, ga, indexing="ij")
    query = np.empty((mesh_a.size, 3))
    query[:, a] = mesh_a.ravel()
    query[:, b] = mesh_b.ravel()
    query[:, normal] = offset
    field = interpolate(centres, values, query, alpha)
    dims = (_AXES[b], _AXES[a])
    data = field.reshape((len(gb), len(ga)) + field.shape[1:])
    if field.ndim == 2:
        dims = dims + ("component",)
    return xr.DataArray(
        data,
        dims=dims,
        coords={
            _AXES[a]: (_AXES[a], ga, {"units": "m"}),
            _AXES[b]: (_AXES[b], gb, {"units": "m"}),
            _AXES[normal]: ((), offset, {"units": "m"}),
        },
        attrs={"alpha": alpha, "spacing": spacing, "plane": plane},
        name="field",
    )
