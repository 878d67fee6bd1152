"""The four readings of a deposit's run-out R and width W (:data:`READINGS`; docs/validation.md,
"Section 5", gives the reading of record and why): the readings of a run's last frame
(:func:`deposit_readings`), the row keys of each (:func:`reading_keys`), and a sweep's rows read
one way (:func:`rows_for_reading`).
"""

from __future__ import annotations

import math

import numpy as np

__all__ = ["READINGS", "READING_EVICT", "READING_ALPHA", "READING_SEGMENT", "READING_THRESHOLD",
           "reading_keys", "deposit_readings", "rows_for_reading"]

READINGS = {
    "main03": ("a", "runout", "width", "n_deposit",
               "the main mass linked at 0.03 m (flowpost.deposit.main_mass)"),
    "main05": ("b", "runout_main05", "width_main05", "n_deposit_main05",
               "the main mass linked at 0.05 m (the paper's alpha)"),
    "front": ("c", "runout_front", "width_front", "n_front",
              "the x-density front of Appendix A1 at the last frame (threshold 5 per 0.01 m "
              "segment, after eviction at 0.03 m; along Z the same for W)"),
    "envelope": ("d", "runout_envelope", "width_envelope", "n_envelope",
                 "the alpha = 0.05 m envelope of the deposit (Appendix A2): its largest "
                 "region's extent along X and Z"),
}
"""The four readings of the deposit's R and W (docs/validation.md, "Section 5"): name ->
(letter, key of R, key of W, key of the particles counted, words). ``main03`` is the reading of
the rows before the readings existed (``runout``, ``width``); the angles phi_CM and phi_ap are
read one way in every reading (``travel_angle_deg``, ``fahrboeschung_deg``: the main mass at
0.03 m)."""
READING_EVICT = 0.03
"""Eviction radius of the readings ``front`` and ``envelope``, m (Appendix A1: 30 mm)."""
READING_ALPHA = 0.05
"""Alpha of the envelope reading and link distance of ``main05``, m (Appendix A2: 0.05 m)."""
READING_SEGMENT = 0.01
"""Segment length of the ``front`` reading, m (the x-density's of flowpost analyse)."""
READING_THRESHOLD = 5.0
"""Particles per segment that delimit the ``front`` reading (Appendix A1: 5)."""


def reading_keys(reading: str) -> tuple[str, str, str, str]:
    """A reading's name and the row keys of its R, W and particle count.

    Parameters
    ----------
    reading : str
        A name of :data:`READINGS` (``main03``, ``main05``, ``front``, ``envelope``) or its
        letter (``a`` to ``d``).

    Examples
    --------
    >>> reading_keys("b")
    ('main05', 'runout_main05', 'width_main05', 'n_deposit_main05')
    >>> reading_keys("main03")[1:3]
    ('runout', 'width')
    """
    for name, (letter, r, w, n, _) in READINGS.items():
        if str(reading).strip().lower() in (name, letter):
            return name, r, w, n
    raise ValueError(f"reading is {reading!r}; expected one of "
                     + ", ".join(f"{v[0]} ({k})" for k, v in READINGS.items()))


def _largest_region(shape) -> np.ndarray:
    """The kept tetrahedra (rows of ``shape.simplices``) of the alpha shape's largest region by
    volume, regions connected through shared faces; empty when the shape is."""
    from scipy.sparse import coo_matrix
    from scipy.sparse.csgraph import connected_components

    tets = shape.simplices
    if len(tets) == 0:
        return tets
    faces = np.sort(tets[:, [[1, 2, 3], [0, 2, 3], [0, 1, 3], [0, 1, 2]]], axis=2).reshape(-1, 3)
    n = np.int64(len(shape.points))
    if n < 2 ** 21:       # one int64 key a face (n^3 < 2^63): a sort of integers
        key = (faces[:, 0] * n + faces[:, 1]) * n + faces[:, 2]
    else:
        key = np.unique(faces, axis=0, return_inverse=True)[1].ravel()
    owner = np.repeat(np.arange(len(tets)), 4)
    order = np.argsort(key, kind="stable")
    fid, own = key[order], owner[order]
    twin = np.flatnonzero(fid[1:] == fid[:-1])       # a face is shared by at most two
    graph = coo_matrix((np.ones(len(twin)), (own[twin], own[twin + 1])),
                       shape=(len(tets), len(tets)))
    _, labels = connected_components(graph, directed=False)
    p = shape.points[tets]
    six_v = np.abs(np.einsum("ij,ij->i", p[:, 1] - p[:, 0],
                             np.cross(p[:, 2] - p[:, 0], p[:, 3] - p[:, 0])))
    return tets[labels == np.argmax(np.bincount(labels, weights=six_v))]


def deposit_readings(run) -> dict:
    """The deposit's R and W at the last frame by the readings ``main05``, ``front`` and
    ``envelope`` of :data:`READINGS` (``main03`` is :func:`flowpost.deposit.run_deposit_metrics`
    at 0.03 m, the row's ``runout`` and ``width``).

    Definitions (docs/validation.md, "Section 5"), X_t the transition line:

    - ``main05``: :func:`flowpost.deposit.run_deposit_metrics` with a link distance of
      :data:`READING_ALPHA` (R to the main mass's farthest vertex, W its extent along Z);
    - ``front``: the particles kept by the eviction of Appendix A1
      (:func:`flowpost.evict_isolated`, :data:`READING_EVICT`); R = X_max - X_t, X_max the
      front of :func:`flowpost.fronts.front.window_crossings` (the largest centre x with
      :data:`READING_THRESHOLD` centres in the :data:`READING_SEGMENT` behind it, the per-frame
      front of ``flowpost analyse``); W = Z_max - Z_min, the same crossings along Z;
    - ``envelope``: the alpha shape (:data:`READING_ALPHA`) of the kept particles' corners; its
      largest region by volume (tetrahedra connected through shared faces); R = its largest x
      - X_t, W its extent along Z.

    Returns
    -------
    dict
        ``runout_main05``, ``width_main05``, ``n_deposit_main05``, ``runout_front``,
        ``width_front``, ``n_front`` (particles kept), ``runout_envelope``, ``width_envelope``,
        ``n_envelope`` (particles with a corner in the region); lengths in m, NaN where a
        reading finds no deposit.

    Examples
    --------
    >>> import tempfile, os
    >>> from flowpost.data import make_run_file
    >>> from flowpost.io import open_run
    >>> p = make_run_file(os.path.join(tempfile.mkdtemp(), "r.h5"), n_frames=3, n_particles=60)
    >>> with open_run(p) as run:
    ...     sorted(deposit_readings(run))[:3]
    ['n_deposit_main05', 'n_envelope', 'n_front']
    """
    from flowpost.deposit import run_deposit_metrics
    from flowpost.fronts.eviction import evict_isolated
    from flowpost.fronts.front import window_crossings
    from flowpost.geometry.alpha import alpha_shape

    main = run_deposit_metrics(run, radius=READING_ALPHA)
    out = {"runout_main05": main.runout, "width_main05": main.width,
           "n_deposit_main05": main.n_deposit}
    x_t = float(run.scene.get("transition_x", 0.0))
    last = run.frame(-1)
    here = (np.ones(run.n_particles, bool) if last.present is None
            else np.asarray(last.present, bool))
    centres = last.position[here]
    kept = evict_isolated(centres, READING_EVICT) if len(centres) else np.zeros(0, bool)
    c = centres[kept]
    _, x_max = window_crossings([c[:, 0]], READING_SEGMENT, READING_THRESHOLD)
    z_min, z_max = window_crossings([c[:, 2]], READING_SEGMENT, READING_THRESHOLD)
    out.update(runout_front=float(x_max[0]) - x_t, width_front=float(z_max[0] - z_min[0]),
               n_front=int(kept.sum()))
    corners = (run.corners(-1)[here][kept] if run.has_corners else c[:, None, :])
    region = _largest_region(alpha_shape(corners.reshape(-1, 3), READING_ALPHA))
    if len(region):
        pts = corners.reshape(-1, 3)[np.unique(region)]
        out.update(runout_envelope=float(pts[:, 0].max()) - x_t,
                   width_envelope=float(pts[:, 2].max() - pts[:, 2].min()),
                   n_envelope=int(len(np.unique(np.unique(region) // corners.shape[1]))))
    else:
        out.update(runout_envelope=math.nan, width_envelope=math.nan, n_envelope=0)
    return out


def rows_for_reading(rows, reading: str) -> list[dict]:
    """The rows with ``runout``, ``width`` and ``n_deposit`` read the way ``reading`` reads
    them (:func:`reading_keys`): copies, the reading's values in those keys, None where a row
    lacks the reading (a row made before the readings existed), so that its cells are missing.

    Examples
    --------
    >>> rows = [{"case": "case0", "slope_deg": 45, "runout": 1.0, "runout_main05": 1.2}]
    >>> [r["runout"] for r in rows_for_reading(rows, "b")], rows_for_reading(rows, "c")[0]["runout"]
    ([1.2], None)
    """
    _, r_key, w_key, n_key = reading_keys(reading)
    return [{**r, "runout": r.get(r_key), "width": r.get(w_key), "n_deposit": r.get(n_key)}
            for r in rows]
