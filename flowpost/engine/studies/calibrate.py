"""Identification of the contact parameters from single-brick trajectories (paper Sect. 3.2).

The paper films single bricks hitting the substrate (4 impacts) and a brick (2 impacts) with
two cameras at 1,000 frames/s and fits the four parameters of each contact class (k_n, e_n^2,
k_t, mu*) by least squares between measured and simulated trajectories. :func:`calibrate`
does the same, one contact class per list of trajectories.

The replay of each trajectory and the cost it is fitted by, from its initial state estimated
with the parameters to the replay's finer step in contact, are
:mod:`flowpost.engine.studies.impact_replay`'s. The fit of one class is
:mod:`flowpost.engine.studies.calibration_fit`'s, what it gives (:class:`ContactFit`,
:class:`Calibration`, :class:`FitProgress`) :mod:`flowpost.engine.studies.calibration_results`'s;
this module checks the arguments and runs the fits.

Uncertainty
    The covariance is ``(J^T J)^-1`` of the whitened residuals at the optimum, with J by
    forward differences of steps well above the sawtooth of a replay and well below the
    parameters' uncertainty; it includes the nuisance parameters, so the contact parameters'
    standard errors account for the unknown initial states. Intervals are 95 % Wald intervals,
    on ``log k`` for the stiffnesses (so they stay positive). A parameter whose interval spans
    more than a factor of two (stiffnesses) or more than +/-25 % of its value (e_n^2, mu*), or
    that sits at a bound, is reported as not identified by the data. :func:`jackknife`
    refits with each impact left out, an estimate of the spread that does not lean on the
    linearisation.

Where the time goes
    All of it is in replays (:mod:`flowpost.engine.studies.impact_replay`); the linear algebra of the
    4 + 12 K unknowns of K impacts is negligible. One evaluation is K replays, a Jacobian
    14 K more (forward differences of the 4 contact parameters and 10 of the 12 state
    components; the two shifts along the plane are analytic), the starting search 26 K.
    Four 30-frame impacts from Table 1's row (bench/calibrate_bench.py): 26 evaluations in
    the search, then 22 evaluations and 14 Jacobians in one least-squares round, 976
    replays of 0.08-0.2 s, 2.6 minutes of one core. The replays of a batch (an evaluation,
    a Jacobian, the search) run on ``workers`` processes, every CPU by default: the same
    numbers, the wall time divided by about the number of cores. The re-estimated noise and
    the final whitening cost no replay: the residuals are kept unwhitened.

Stopping
    ``stop`` (Ctrl-C in ``flowpost calibrate``) ends a fit between two replays with the best
    fit so far: the trust region's current point (the last point with a Jacobian, so with
    its standard errors), or before the first Jacobian the best point evaluated (without);
    ``success`` is False, ``interrupted`` True and ``message`` says which.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from typing import TYPE_CHECKING

import numpy as np

from flowpost.engine.dem.system import TABLE1_BRICK_BRICK, TABLE1_BRICK_SUBSTRATE

from .calibration_fit import FitReplays, fit_class
from .calibration_results import PARAMETERS, Calibration, ContactFit, FitProgress
from .impact_replay import (
    CONTACT_DT,
    SIGMA0,
    poses_from_markers,
    read_impact,
    theta_of,
    trajectory_residuals,
)

if TYPE_CHECKING:    # the annotations' names only
    import xarray as xr

__all__ = ["Calibration", "ContactFit", "FitProgress", "calibrate", "fit_impacts", "jackknife",
           "trajectory_residuals", "poses_from_markers", "PARAMETERS", "CLASSES", "CONTACT_DT"]

#: Contact classes, in the order of :func:`calibrate`'s arguments.
CLASSES = ("brick_substrate", "brick_brick")
_TABLE1 = {"brick_substrate": TABLE1_BRICK_SUBSTRATE, "brick_brick": TABLE1_BRICK_BRICK}

_DEFAULT_BOUNDS = {"kn": (1e3, 1e7), "en2": (0.01, 1.0), "kt": (1e2, 1e7), "mu": (0.0, 2.0)}


# -- the fits ---------------------------------------------------------------------------------

def _bounds(initial, bounds, cls):
    p0 = dict(_TABLE1[cls].as_dict(), **(initial or {}))
    b = dict(_DEFAULT_BOUNDS, **(bounds or {}))
    for name in list(p0) + list(b):
        if name not in PARAMETERS:
            raise ValueError(f"{name!r} is not a contact parameter; expected one of "
                             f"{', '.join(PARAMETERS)}")
    for name in PARAMETERS:
        lo, hi = b[name]
        if name in ("kn", "kt") and lo <= 0:
            raise ValueError(f"bounds[{name!r}] low is {lo}; expected a positive stiffness")
        if not lo < hi:
            raise ValueError(f"bounds[{name!r}] is {(lo, hi)}; expected low < high")
        if not lo <= p0[name] <= hi:
            raise ValueError(f"initial {name} is {p0[name]}; expected within its bounds "
                             f"{(lo, hi)}")
    lo = theta_of({k: v[0] for k, v in b.items()})
    hi = theta_of({k: v[1] for k, v in b.items()})
    return theta_of(p0), lo, hi


def _workers(workers) -> int:
    if workers is None:
        import multiprocessing

        from flowpost.core.cpus import available_cpus

        # A daemonic process (a pool's or a cluster's worker) may not start processes.
        return 1 if multiprocessing.current_process().daemon else available_cpus()
    if isinstance(workers, bool) or not isinstance(workers, int | np.integer) or workers < 1:
        raise ValueError(f"workers is {workers!r}; expected a positive number of processes "
                         "(1: replays in this process) or None (every CPU)")
    return int(workers)


def _check_noise(noise):
    if noise is not None:
        bad = set(noise) - set(SIGMA0)
        if bad or not all(float(v) > 0 for v in noise.values()):
            raise ValueError(f"noise is {noise!r}; expected positive 'position' (m) and "
                             "'orientation' (rad) sigmas")


def _check_max_nfev(max_nfev):
    if isinstance(max_nfev, bool) or not isinstance(max_nfev, int | np.integer) or max_nfev < 1:
        raise ValueError(f"max_nfev is {max_nfev!r}; expected a positive number of evaluations")


def fit_impacts(trajectories, contact_class="brick_substrate", initial=None, bounds=None,
                dt=None, noise=None, search=True, max_nfev=30, contact_dt=None, workers=None,
                progress=None, stop=None) -> ContactFit:
    """Fit kn, en2, kt and mu of one contact class to several impacts at once.

    Parameters
    ----------
    trajectories : sequence of xarray.Dataset
        One impact each, over ``time`` (T,) s on a frame grid (missing frames allowed):
        ``position`` (T, 3) m and ``orientation`` (T, 4) (w, x, y, z, body -> lab) of the
        centre of mass and principal axes, or ``markers`` (T, K, 3) m with ``marker_body``
        (K, 3) m. At least 2 frames must be in free flight (1 mm or more from the obstacle)
        before the impact. The obstacle is the plane ``y = 0`` (brick_substrate) or a fixed
        brick whose pose the attributes ``target_position`` m and ``target_orientation`` give
        (brick_brick; ``target_outer_dimensions`` m, default the paper's brick). Attributes
        ``shape_outer_dimensions`` (m, body x, y, z), ``shape_sweep_radius`` m and
        ``shape_density`` kg/m^3 give the moving brick (default the paper's brick).
    contact_class : {"brick_substrate", "brick_brick"}
    initial : dict, optional
        Starting contact parameters (default the class's Table 1 row).
    bounds : dict, optional
        ``{name: (low, high)}`` for any of the four parameters.
    dt : float, s, optional
        Replay time step in free flight, rounded down to divide the frame interval (default
        1e-5 s, :data:`flowpost.engine.studies.impact_replay.DEFAULT_DT`; a trajectory's own ``dt``
        attribute, the step a synthetic one was made with, is not used).
    noise : dict, optional
        Measurement noise sigmas, ``position`` m and ``orientation`` rad. Default: estimated
        from the residuals at the optimum.
    search : bool
        Start from the best point of a 5 x 5 grid over (en2, mu) (25 replays of every
        trajectory, in one batch); False starts at ``initial``.
    max_nfev : int
        Most evaluations of each least-squares round (each iteration costs one replay per
        trajectory, and a new point 14 more, 16 for brick-brick, for its Jacobian).
    contact_dt : float, s, optional
        Replay time step of the parts of a frame in which the brick may touch its obstacle
        (rounded down to divide ``dt``; default :data:`CONTACT_DT`). The switch of eq. 1
        happens at a whole step, which moves a rebound by about
        ``(1 - e_n^2) omega dt / (1 + e_n)`` of its velocity (omega = sqrt(k_n / m)): 0.3 mm
        over 20 ms at dt = 1e-5 s for Table 1's bricks, more than a camera's noise.
    workers : int, optional
        Processes that run the replays (default every CPU this process may use, or 1 in a
        daemonic worker process; 1: all in this process). The numbers do not depend on it.
    progress : callable, optional
        Called with a :class:`FitProgress` as each replay ends.
    stop : callable, optional
        Asked between replays; when it returns True the fit ends at once with the best fit
        so far, ``success`` False and ``interrupted`` True (what Ctrl-C does in
        ``flowpost calibrate``).

    Returns
    -------
    ContactFit

    Examples
    --------
    >>> from flowpost import engine
    >>> true = {"kn": 1e5, "en2": 0.5, "kt": 4e4, "mu": 0.4}
    >>> runs = [engine.drop_test(height=0.01, orientation=(0.98, 0.2, 0.0, 0.0),
    ...                          velocity=(0.5, -1.0, 0.0), contact=true, duration=0.025,
    ...                          dt=2e-5, output_interval=1e-3)]
    >>> fit = fit_impacts(runs, initial={"en2": 0.45, "mu": 0.4}, search=False, dt=2e-5,
    ...                   noise={"position": 1e-4, "orientation": 1e-3}, max_nfev=10,
    ...                   workers=1)
    >>> abs(fit.params["en2"] - 0.5) < 0.02
    True
    """
    if contact_class not in CLASSES:
        raise ValueError(f"contact_class is {contact_class!r}; expected one of "
                         f"{', '.join(CLASSES)}")
    trajectories = list(trajectories)
    if not trajectories:
        raise ValueError("trajectories is empty; expected at least one trajectory")
    theta0, lo, hi = _bounds(initial, bounds, contact_class)
    _check_noise(noise)
    _check_max_nfev(max_nfev)
    workers = _workers(workers)
    impacts = [read_impact(ds, k, "trajectories", contact_class, dt, contact_dt)
               for k, ds in enumerate(trajectories)]
    with FitReplays(impacts, workers, stop) as pool:
        return fit_class(pool, range(len(impacts)), contact_class, theta0, lo, hi, noise,
                         search, max_nfev, progress)


def calibrate(bs_trajectories: Sequence[xr.Dataset] | None = None,
              bb_trajectories: Sequence[xr.Dataset] | None = None, **options) -> Calibration:
    """Identify both contact classes of Table 1 from drop tests (paper Sect. 3.2).

    Parameters
    ----------
    bs_trajectories : sequence of xarray.Dataset, optional
        Impacts of a brick on the substrate, the plane ``y = 0`` (the paper has 4).
    bb_trajectories : sequence of xarray.Dataset, optional
        Impacts of a brick on a fixed brick (the paper has 2); each names its target's pose
        (``target_position``, ``target_orientation`` attributes).
    **options
        Passed to :func:`fit_impacts` for both classes (``initial``, ``bounds``, ``dt``,
        ``contact_dt``, ``noise``, ``search``, ``max_nfev``, ``workers``, ``progress``,
        ``stop``); ``initial`` defaults to each class's Table 1 row. The classes share one
        set of worker processes.

    Returns
    -------
    Calibration
        ``.brick_substrate`` and ``.brick_brick``: a :class:`ContactFit` each, ``None`` for a
        class given no trajectories or left unfitted because ``stop`` ended the fit of the
        one before (then named in ``.skipped``).
    """
    if not bs_trajectories and not bb_trajectories:
        raise ValueError("bs_trajectories and bb_trajectories are both empty; expected "
                         "impacts of at least one contact class")
    known = {"initial", "bounds", "dt", "contact_dt", "noise", "search", "max_nfev", "workers",
             "progress", "stop"}
    unknown = sorted(set(options) - known)
    if unknown:
        raise ValueError(f"calibrate got the option(s) {', '.join(unknown)}; expected some of "
                         f"{', '.join(sorted(known))}")
    noise = options.get("noise")
    _check_noise(noise)
    max_nfev = options.get("max_nfev", 30)
    _check_max_nfev(max_nfev)
    workers = _workers(options.get("workers"))
    impacts, plans = [], []
    for cls, trs in zip(CLASSES, (bs_trajectories, bb_trajectories), strict=True):
        if not trs:
            continue
        theta0, lo, hi = _bounds(options.get("initial"), options.get("bounds"), cls)
        first = len(impacts)
        impacts += [read_impact(ds, k, "bb_trajectories" if cls == "brick_brick"
                                else "bs_trajectories", cls, options.get("dt"),
                                options.get("contact_dt"))
                    for k, ds in enumerate(trs)]
        plans.append((cls, range(first, len(impacts)), theta0, lo, hi))
    fits, skipped = {c: None for c in CLASSES}, []
    stop = options.get("stop")
    with FitReplays(impacts, workers, stop) as pool:
        for cls, index, theta0, lo, hi in plans:
            if stop is not None and stop():
                skipped.append(cls)
                continue
            fits[cls] = fit_class(pool, index, cls, theta0, lo, hi, noise,
                                  options.get("search", True), max_nfev, options.get("progress"))
    return Calibration(**fits, skipped=tuple(skipped))


def jackknife(trajectories, fit: ContactFit, dt=None, max_nfev=10, contact_dt=None,
              workers=None, progress=None, stop=None) -> dict:
    """Leave-one-impact-out refits: a spread of the estimates that does not rely on the
    linearisation at the optimum.

    Each refit starts from ``fit``'s parameters and initial states, with its noise sigmas.

    Parameters
    ----------
    trajectories : sequence of xarray.Dataset
        The impacts ``fit`` was made from (at least 3), in the same order.
    fit : ContactFit
    dt, contact_dt : float, s, optional
        As :func:`fit_impacts` took them.
    max_nfev : int
    workers, progress, stop
        As :func:`fit_impacts` takes them (the refits share one set of workers). A refit that
        ``stop`` ends leaves NaN for it and for those not made.

    Returns
    -------
    dict
        ``{name: (K,) ndarray}`` of the K leave-one-out estimates, and ``stderr``: the
        jackknife standard error ``sqrt((K-1)/K sum (x_i - mean)^2)`` of each parameter (of
        ``log k`` times k for the stiffnesses; NaN if a refit is missing).
    """
    trajectories = list(trajectories)
    k = len(trajectories)
    if k < 3:
        raise ValueError(f"trajectories has {k} impacts; expected at least 3 to leave one out")
    if len(fit.initial_states) != k:
        raise ValueError(f"fit was made from {len(fit.initial_states)} impacts; "
                         f"trajectories has {k}")
    _check_max_nfev(max_nfev)
    workers = _workers(workers)
    impacts = [read_impact(ds, j, "trajectories", fit.contact_class, dt, contact_dt)
               for j, ds in enumerate(trajectories)]
    for imp, state in zip(impacts, fit.initial_states, strict=True):
        imp.starts = [np.asarray(state, dtype=np.float64)]
    theta0, lo, hi = _bounds(fit.params, None, fit.contact_class)
    est = {p: np.full(k, np.nan) for p in PARAMETERS}
    with FitReplays(impacts, workers, stop) as pool:
        for i in range(k):
            if stop is not None and stop():
                break
            f = fit_class(pool, [j for j in range(k) if j != i], fit.contact_class, theta0, lo,
                          hi, dict(fit.noise), False, max_nfev, progress)
            if f.interrupted:
                break
            for p in PARAMETERS:
                est[p][i] = f.params[p]
    out = dict(est)
    se = {}
    for p in PARAMETERS:
        v = np.log(est[p]) if p in ("kn", "kt") else est[p]
        s = math.sqrt((k - 1) / k * float(np.sum((v - v.mean()) ** 2)))
        se[p] = s * fit.params[p] if p in ("kn", "kt") else s
    out["stderr"] = se
    return out
