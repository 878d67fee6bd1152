"""The fit of one contact class to checked impacts: the candidate starting states, the grid
search over (en2, mu), the least-squares rounds with the noise re-estimated between them, and
the best fit so far when ``stop`` ends it (:mod:`flowpost.engine.studies.calibrate`,
"Stopping").

:func:`fit_class` is what :func:`~flowpost.engine.studies.calibrate.fit_impacts`,
:func:`~flowpost.engine.studies.calibrate.calibrate` and
:func:`~flowpost.engine.studies.calibrate.jackknife` run on their :class:`FitReplays`; its
result is a :class:`~flowpost.engine.studies.calibration_results.ContactFit`.
"""

from __future__ import annotations

import logging
import math

import numpy as np

from flowpost.core import quaternion as quat
from flowpost.io.schema import GRAVITY_VECTOR

from .calibration_results import FitProgress, summarise
from .impact_problem import ImpactProblem
from .impact_replay import N_STATE, SIGMA0, rotvec, whiten
from .replay_pool import Interrupted, ReplayPool

__all__ = ["FitReplays", "fit_class"]

log = logging.getLogger(__name__)

#: Points per axis of the starting grid over (en2, mu).
_GRID = 5
#: Relative change of the cost that ends a least-squares round: a replay is smooth only to
#: about 0.01 of the cost (the contact steps), and a parameter's standard error moves it 0.5.
_FTOL = 1e-4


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
        p = s[0:3] + np.outer(t, s[6:9]) + 0.5 * np.outer(t ** 2, GRAVITY_VECTOR)
        rss_p += float(np.sum((imp.position[:n] - p) ** 2))
        rel = rotvec(np.array([quat.multiply(q, quat.conjugate(imp.q_ref))
                                for q in imp.orientation[:n]]))
        rss_o += float(np.sum((rel - (s[3:6] + np.outer(t, s[9:12]))) ** 2))
        dof += 3 * (n - 2)
    if dof < 6:
        return None
    return {"position": max(math.sqrt(rss_p / dof), 1e-7),
            "orientation": max(math.sqrt(rss_o / dof), 1e-6)}


class FitReplays(ReplayPool):
    """A :class:`~flowpost.engine.studies.replay_pool.ReplayPool` whose replays, in this
    process, run on one Numba thread (one brick: a parallel launch costs far more than its
    work, 30 ms against 1 ms to set a System up), and whose ``on_replay`` passes to the fit of
    the moment."""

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


def fit_class(pool, index, contact_class, theta0, lo, hi, noise, search, max_nfev,
              progress=None):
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
        # Candidate starting states (flowpost.engine.studies.impact_replay, "What is fitted"): the one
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
    return summarise(contact_class, prob, sol, noise is None, interrupted,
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
