"""The joint least-squares problem of one contact class: the likelihood of its impacts' poses.

The unknowns are the four contact variables (log kn, en2, log kt, mu) and each trajectory's
twelve nuisance parameters of its initial state; the residuals are the whitened ones of
:mod:`flowpost.engine.studies.impact_replay`, their Jacobian by forward differences (the two
shifts along a plane obstacle analytic). The replays run on a
:class:`~flowpost.engine.studies.replay_pool.ReplayPool`.
"""

from __future__ import annotations

import numpy as np

from .impact_replay import N_STATE, whiten

__all__ = ["ImpactProblem"]

#: Forward-difference steps: fitted contact variables (log kn, en2, log kt, mu), then the
#: nuisance state (position m, rotation rad, velocity m/s, angular velocity rad/s).
_THETA_STEP = np.array([0.02, 0.004, 0.02, 0.004])
_STATE_STEP = np.repeat([5e-5, 5e-4, 5e-3, 5e-2], 3)


class ImpactProblem:
    """The joint least-squares problem of one contact class: x = (theta, states...).

    The replays behind the last few evaluations and the last Jacobian are kept unwhitened, so
    that a new ``sigma`` (:meth:`set_sigma`) or a second call at the same x costs no replay.

    Parameters
    ----------
    pool : flowpost.engine.studies.replay_pool.ReplayPool
    index : sequence of int
        The impacts of this problem: indices into ``pool.impacts``.
    sigma : dict
        ``position`` m, ``orientation`` rad.
    lo, hi : (4,) ndarray
        Bounds of theta.
    on_evaluation : callable, optional
        Called with ``("evaluation" or "jacobian", x, whitened residuals)`` after each new
        one.
    """

    _KEEP = 4

    def __init__(self, pool, index, sigma, lo, hi, on_evaluation=None):
        self.pool = pool
        self.index = [int(i) for i in index]
        self.impacts = [pool.impacts[i] for i in self.index]
        self.sigma = dict(sigma)
        self.lo, self.hi = lo, hi
        self.on_evaluation = on_evaluation
        self.sizes = [6 * len(i.frames) for i in self.impacts]
        self.offsets = np.concatenate([[0], np.cumsum(self.sizes)])
        self.evaluations = 0
        self.jacobians = 0
        self._raw = {}                  # x bytes -> list of misfits, the last _KEEP x
        self._jac = (None, None, None)  # x bytes, base misfits, [(k, column, step, misfit)]

    def set_sigma(self, sigma):
        self.sigma = dict(sigma)

    def split(self, x):
        return x[:4], [x[4 + N_STATE * k:4 + N_STATE * (k + 1)]
                       for k in range(len(self.impacts))]

    def _whitened(self, raws):
        return np.concatenate([whiten(raw, len(imp.frames), self.sigma)
                               for imp, raw in zip(self.impacts, raws, strict=True)])

    def _keep(self, key, raws):
        self._raw[key] = raws
        while len(self._raw) > self._KEEP:
            self._raw.pop(next(iter(self._raw)))

    def _cached(self, key):
        if key in self._raw:
            return self._raw[key]
        return self._jac[1] if self._jac[0] == key else None

    def evaluate(self, xs) -> list:
        """Whitened residuals at each of several x, their replays in one batch (the pool runs
        them in parallel)."""
        xs = [np.asarray(x, dtype=np.float64) for x in xs]
        keys = [x.tobytes() for x in xs]
        todo = [j for j, key in enumerate(keys) if self._cached(key) is None]
        tasks = []
        for j in todo:
            theta, states = self.split(xs[j])
            tasks += [(i, theta, s) for i, s in zip(self.index, states, strict=True)]
        raws = self.pool.run(tasks)
        n = len(self.impacts)
        new = {keys[j]: raws[c * n:(c + 1) * n] for c, j in enumerate(todo)}
        result = []
        for x, key in zip(xs, keys, strict=True):
            r = self._whitened(new[key] if key in new else self._cached(key))
            if key in new:
                self.evaluations += 1
                if self.on_evaluation is not None:
                    self.on_evaluation("evaluation", x, r)
            result.append(r)
        for key, raws_x in new.items():
            self._keep(key, raws_x)
        return result

    def fun(self, x):
        return self.evaluate([x])[0]

    def last_jacobian_x(self):
        """The x of the last Jacobian, or None."""
        return None if self._jac[0] is None else np.frombuffer(self._jac[0]).copy()

    def jac(self, x):
        x = np.asarray(x, dtype=np.float64)
        key = x.tobytes()
        theta, states = self.split(x)
        if self._jac[0] != key:
            tasks, columns = [], []
            cached = self._cached(key)
            base = [] if cached is not None else [(i, theta, s) for i, s in
                                                  zip(self.index, states, strict=True)]
            for k, (i, s) in enumerate(zip(self.index, states, strict=True)):
                for j in range(4):
                    h = _THETA_STEP[j] if theta[j] + _THETA_STEP[j] <= self.hi[j] \
                        else -_THETA_STEP[j]
                    th = theta.copy()
                    th[j] += h
                    tasks.append((i, th, s))
                    columns.append((k, j, h))
                for j in range(N_STATE):
                    if self.impacts[k].target is None and j in (0, 2):
                        continue      # analytic below
                    st = s.copy()
                    st[j] += _STATE_STEP[j]
                    tasks.append((i, theta, st))
                    columns.append((k, 4 + N_STATE * k + j, _STATE_STEP[j]))
            raws = self.pool.run(base + tasks)
            if cached is None:
                cached = raws[:len(base)]
                self._keep(key, cached)
                self.evaluations += 1
            self._jac = (key, cached, [c + (raw,) for c, raw in
                                       zip(columns, raws[len(base):], strict=True)])
            self.jacobians += 1
            fresh = True
        else:
            fresh = False
        base = self._whitened(self._jac[1])
        jac = np.zeros((len(base), len(x)))
        for k, imp in enumerate(self.impacts):
            if imp.target is None:
                # The plane is uniform in x and z: a shift moves the whole trajectory.
                n = len(imp.frames)
                for j in (0, 2):
                    block = np.zeros((n, 3))
                    block[:, j] = 1.0 / self.sigma["position"]
                    jac[self.offsets[k]:self.offsets[k + 1], 4 + N_STATE * k + j] = \
                        np.concatenate([block.ravel(), np.zeros(3 * n)])
        for k, col, h, raw in self._jac[2]:
            rows = slice(self.offsets[k], self.offsets[k + 1])
            jac[rows, col] = (whiten(raw, len(self.impacts[k].frames), self.sigma)
                              - base[rows]) / h
        if fresh and self.on_evaluation is not None:
            self.on_evaluation("jacobian", x, base)
        return jac

    def field_rss(self, r):
        """Sums of squared *unwhitened* residuals and counts: position, orientation."""
        rp = ro = 0.0
        mp = mo = 0
        for k in range(len(self.impacts)):
            blk = r[self.offsets[k]:self.offsets[k + 1]]
            half = len(blk) // 2
            rp += float(np.sum(blk[:half] ** 2)) * self.sigma["position"] ** 2
            ro += float(np.sum(blk[half:] ** 2)) * self.sigma["orientation"] ** 2
            mp += half
            mo += half
        return rp, mp, ro, mo
