"""The substrate's relief in the plane of symmetry: its profile and the amplitude and wavelength
of its undulations (the macro-roughness of case B, Sect. 6 [37], Fig. 11a).

A run's scene records the substrate as a triangle mesh (``substrate_vertices`` (V, 3) m,
``substrate_triangles`` (T, 3)): the engine writes the idealised slope and plane
(docs/architecture.md, "Frame of reference and units") and, after them, any mesh wall of the
scenario (the undulating slope of examples/case-B.toml, which lies 1 to 17 mm above the mean 45
degree plane). The *relief* is the part of the mesh off the idealised substrate: the triangles with
a vertex farther than ``tol`` from it.

The profile is the section of the relief by the plane z = ``z`` (each triangle's edges cut by
it), its points ordered along the slope; the part above the slope (x < x_t) when there is one,
else the relief of the horizontal plane. In slope coordinates, s along the slope (downslope
positive, 0 at the transition line) and h along the upward normal (:func:`flowpost.layering.
height_above_substrate`), beyond the transition line s = x - x_t and h = y:

- **amplitude** (m): peak to trough, max h - min h over the profile;
- **wavelength** (m): the mean distance along s between successive upward crossings of the
  mid level (max h + min h) / 2. For a periodic profile successive crossings of any level are
  exactly one period apart, whatever the sampling; NaN with fewer than two crossings (less than
  about one and a half undulations).
"""

from __future__ import annotations

import math
from typing import NamedTuple

import numpy as np

from flowpost.core.checks import as_array
from flowpost.layering import height_above_substrate, scene_slope

__all__ = ["SubstrateRelief", "mesh_section", "slope_coordinates", "substrate_relief",
           "run_substrate_relief"]


class SubstrateRelief(NamedTuple):
    """The relief of a substrate in a plane z = const (see the module docstring)."""

    x: np.ndarray         # (P,) m, profile points ordered along the slope
    y: np.ndarray         # (P,) m
    s: np.ndarray         # (P,) m, along the slope, downslope positive, 0 at the transition
    h: np.ndarray         # (P,) m, height above the idealised substrate
    amplitude: float      # m, peak to trough; 0 for a planar substrate
    wavelength: float     # m; NaN for fewer than two undulations or a planar substrate
    planar: bool          # no relief off the idealised substrate in this plane


def slope_coordinates(x, y, slope_angle_deg, transition_x: float = 0.0):
    """``(s, h)``: distance along the slope (downslope positive, 0 at the transition line) and
    height above the idealised substrate, m, of points (x, y) in the plane of the flow; beyond
    the transition line (or without a slope angle) s = x - x_t and h = y.

    Examples
    --------
    >>> s, h = slope_coordinates([-1.0], [1.0], 45.0)
    >>> round(float(s[0]), 12), round(float(h[0]), 12)     # on the slope, 2^0.5 m upslope
    (-1.414213562373, 0.0)
    """
    x = np.asarray(x, dtype=np.float64)
    y = np.asarray(y, dtype=np.float64)
    xt = float(transition_x)
    h = height_above_substrate(np.column_stack([x, y, np.zeros_like(x)]), slope_angle_deg, xt)
    theta = math.nan if slope_angle_deg is None else float(slope_angle_deg)
    if not math.isfinite(theta):
        return x - xt, h
    t = math.radians(theta)
    return np.where(x < xt, (x - xt) * math.cos(t) - y * math.sin(t), x - xt), h


def mesh_section(vertices, triangles, z: float = 0.0) -> np.ndarray:
    """Points where the edges of a triangle mesh cross the plane z = ``z``, m.

    Parameters
    ----------
    vertices : (V, 3) array_like of float, m
    triangles : (T, 3) array_like of int
    z : float, m

    Returns
    -------
    (P, 3) ndarray of float, m
        Unique points (an edge shared by two triangles gives one), in no particular order;
        a vertex on the plane is a point; edges lying in the plane give their ends.

    Examples
    --------
    >>> v = [[0, 0, -1], [1, 0, -1], [0, 1, 1]]
    >>> mesh_section(v, [[0, 1, 2]]).tolist()
    [[0.0, 0.5, 0.0], [0.5, 0.5, 0.0]]
    """
    v = as_array(vertices, "vertices", shape=(None, 3))
    tri = as_array(triangles, "triangles", shape=(None, 3), dtype=np.int64)
    if tri.size and (tri.min() < 0 or tri.max() >= len(v)):
        raise ValueError(f"triangles index vertices 0 .. {len(v) - 1}; got indices "
                         f"{int(tri.min())} .. {int(tri.max())}")
    if not len(tri):
        return np.zeros((0, 3))
    edges = np.concatenate([tri[:, [0, 1]], tri[:, [1, 2]], tri[:, [2, 0]]])
    edges = np.unique(np.sort(edges, axis=1), axis=0)
    a, b = v[edges[:, 0]], v[edges[:, 1]]
    da, db = a[:, 2] - z, b[:, 2] - z
    crossing = da * db < 0
    w = da[crossing] / (da[crossing] - db[crossing])
    used = np.zeros(len(v), bool)
    used[edges.ravel()] = True
    on_plane = used & (v[:, 2] == z)
    out = np.concatenate([a[crossing] + (b[crossing] - a[crossing]) * w[:, None], v[on_plane]])
    out[:, 2] = z
    return np.unique(np.round(out, 12), axis=0)


def substrate_relief(vertices, triangles, slope_angle_deg, transition_x: float = 0.0,
                     z: float = 0.0, tol: float = 1e-6) -> SubstrateRelief:
    """The relief of a substrate mesh in the plane z = ``z``: its profile, amplitude and
    wavelength (definitions in the module docstring).

    Parameters
    ----------
    vertices : (V, 3) array_like of float, m
    triangles : (T, 3) array_like of int
    slope_angle_deg : float or None, degree
        The idealised slope's angle (None or NaN: the plane y = 0).
    transition_x : float, m
    z : float, m
        The plane of the section (0: the plane of symmetry).
    tol : float, m
        Vertices nearer than this to the idealised substrate lie on it.

    Returns
    -------
    SubstrateRelief
        ``planar`` (amplitude 0, wavelength NaN, an empty profile) when no triangle off the
        idealised substrate crosses the plane.

    Examples
    --------
    A sinusoid 10 mm peak to trough, 50 mm long, across a 45 degree slope (z from -1 to 1):

    >>> th = np.radians(45.0)
    >>> s = np.arange(-0.5, -0.1, 0.05 / 12)
    >>> h = 0.006 + 0.005 * np.sin(2 * np.pi * s / 0.05)
    >>> x, y = s * np.cos(th) + h * np.sin(th), -s * np.sin(th) + h * np.cos(th)
    >>> v = np.array([[x[i], y[i], zz] for i in range(len(s)) for zz in (-1.0, 1.0)])
    >>> tri = [[2 * i + a, 2 * i + b, 2 * i + c] for i in range(len(s) - 1)
    ...        for a, b, c in ((0, 2, 1), (1, 2, 3))]
    >>> r = substrate_relief(v, tri, 45.0)
    >>> round(r.amplitude, 6), round(r.wavelength, 6), r.planar
    (0.01, 0.05, False)
    """
    v = as_array(vertices, "vertices", shape=(None, 3))
    tri = as_array(triangles, "triangles", shape=(None, 3), dtype=np.int64)
    tol = float(tol)
    empty = np.zeros(0)
    if not len(tri):
        return SubstrateRelief(empty, empty, empty, empty, 0.0, math.nan, True)
    off = np.abs(height_above_substrate(v, slope_angle_deg, transition_x)) > tol
    relief = tri[off[tri].any(axis=1)]
    points = mesh_section(v, relief, z) if len(relief) else np.zeros((0, 3))
    if len(points) < 2:
        return SubstrateRelief(empty, empty, empty, empty, 0.0, math.nan, True)
    theta = math.nan if slope_angle_deg is None else float(slope_angle_deg)
    on_slope = points[:, 0] < float(transition_x)
    if math.isfinite(theta) and on_slope.sum() >= 2:
        # the relief of the slope, measured along its normal (beyond the transition line h is y,
        # a factor cos(theta) off for a point just past the break)
        points = points[on_slope]
    s, h = slope_coordinates(points[:, 0], points[:, 1], slope_angle_deg, transition_x)
    order = np.argsort(s, kind="stable")
    x, y, s, h = points[order, 0], points[order, 1], s[order], h[order]
    amplitude = float(h.max() - h.min())
    return SubstrateRelief(x, y, s, h, amplitude, _wavelength(s, h), amplitude <= tol)


def _wavelength(s, h) -> float:
    """Mean spacing along ``s`` of the upward crossings of the mid level of ``h`` (m)."""
    mid = 0.5 * (h.max() + h.min())
    d = h - mid
    up = np.flatnonzero((d[:-1] < 0) & (d[1:] >= 0))
    if len(up) < 2:
        return math.nan
    # linear interpolation of each crossing between the two samples around it
    w = -d[up] / (d[up + 1] - d[up])
    at = s[up] + w * (s[up + 1] - s[up])
    return float(np.mean(np.diff(at)))


def run_substrate_relief(run, z: float = 0.0, tol: float = 1e-6) -> SubstrateRelief:
    """:func:`substrate_relief` of a run's scene (``substrate_vertices``,
    ``substrate_triangles``, ``slope_angle_deg``, ``transition_x``); planar when the scene
    records no mesh."""
    scene = getattr(run, "scene", None) or {}
    v, tri = scene.get("substrate_vertices"), scene.get("substrate_triangles")
    theta, xt = scene_slope(run)
    if v is None or tri is None or len(tri) == 0:
        empty = np.zeros(0)
        return SubstrateRelief(empty, empty, empty, empty, 0.0, math.nan, True)
    return substrate_relief(v, tri, theta, xt, z=z, tol=tol)
