"""Identification of the contact parameters from single-brick trajectories (paper Sect. 3.2).

The paper films single bricks hitting the substrate (4 impacts) and a brick (2 impacts) with
two cameras at 1,000 frames/s and fits the four parameters of each contact class (k_n, e_n^2,
k_t, mu*) by least squares between measured and simulated trajectories. :func:`calibrate`
does the same, one contact class per list of trajectories.

The replay of each trajectory and the cost it is fitted by, from its initial state estimated
with the parameters to the replay's finer step in contact, are :mod:`flowpost.engine.impact_replay`'s.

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
    All of it is in replays (:mod:`flowpost.engine.impact_replay`); the linear algebra of the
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

import logging
import math
from collections.abc import Sequence
from dataclasses import dataclass
from typing import TYPE_CHECKING

import numpy as np

from flowpost.core import quaternion as quat

from ._config import GRAVITY
from .impact_replay import (
    CONTACT_DT,
    N_STATE,
    SIGMA0,
    ImpactProblem,
    Interrupted,
    ReplayPool,
    params_of,
    poses_from_markers,
    read_impact,
    rotvec,
    theta_of,
    trajectory_residuals,
    whiten,
)
from .system import TABLE1_BRICK_BRICK, TABLE1_BRICK_SUBSTRATE

if TYPE_CHECKING:    # the annotations' names only
    import xarray as xr

__all__ = ["Calibration", "ContactFit", "FitProgress", "calibrate", "fit_impacts", "jackknife",
           "trajectory_residuals", "poses_from_markers", "PARAMETERS", "CLASSES", "CONTACT_DT"]

log = logging.getLogger(__name__)

#: The identified parameters, in the order of the fitted vector.
PARAMETERS = ("kn", "en2", "kt", "mu")
#: Contact classes, in the order of :func:`calibrate`'s arguments.
CLASSES = ("brick_substrate", "brick_brick")
_TABLE1 = {"brick_substrate": TABLE1_BRICK_SUBSTRATE, "brick_brick": TABLE1_BRICK_BRICK}

_DEFAULT_BOUNDS = {"kn": (1e3, 1e7), "en2": (0.01, 1.0), "kt": (1e2, 1e7), "mu": (0.0, 2.0)}
#: Points per axis of the starting grid over (en2, mu).
_GRID = 5
_Z95 = 1.959963984540054
#: Relative change of the cost that ends a least-squares round: a replay is smooth only to
#: about 0.01 of the cost (the contact steps), and a parameter's standard error moves it 0.5.
_FTOL = 1e-4


# -- results ----------------------------------------------------------------------------------

@dataclass(frozen=True)
class ContactFit:
    """The identified parameters of one contact class, with their uncertainty.

    Attributes
    ----------
    contact_class : str
    params : dict
        ``kn`` N/m, ``en2``, ``kt`` N/m, ``mu``.
    stderr : dict
        Standard errors (delta method for the stiffnesses; ``inf`` where the Jacobian is
        singular).
    interval : dict
        95 % intervals ``(low, high)`` (on log k for the stiffnesses).
    identified : dict
        False where the data cannot pin the parameter (see the module notes).
    correlation : (4, 4) ndarray of float
        Correlations of (log kn, en2, log kt, mu), the nuisance states marginalised.
    noise : dict
        The noise sigmas of the likelihood: ``position`` m, ``orientation`` rad.
    estimated_noise : bool
        True when the sigmas were estimated from the residuals.
    cost : float
        Half the sum of squared whitened residuals at the optimum.
    n_residuals, n_trajectories, n_parameters : int
        Residuals, trajectories, fitted parameters (4 + 12 per trajectory).
    initial_states : (K, 12) ndarray of float
        Fitted state at each first time stamp: position m, rotation of the first measured
        orientation rad (lab), velocity m/s, angular velocity rad/s.
    success : bool
    message : str
    evaluations, jacobians, replays : int
        Cost evaluations (one replay per trajectory each), Jacobians (14 replays per
        trajectory, 16 for brick-brick) and replays in all, the starting search included.
    interrupted : bool
        True when ``stop`` ended the fit: the parameters are the best fit so far, not
        converged (``message`` says where they come from).
    """

    contact_class: str
    params: dict
    stderr: dict
    interval: dict
    identified: dict
    correlation: np.ndarray
    noise: dict
    estimated_noise: bool
    cost: float
    n_residuals: int
    n_trajectories: int
    n_parameters: int
    initial_states: np.ndarray
    success: bool
    message: str
    evaluations: int = 0
    jacobians: int = 0
    replays: int = 0
    interrupted: bool = False

    def __str__(self) -> str:
        units = {"kn": "N/m", "kt": "N/m", "en2": "", "mu": ""}
        lines = [f"{self.contact_class}: {self.n_trajectories} trajectories, "
                 f"{self.n_residuals} residuals, {self.n_parameters} parameters "
                 f"(4 + 12 initial-state per trajectory), "
                 f"{'converged' if self.success else 'not converged: ' + self.message}",
                 f"  noise: position {self.noise['position'] * 1e3:.3g} mm, orientation "
                 f"{math.degrees(self.noise['orientation']):.3g} deg"
                 f" ({'estimated from the residuals' if self.estimated_noise else 'given'})",
                 f"  fit: {self.evaluations} evaluations, {self.jacobians} Jacobians, "
                 f"{self.replays} replays"]
        for k in PARAMETERS:
            lo, hi = self.interval[k]
            note = "" if self.identified[k] else "   not identified by these data"
            lines.append(f"  {k:<4}= {self.params[k]:<11.5g} +/- {self.stderr[k]:<9.2g} "
                         f"95% [{lo:.4g}, {hi:.4g}] {units[k]}{note}")
        names = ("log kn", "en2", "log kt", "mu")
        lines.append("  correlations: " + " " * 4 + "".join(f"{n:>8}" for n in names))
        for n, row in zip(names, self.correlation, strict=True):
            lines.append(f"  {'':14}{n:>6}" + "".join(f"{v:8.2f}" for v in row))
        return "\n".join(lines)

    def table_row(self) -> str:
        """The Table 1 row: en2, mu, kn, kt/kn, with 95 % intervals."""
        p, i = self.params, self.interval
        return (f"{self.contact_class:<16} en2 {p['en2']:.3f} [{i['en2'][0]:.3f}, "
                f"{i['en2'][1]:.3f}]  mu {p['mu']:.3f} [{i['mu'][0]:.3f}, {i['mu'][1]:.3f}]  "
                f"kn {p['kn']:.3g} [{i['kn'][0]:.3g}, {i['kn'][1]:.3g}] N/m  "
                f"kt/kn {p['kt'] / p['kn']:.2f}")


@dataclass(frozen=True)
class Calibration:
    """Both contact classes of Table 1 (``None`` for a class without trajectories, or one
    that ``stop`` left unfitted: those are in ``skipped``)."""

    brick_substrate: ContactFit | None
    brick_brick: ContactFit | None
    skipped: tuple = ()

    @property
    def interrupted(self) -> bool:
        """Whether ``stop`` ended a fit (or left a class unfitted)."""
        return bool(self.skipped) or any(
            f.interrupted for f in (self.brick_substrate, self.brick_brick) if f is not None)

    def __str__(self) -> str:
        fits = [f for f in (self.brick_substrate, self.brick_brick) if f is not None]
        return "\n\n".join([str(f) for f in fits]
                            + [f"{c}: not fitted (stopped before it)" for c in self.skipped])

    def table(self) -> str:
        """Table 1 rows with 95 % intervals."""
        fits = [f for f in (self.brick_substrate, self.brick_brick) if f is not None]
        return "\n".join(f.table_row() for f in fits)


@dataclass(frozen=True)
class FitProgress:
    """Where a fit stands: what :func:`fit_impacts` gives its ``progress`` as each replay ends.

    Attributes
    ----------
    contact_class : str
    stage : str
        ``"start"`` (the candidate starting states), ``"search"`` (the grid over en2, mu),
        ``"fit"`` (the least-squares rounds) or ``"done"``.
    round : int
        Least-squares round (1, then one more each time the noise is re-estimated).
    evaluations, jacobians, replays : int
        So far in this fit.
    batch : tuple of int
        (done, total) replays of the batch under way ((0, 0) between batches).
    cost : float
        Of the last evaluation (NaN before the first).
    best : float
        The lowest cost evaluated under the current noise sigmas.
    """

    contact_class: str
    stage: str
    round: int
    evaluations: int
    jacobians: int
    replays: int
    batch: tuple
    cost: float
    best: float


def _summarise(cls, prob, sol, estimated, interrupted=False, replays=0):
    theta, states = prob.split(sol.x)
    params = params_of(theta)
    jac = sol.jac
    m, n = sum(prob.sizes), len(sol.x)
    nan4 = np.full((4, 4), np.nan)
    try:
        if jac is None:
            raise np.linalg.LinAlgError
        cov = np.linalg.pinv(jac.T @ jac)[:4, :4]
        if not np.all(np.isfinite(cov)) or np.any(np.diag(cov) <= 0):
            raise np.linalg.LinAlgError
        sx = np.sqrt(np.diag(cov))
        corr = cov / np.outer(sx, sx)
    except np.linalg.LinAlgError:
        sx, corr = np.full(4, np.inf), nan4
    stderr, interval, identified = {}, {}, {}
    for j, k in enumerate(PARAMETERS):
        lo_b, hi_b = prob.lo[j], prob.hi[j]
        a, b = theta[j] - _Z95 * sx[j], theta[j] + _Z95 * sx[j]
        at_bound = theta[j] - lo_b < 1e-6 or hi_b - theta[j] < 1e-6
        if k in ("kn", "kt"):
            stderr[k] = float(params[k] * sx[j])
            interval[k] = (float(math.exp(a)) if np.isfinite(a) else 0.0,
                           float(math.exp(b)) if np.isfinite(b) else math.inf)
            identified[k] = bool(np.isfinite(sx[j]) and 2 * _Z95 * sx[j] < math.log(2.0)
                                 and not at_bound)
        else:
            stderr[k] = float(sx[j])
            interval[k] = (float(a), float(b))
            identified[k] = bool(np.isfinite(sx[j])
                                 and _Z95 * sx[j] < 0.25 * abs(theta[j]) and not at_bound)
    return ContactFit(
        contact_class=cls, params=params, stderr=stderr, interval=interval,
        identified=identified, correlation=corr, noise=dict(prob.sigma),
        estimated_noise=estimated, cost=float(sol.cost), n_residuals=m,
        n_trajectories=len(prob.impacts), n_parameters=n,
        initial_states=np.array(states), success=bool(sol.status > 0 and not interrupted),
        message=str(sol.message), evaluations=prob.evaluations, jacobians=prob.jacobians,
        replays=int(replays), interrupted=bool(interrupted))


# -- fitting ----------------------------------------------------------------------------------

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


def _flight_sigma(impacts):
    """Noise sigmas from the residuals of the free-flight fits (None where too few frames)."""
    rss_p = rss_o = 0.0
    dof = 0
    for imp in impacts:
        n = imp.flight
        if n < 3:
            continue
        t = imp.frames[:n] * imp.interval
        s = imp.state0
        p = s[0:3] + np.outer(t, s[6:9]) + 0.5 * np.outer(t ** 2, GRAVITY)
        rss_p += float(np.sum((imp.position[:n] - p) ** 2))
        rel = rotvec(np.array([quat.multiply(q, quat.conjugate(imp.q_ref))
                                for q in imp.orientation[:n]]))
        rss_o += float(np.sum((rel - (s[3:6] + np.outer(t, s[9:12]))) ** 2))
        dof += 3 * (n - 2)
    if dof < 6:
        return None
    return {"position": max(math.sqrt(rss_p / dof), 1e-7),
            "orientation": max(math.sqrt(rss_o / dof), 1e-6)}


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
        1e-5 s, :data:`flowpost.engine.impact_replay.DEFAULT_DT`; a trajectory's own ``dt``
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
    with _Replays(impacts, workers, stop) as pool:
        return _fit(pool, range(len(impacts)), contact_class, theta0, lo, hi, noise, search,
                    max_nfev, progress)


class _Replays(ReplayPool):
    """A :class:`ReplayPool` whose replays, in this process, run on one Numba thread (one
    brick: a parallel launch costs far more than its work, 30 ms against 1 ms to set a System
    up), and whose ``on_replay`` passes to the fit of the moment."""

    def __init__(self, impacts, workers, stop):
        super().__init__(impacts, workers=min(workers, max(1, 14 * len(impacts))), stop=stop)
        self.listener = None
        self.on_replay = lambda done, total: self.listener and self.listener(done, total)

    def __enter__(self):
        import numba

        self._threads = numba.get_num_threads()
        numba.set_num_threads(1)
        return self

    def __exit__(self, *exc):
        import numba

        try:
            self.close()
        finally:
            numba.set_num_threads(self._threads)
        return False


class _Watch:
    """What a fit has done so far: counts, the last and best costs, progress reports."""

    def __init__(self, contact_class, pool, progress):
        self.contact_class = contact_class
        self.pool = pool
        self.progress = progress
        self.replays0 = pool.replays
        self.stage, self.round = "start", 0
        self.cost = self.best = math.nan
        self.best_x = self.best_r = None
        self.prob = None
        pool.listener = self.replay_done

    def evaluation(self, kind, x, r):
        self.cost = c = 0.5 * float(r @ r)
        if kind == "evaluation" and not c >= self.best:      # nan best: the first
            self.best, self.best_x, self.best_r = c, np.array(x, dtype=np.float64), r
        if self.stage != "search":       # the search's points come in one batch: one report
            self.report()

    def reset_best(self, x, r):
        """After a change of sigma: the costs before it do not compare."""
        self.best, self.best_x, self.best_r = 0.5 * float(r @ r), np.array(x), r

    def replay_done(self, done, total):
        self.report(batch=(done, total))

    def report(self, batch=(0, 0)):
        if self.progress is None:
            return
        p = self.prob
        self.progress(FitProgress(
            contact_class=self.contact_class, stage=self.stage, round=self.round,
            evaluations=p.evaluations if p else 0, jacobians=p.jacobians if p else 0,
            replays=self.pool.replays - self.replays0, batch=batch, cost=self.cost,
            best=self.best))


def _least_squares(prob, x0, xlo, xhi, max_nfev):
    """One round: (x, status, message)."""
    from scipy.optimize import least_squares

    sol = least_squares(prob.fun, np.clip(x0, xlo, xhi), jac=prob.jac, bounds=(xlo, xhi),
                        method="trf", x_scale="jac", ftol=_FTOL, max_nfev=max_nfev)
    return sol.x, int(sol.status), str(sol.message)


def _fit(pool, index, contact_class, theta0, lo, hi, noise, search, max_nfev, progress=None):
    """The fit of checked impacts (``pool.impacts[i]`` for i in ``index``, each with its
    candidate starting states)."""
    from types import SimpleNamespace

    index = list(index)
    impacts = [pool.impacts[i] for i in index]
    sigma = dict(_flight_sigma(impacts) or SIGMA0, **(noise or {}))
    watch = _Watch(contact_class, pool, progress)
    prob = ImpactProblem(pool, index, sigma, lo, hi, on_evaluation=watch.evaluation)
    watch.prob = prob
    xlo = np.concatenate([lo, np.full(N_STATE * len(impacts), -np.inf)])
    xhi = np.concatenate([hi, np.full(N_STATE * len(impacts), np.inf)])
    x0 = np.concatenate([theta0] + [i.starts[0] for i in impacts])
    x = None
    try:
        # Candidate starting states (flowpost.engine.impact_replay, "What is fitted"): the one
        # that fits best at the starting parameters, all replayed in one batch.
        tasks = [(i, theta0, st) for i, imp in zip(index, impacts, strict=True)
                 for st in imp.starts] if any(len(i.starts) > 1 for i in impacts) else []
        raws = iter(pool.run(tasks))
        for imp in impacts:
            costs = [0.5 * float(np.sum(whiten(next(raws), len(imp.frames), sigma) ** 2))
                     for _ in imp.starts] if tasks else [0.0]
            imp.state0 = imp.starts[int(np.argmin(costs))]
        x0 = np.concatenate([theta0] + [i.state0 for i in impacts])
        if search:
            watch.stage = "search"
            x0 = _grid_start(prob, x0, lo, hi)
            watch.cost = watch.best
            watch.report()
        watch.stage = "fit"
        for rnd in range(4):
            watch.round = rnd + 1
            x, status, message = _least_squares(prob, x0, xlo, xhi, max_nfev)
            if noise is not None:
                break
            rp, mp, ro, mo = prob.field_rss(prob.fun(x))
            # Unbiased per-field variances: the fitted parameters use up n of the m degrees
            # of freedom, shared in proportion to the residual counts.
            shrink = 1.0 - len(x) / sum(prob.sizes)
            new = {"position": math.sqrt(rp / (mp * shrink)),
                   "orientation": math.sqrt(ro / (mo * shrink))}
            change = max(abs(new[k] / prob.sigma[k] - 1.0) for k in new)
            # The replays are kept unwhitened: the new sigmas cost no replay.
            prob.set_sigma(new)
            watch.reset_best(x, prob.fun(x))
            x0 = x
            if change < 0.1:
                break
            log.info("noise re-estimated (%s); refitting", new)
        # The whitened residuals and Jacobian at the optimum under the final sigmas.
        r = prob.fun(x)
        sol = SimpleNamespace(x=x, fun=r, jac=prob.jac(x), cost=0.5 * float(r @ r),
                              status=status, message=message)
        interrupted = False
    except Interrupted:
        interrupted = True
        sol = _so_far(prob, watch, x0)
    watch.stage = "done"
    watch.report()
    return _summarise(contact_class, prob, sol, noise is None, interrupted,
                      pool.replays - watch.replays0)


def _so_far(prob, watch, x0):
    """The best fit so far of an interrupted fit: the last point whose Jacobian is known
    (the trust region's current point), else the best point evaluated, else the start."""
    from types import SimpleNamespace

    # No replay here: the stop asked for stays asked (the pool would refuse), and what is
    # reported is what the replays so far gave.
    n = f"{prob.evaluations} evaluations, {prob.jacobians} Jacobians"
    if prob.last_jacobian_x() is not None:
        x = prob.last_jacobian_x()
        r = prob.fun(x)
        jac, where = prob.jac(x), "the last point with a Jacobian"
    elif watch.best_x is not None:
        x, r, jac = watch.best_x, watch.best_r, None
        where = "the best point evaluated, no Jacobian yet"
    else:
        x, jac, r, where = x0, None, None, "the starting point, nothing evaluated yet"
    return SimpleNamespace(
        x=x, fun=r, jac=jac, cost=0.5 * float(r @ r) if r is not None else math.nan,
        status=-1, message=f"interrupted after {n}: the best fit so far ({where})")


def _grid_start(prob, x0, lo, hi):
    """The best of ``x0`` and a 5 x 5 grid over (en2, mu), replayed in one batch."""
    xs = [x0]
    for e in np.linspace(max(lo[1], 0.1), min(hi[1], 0.9), _GRID):
        for m_ in np.linspace(max(lo[3], 0.1), min(hi[3], 1.1), _GRID):
            x = x0.copy()
            x[1], x[3] = e, m_
            xs.append(x)
    costs = [0.5 * float(np.sum(r ** 2)) for r in prob.evaluate(xs)]
    return xs[int(np.argmin(costs))]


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
    with _Replays(impacts, workers, stop) as pool:
        for cls, index, theta0, lo, hi in plans:
            if stop is not None and stop():
                skipped.append(cls)
                continue
            fits[cls] = _fit(pool, index, cls, theta0, lo, hi, noise,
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
    with _Replays(impacts, workers, stop) as pool:
        for i in range(k):
            if stop is not None and stop():
                break
            f = _fit(pool, [j for j in range(k) if j != i], fit.contact_class, theta0, lo, hi,
                     dict(fit.noise), False, max_nfev, progress)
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
