"""Energy budgets of a run (Mollon et al. 2012, Sect. 4.2, eqs. 3-4, Fig. 9).

A run file may carry the engine's cumulative energies (``/observables/energy``, J): the potential
energy, the kinetic energy per lab axis and in rotation, the elastic energy stored in contacts and
the energy dissipated by the four mechanisms (brick-substrate / brick-brick, normal damping /
friction). When it does not, the potential and kinetic energies are recomputed from the positions,
velocities, angular velocities and the shapes' principal inertia; dissipation is then unknown.

The balance residual is ``E(t) - E(0)`` with ``E = potential + kinetic + elastic + dissipated``: zero
for a code that books every joule.
"""

from __future__ import annotations

import math

import numpy as np
import xarray as xr

from flowpost.core.checks import as_array, check_same_length
from flowpost.core.quaternion import conjugate, rotate
from flowpost.io.schema import ENERGY_NAMES, GRAVITY

__all__ = ["GRAVITY", "KINETIC_NAMES", "DISSIPATION_NAMES", "MECHANISM_LABELS", "MECHANISM_WORDS",
           "dissipation_names",
           "frame_energies", "energy_series", "with_budget", "balance_residual",
           "dissipation_shares", "segment_dissipation", "stop_time", "STOP_FRACTION"]

_CLASS = {"bs": "brick_substrate", "bb": "brick_brick"}
#: What each dissipation column means, in words (figures and the report), in the order of the
#: figures and the report's table.
MECHANISM_LABELS = {
    "bs_tangential": "brick-substrate friction",
    "bs_normal": "brick-substrate normal damping",
    "bb_tangential": "brick-brick friction",
    "bb_normal": "brick-brick normal damping",
}
#: The kinetic energies of the schema (``flowpost.io.schema.ENERGY_NAMES``), J.
KINETIC_NAMES = tuple(n for n in ENERGY_NAMES if n.startswith("kinetic_"))
#: Motion has stopped once the kinetic energy stays below this fraction of its peak.
STOP_FRACTION = 0.01
#: The paper's four dissipations, in the order of :data:`MECHANISM_LABELS`, J.
DISSIPATION_NAMES = tuple(f"dissipated_{m}" for m in MECHANISM_LABELS)
#: A further wall class's mechanisms, in words.
MECHANISM_WORDS = {"tangential": "friction", "normal": "normal damping"}


def frame_energies(mass, inertia, position, velocity, angular_velocity=None,
                   orientation=None) -> dict:
    """Potential and kinetic energies of one frame, J.

    Parameters
    ----------
    mass : (N,) ndarray of float, kg
    inertia : (N, 3) ndarray of float, kg m^2
        Principal moments of inertia (body frame).
    position : (N, 3) ndarray of float, m
    velocity : (N, 3) ndarray of float, m/s
    angular_velocity : (N, 3) ndarray of float, rad/s, lab frame, optional
    orientation : (N, 4) unit quaternions (w, x, y, z), body -> lab, optional
        Needed with ``angular_velocity`` to express it in the principal axes.

    Returns
    -------
    dict
        ``potential`` (m g y, zero at y = 0), ``kinetic_x``, ``kinetic_y``, ``kinetic_z``
        (1/2 m v_k^2 summed) and ``kinetic_rotation`` (1/2 sum_k I_k w_k^2 in the body frame; NaN
        without angular velocities or orientations).

    Examples
    --------
    >>> e = frame_energies([2.0], [[1.0, 1.0, 1.0]], [[0, 1.0, 0]], [[3.0, 0, 0]])
    >>> e["potential"], e["kinetic_x"]
    (19.62, 9.0)
    """
    mass = as_array(mass, "mass", shape=(None,))
    n = len(mass)
    inertia = as_array(inertia, "inertia", shape=(n, 3))
    position = as_array(position, "position", shape=(n, 3))
    velocity = as_array(velocity, "velocity", shape=(n, 3))
    trans = 0.5 * mass[:, None] * velocity**2
    out = {"potential": float(np.sum(mass * GRAVITY * position[:, 1])),
           "kinetic_x": float(trans[:, 0].sum()), "kinetic_y": float(trans[:, 1].sum()),
           "kinetic_z": float(trans[:, 2].sum()), "kinetic_rotation": float("nan")}
    if angular_velocity is not None and orientation is not None:
        omega = as_array(angular_velocity, "angular_velocity", shape=(n, 3))
        q = as_array(orientation, "orientation", shape=(n, 4))
        body = rotate(conjugate(q), omega)
        out["kinetic_rotation"] = float(0.5 * np.sum(inertia * body**2))
    return out


def energy_series(run, progress: bool = False) -> xr.Dataset:
    """The energy time series of a run, J, with the budget terms of :func:`with_budget`.

    Parameters
    ----------
    run : flowpost.io.Run
    progress : bool
        Show a progress bar while recomputing from the frames.

    Returns
    -------
    xarray.Dataset over ``time``
        The file's energies when it has them (attr ``energy_source = "file"``); otherwise
        ``potential`` and the four kinetic energies recomputed frame by frame from the velocities
        and the shapes' inertia (``energy_source = "recomputed"``, no dissipation).

    Examples
    --------
    >>> import tempfile, os
    >>> from flowpost.data import make_run_file
    >>> from flowpost.io import open_run
    >>> p = make_run_file(os.path.join(tempfile.mkdtemp(), "r.h5"), n_frames=4, n_particles=20,
    ...                   energy=False)
    >>> with open_run(p) as run:
    ...     e = energy_series(run)
    >>> e.attrs["energy_source"], e.kinetic_x.shape
    ('recomputed', (4,))
    """
    energy = run.energy
    if len(energy.data_vars):
        energy.attrs["energy_source"] = "file"
        return with_budget(energy)
    rows = []
    frames = range(run.n_frames)
    if progress:
        from tqdm.auto import tqdm

        frames = tqdm(frames, desc="energies", unit="frame")
    inertia, mass = run.inertia, run.mass
    for i in frames:
        fr = run.frame(i)
        if fr.velocity is None:
            raise ValueError(f"{run.path} has neither energies nor velocities; expected one of "
                             "them to compute the kinetic energy")
        rows.append(frame_energies(mass, inertia, fr.position, fr.velocity,
                                   fr.angular_velocity, fr.orientation))
    names = ["potential", *KINETIC_NAMES]
    data = {k: ("time", np.array([r[k] for r in rows], dtype=np.float64).reshape(-1),
                {"units": "J"}) for k in names}
    ds = xr.Dataset(data, coords={"time": ("time", run.time, {"units": "s"})},
                    attrs={"energy_source": "recomputed"})
    return with_budget(ds)


def with_budget(energy: xr.Dataset) -> xr.Dataset:
    """Add ``kinetic`` (sum of the kinetic terms), ``dissipated`` (sum of the dissipations, when
    any), ``total`` (potential + kinetic + elastic + dissipated) and ``residual`` = total - total
    at the first frame, all J.

    Examples
    --------
    >>> ds = xr.Dataset({"potential": ("time", [10.0, 4.0]), "kinetic_x": ("time", [0.0, 5.0]),
    ...                  "dissipated_bs_tangential": ("time", [0.0, 1.0])})
    >>> with_budget(ds).residual.values
    array([0., 0.])
    """
    out = energy.copy()
    kin = [k for k in KINETIC_NAMES if k in out]
    if kin:
        out["kinetic"] = sum(out[k].fillna(0.0) for k in kin)
        out["kinetic"].attrs.update(units="J", long_name="total kinetic energy")
    dis = dissipation_names(out)
    if dis:
        out["dissipated"] = sum(out[k] for k in dis)
        out["dissipated"].attrs.update(units="J", long_name="total dissipated energy")
    terms = [k for k in ("potential", "kinetic", "elastic", "dissipated") if k in out]
    if terms and out.sizes.get("time", 0):
        total = sum(out[k] for k in terms)
        out["total"] = total
        out["total"].attrs.update(units="J", long_name=" + ".join(terms))
        out["residual"] = total - total.isel(time=0)
        out["residual"].attrs.update(units="J", long_name="energy balance residual E(t) - E(0)")
    return out


def dissipation_names(energy) -> list[str]:
    """The cumulative dissipation series of a dataset: the paper's four (:data:`DISSIPATION_NAMES`)
    that are present, then those of any further contact class (``dissipated_<class>_normal`` /
    ``_tangential``, e.g. a release box's walls), in the dataset's order.

    Examples
    --------
    >>> ds = xr.Dataset({"dissipated_box_normal": ("time", [0.0]),
    ...                  "dissipated_bb_normal": ("time", [0.0]), "potential": ("time", [1.0])})
    >>> dissipation_names(ds)
    ['dissipated_bb_normal', 'dissipated_box_normal']
    """
    paper = [k for k in DISSIPATION_NAMES if k in energy]
    extra = [str(k) for k in energy.data_vars if str(k).startswith("dissipated_")
             and str(k).endswith(("_normal", "_tangential")) and k not in DISSIPATION_NAMES]
    return paper + extra


def balance_residual(energy: xr.Dataset) -> float:
    """Largest |E(t) - E(0)| relative to the energy released, ``max(E_p(0) - E_p(t))`` (or, when
    the potential energy never drops, the largest kinetic energy). NaN when neither is known or
    the file books no dissipation (the budget cannot close).

    Examples
    --------
    >>> ds = xr.Dataset({"potential": ("time", [10.0, 4.0]), "kinetic_x": ("time", [0.0, 5.0]),
    ...                  "dissipated_bs_tangential": ("time", [0.0, 0.4])})
    >>> round(balance_residual(ds), 6)   # 0.6 J missing of 6 J released
    0.1
    """
    e = energy if "residual" in energy else with_budget(energy)
    if "residual" not in e or "dissipated" not in e or "potential" not in e:
        return float("nan")
    released = float((e.potential.isel(time=0) - e.potential).max())
    if released <= 0 and "kinetic" in e:
        released = float(e.kinetic.max())
    if released <= 0:
        return float("nan")
    return float(np.abs(e.residual).max()) / released


def dissipation_shares(energy: xr.Dataset) -> dict:
    """Final shares of the dissipated energy by mechanism and by contact class.

    Parameters
    ----------
    energy : xarray.Dataset
        With the cumulative ``dissipated_*`` series of the run file (docs/schema.md).

    Returns
    -------
    dict of float
        Keys ``bs_tangential``, ``bs_normal``, ``bb_tangential``, ``bb_normal`` (each mechanism),
        ``brick_substrate``, ``brick_brick`` (each class), ``friction``, ``normal_damping``, and
        ``dissipated`` (the total, J); shares are fractions of the total dissipated between the
        first and last frames. A further wall class ``c`` (``dissipated_c_normal``, e.g. the
        release box) adds ``c_normal``, ``c_tangential`` and ``c``, and counts in the total.
        Empty when the dataset has no dissipation.

    Examples
    --------
    >>> ds = xr.Dataset({k: ("time", [0.0, v]) for k, v in zip(DISSIPATION_NAMES, (6, 2, 1.5, .5))})
    >>> s = dissipation_shares(ds)
    >>> s["bs_tangential"], s["brick_brick"], s["friction"]
    (0.6, 0.2, 0.75)
    """
    names = dissipation_names(energy)
    if not names or energy.sizes.get("time", 0) == 0:
        return {}
    final = {k[len("dissipated_"):]: float(energy[k].isel(time=-1) - energy[k].isel(time=0))
             for k in names}
    total = sum(final.values())
    out = {"dissipated": total}
    if total <= 0:
        return out
    out.update({k: v / total for k, v in final.items()})
    for cls in dict.fromkeys(k.rsplit("_", 1)[0] for k in final):
        label = _CLASS.get(cls, cls)
        out[label] = sum(v for k, v in final.items() if k.rsplit("_", 1)[0] == cls) / total
    out.setdefault("brick_substrate", 0.0)
    out.setdefault("brick_brick", 0.0)
    out["friction"] = sum(v for k, v in final.items() if k.endswith("tangential")) / total
    out["normal_damping"] = sum(v for k, v in final.items() if k.endswith("normal")) / total
    return out


def segment_dissipation(by_segment) -> xr.DataArray | None:
    """Cumulative dissipation per X segment at the last frame, J (Fig. 9b).

    Parameters
    ----------
    by_segment : xarray.DataArray (time, x, mechanism) or None
        ``Run.dissipation_by_segment``.

    Returns
    -------
    xarray.DataArray (segment, mechanism) or None
        Coordinate ``segment`` is the segment centre (m); attrs ``segment_edges`` (S + 1,) m.

    Examples
    --------
    >>> d = xr.DataArray(np.ones((2, 3, 4)), dims=("time", "x", "mechanism"),
    ...                  coords={"x": [0.05, 0.15, 0.25]}, attrs={"segment_edges": [0, .1, .2, .3]})
    >>> segment_dissipation(d).dims
    ('segment', 'mechanism')
    """
    if by_segment is None:
        return None
    if not isinstance(by_segment, xr.DataArray) or by_segment.dims != ("time", "x", "mechanism"):
        raise ValueError(f"by_segment has dims {getattr(by_segment, 'dims', None)!r}; expected "
                         "a DataArray (time, x, mechanism)")
    if by_segment.sizes["time"] == 0:
        return None
    last = by_segment.isel(time=-1, drop=True).rename(x="segment")
    edges = as_array(by_segment.attrs.get("segment_edges", []), "segment_edges", shape=(None,))
    check_same_length(segment=last.segment.values, edges=edges[1:])
    last.attrs = {"units": "J", "long_name": "cumulative dissipation per X segment",
                  "segment_edges": edges}
    last.segment.attrs["units"] = "m"
    return last


def stop_time(ds, fraction: float = STOP_FRACTION) -> float:
    """When motion stops: the first time after the kinetic energy's peak from which the total
    kinetic energy (translation and rotation) stays below ``fraction`` of that peak to the last
    frame, s; NaN when it does not (the run ends in motion) or there is no kinetic energy.

    Examples
    --------
    >>> import xarray as xr
    >>> e = [0.0, 10.0, 4.0, 0.05, 0.2, 0.01]
    >>> ds = xr.Dataset({k: ("time", e if k == "kinetic_x" else [0.0] * 6) for k in KINETIC_NAMES},
    ...                 coords={"time": [0.0, 0.1, 0.2, 0.3, 0.4, 0.5]})
    >>> stop_time(ds)   # 0.05 at 0.3 s is below 1 % of 10 J, but 0.2 J at 0.4 s is not
    0.5
    """
    t = ds.time.values
    e = sum(np.asarray(ds[k].values, dtype=np.float64) for k in KINETIC_NAMES)
    if not np.isfinite(e).any() or np.nanmax(e) <= 0:
        return math.nan
    peak = int(np.nanargmax(e))
    above = np.flatnonzero(~(e[peak:] < fraction * e[peak]))      # NaN counts as moving
    last = peak + int(above[-1])
    return float(t[last + 1]) if last + 1 < len(t) else math.nan
