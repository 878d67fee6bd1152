"""The macro-rough slope of the paper's Sect. 6 (case B, Fig. 11a): an undulating surface over
the mean slope plane, written as a ``[[walls]]`` mesh table of a scenario."""

from __future__ import annotations

import math

import numpy as np

__all__ = ["undulation_crest", "undulating_slope"]


def undulation_crest(amplitude: float, clearance: float = 0.001) -> float:
    """Height, m, of an :func:`undulating_slope`'s crests above its mean plane, along the
    normal: ``clearance + 2 amplitude``.

    Examples
    --------
    >>> round(undulation_crest(0.008), 6)
    0.017
    """
    return float(clearance + 2.0 * amplitude)


def undulating_slope(slope_angle_deg: float = 45.0, amplitude: float = 0.008,
                     wavelength: float = 0.062, length: float = 1.5, extent_z=(-0.4, 0.4),
                     clearance: float = 0.001, per_wave: int = 12,
                     transition_x: float = 0.0) -> dict:
    """A macro-rough slope (paper Sect. 6, Fig. 11a) as a ``[[walls]]`` mesh table.

    The surface is the mean slope plane raised by ``clearance + amplitude (1 - cos(2 pi u /
    wavelength))`` along its normal, ``u`` the distance up the slope from the transition line:
    ridges run across the slope (along Z). Peak to trough is ``2 amplitude``. The mesh lies at
    least ``clearance`` above the mean plane everywhere, so the scene's smooth slope plane (kept,
    as the run file's slope angle) is never touched through it.

    Parameters
    ----------
    slope_angle_deg : float, degrees
    amplitude, wavelength, length, clearance : float, m
        ``length`` is measured along the slope from the transition line (rounded up to whole
        segments, so that vertices sample the sinusoid at fixed phases).
    extent_z : (2,) sequence of float, m
    per_wave : int
        Segments per wavelength.
    transition_x : float, m

    Returns
    -------
    dict
        ``{"type": "mesh", "name": "rough_slope", "vertices": [...], "triangles": [...]}``.

    Examples
    --------
    >>> w = undulating_slope(length=0.124, per_wave=4)
    >>> len(w["vertices"]), len(w["triangles"])
    (18, 16)
    """
    theta = math.radians(float(slope_angle_deg))
    du = wavelength / per_wave
    n_seg = max(1, int(math.ceil(length / du - 1e-9)))
    u = du * np.arange(n_seg + 1)
    off = clearance + amplitude * (1.0 - np.cos(2 * np.pi * u / wavelength))
    # Point up the slope at distance u, then along the outward normal (sin, cos).
    x = transition_x - u * math.cos(theta) + off * math.sin(theta)
    y = u * math.sin(theta) + off * math.cos(theta)
    verts, tris = [], []
    for k in range(n_seg + 1):
        verts.append([float(x[k]), float(y[k]), float(extent_z[0])])
        verts.append([float(x[k]), float(y[k]), float(extent_z[1])])
    for k in range(n_seg):
        a, b, c, d = 2 * k, 2 * k + 1, 2 * k + 2, 2 * k + 3
        # Counter-clockwise seen from above the slope (normal pointing out of it).
        tris.append([a, c, b])
        tris.append([b, c, d])
    return {"type": "mesh", "name": "rough_slope",
            "vertices": [[round(v, 9) for v in p] for p in verts], "triangles": tris}
