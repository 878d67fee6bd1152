"""Identification of the contact parameters from single-brick trajectories (paper Sect. 3.2).

The paper films single bricks falling on the substrate and fits the four parameters of the
contact law (k_n, e_n^2, k_t, mu*) by least squares between the measured trajectories and
simulated ones, several impacts together. :func:`calibrate` does the same with
:func:`engine.drop_test` as the simulator: every trajectory is replayed from its first sample's
state (position, orientation, velocity, angular velocity) on the plane ``y = 0``, sampled at the
measured times, and the weighted differences of position, orientation, velocity and angular
velocity over all samples of all trajectories are minimised (a grid over e_n^2 and mu*, then
:func:`scipy.optimize.minimize` (Nelder-Mead) on the four parameters, then a
:func:`scipy.optimize.least_squares` polish).

Standard errors come from the Gauss-Newton covariance at the optimum,
``s^2 (J^T J)^-1`` with ``s^2 = 2 cost / (m - 4)`` the residual variance, mapped from the fitted
variables (``log k_n``, ``e_n^2``, ``log k_t``, ``mu``) to the parameters by the delta method.
They assume independent residuals of equal variance after weighting, so they are a guide, not a
guarantee. As the paper notes, the stiffnesses barely change a trajectory: expect their
uncertainties to be large.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from flowpost import quaternion as quat

from .drop import drop_test, lowest_point_offset
from .shapes import brick
from .system import TABLE1_BRICK_SUBSTRATE

__all__ = ["CalibrationResult", "calibrate", "trajectory_residuals", "PARAMETERS",
           "DEFAULT_WEIGHTS"]

#: The identified parameters, in the order of the fitted vector.
PARAMETERS = ("kn", "en2", "kt", "mu")

#: Residual scales: 1 mm, 0.01 (quaternion components), 0.05 m/s and 2 rad/s. Each residual is
#: divided by its scale, so these are the errors that weigh the same.
DEFAULT_WEIGHTS = {"position": 1e-3, "orientation": 1e-2, "velocity": 0.05,
                   "angular_velocity": 2.0}

_DEFAULT_BOUNDS = {"kn": (1e3, 1e7), "en2": (0.01, 1.0), "kt": (1e2, 1e7), "mu": (0.0, 2.0)}
#: Points per axis of the starting grid over (en2, mu).
_GRID = 7
_FIELDS = ("position", "orientation", "velocity", "angular_velocity")


@dataclass(frozen=True)
class CalibrationResult:
    """Fitted contact parameters.

    Attributes
    ----------
    params : dict
        ``kn`` N/m, ``en2``, ``kt`` N/m, ``mu``.
    stderr : dict
        Standard errors of the same keys (``inf`` where the data do not constrain a parameter).
    cost : float
        Half the sum of squared weighted residuals at the optimum.
    n_residuals : int
    success : bool
    message : str
    """

    params: dict
    stderr: dict
    cost: float
    n_residuals: int
    success: bool
    message: str

    def __str__(self) -> str:
        units = {"kn": " N/m", "kt": " N/m", "en2": "", "mu": ""}
        rows = [f"{k:<4}= {self.params[k]:.5g} +/- {self.stderr[k]:.2g}{units[k]}"
                for k in PARAMETERS]
        return "\n".join(rows + [f"cost = {self.cost:.4g} ({self.n_residuals} residuals)"])


def _shape_of(ds):
    a = ds.attrs
    if "shape_outer_dimensions" in a:
        o = np.asarray(a["shape_outer_dimensions"], dtype=np.float64).ravel()
        return brick(length=float(o[0]), height=float(o[1]), width=float(o[2]),
                     sweep_radius=float(a.get("shape_sweep_radius", 0.001)),
                     density=float(a.get("shape_density", 1700.0)))
    return brick()


def _check(ds, k):
    for f in _FIELDS + ("time",):
        if f not in ds.variables:
            raise ValueError(f"trajectories[{k}] has no {f!r} variable; expected time, "
                             "position, orientation, velocity and angular_velocity (as "
                             "engine.drop_test returns)")
    t = np.asarray(ds["time"].values, dtype=np.float64)
    if t.ndim != 1 or len(t) < 3:
        raise ValueError(f"trajectories[{k}] has {t.size} samples; expected at least 3")
    steps = np.diff(t)
    if np.any(steps <= 0) or not np.allclose(steps, steps[0], rtol=1e-6):
        raise ValueError(f"trajectories[{k}] time is not evenly spaced and increasing")
    shapes = {"position": 3, "orientation": 4, "velocity": 3, "angular_velocity": 3}
    for f, m in shapes.items():
        v = np.asarray(ds[f].values)
        if v.shape != (len(t), m):
            raise ValueError(f"trajectories[{k}].{f} has shape {v.shape}; expected "
                             f"({len(t)}, {m})")
        if not np.all(np.isfinite(v)):
            raise ValueError(f"trajectories[{k}].{f} has non-finite values")
    return t


def _replay(ds, t, params, dt):
    """Simulate a trajectory from its first sample with the given parameters."""
    shape = _shape_of(ds)
    p0 = np.asarray(ds["position"].values[0], dtype=np.float64)
    q0 = quat.normalise(np.asarray(ds["orientation"].values[0], dtype=np.float64))
    v0 = np.asarray(ds["velocity"].values[0], dtype=np.float64)
    w0 = np.asarray(ds["angular_velocity"].values[0], dtype=np.float64)
    gap = p0[1] - lowest_point_offset(shape, q0)
    if gap < 0:
        raise ValueError(f"a trajectory starts {-gap:.3g} m inside the plane y = 0; expected "
                         "its first sample before the impact")
    interval = float(t[1] - t[0])
    sim = drop_test(shape=shape, height=gap, orientation=q0, velocity=v0,
                    angular_velocity=w0, contact=params, duration=float(t[-1] - t[0]), dt=dt,
                    output_interval=interval)
    out = {f: np.asarray(sim[f].values) for f in _FIELDS}
    # drop_test starts at x = z = 0; the plane is uniform, so shift to the measured start.
    out["position"] = out["position"] + np.array([p0[0], 0.0, p0[2]])
    n = min(len(t), len(sim["time"]))
    return {f: v[:n] for f, v in out.items()}, n


def trajectory_residuals(trajectories, params, dt=None, weights=None) -> np.ndarray:
    """Weighted differences between measured trajectories and their replays.

    Parameters
    ----------
    trajectories : sequence of xarray.Dataset
        As :func:`engine.drop_test` returns (``time``, ``position``, ``orientation``,
        ``velocity``, ``angular_velocity``).
    params : dict
        ``kn``, ``en2``, ``kt``, ``mu``.
    dt : float, s, optional
        Time step of the replays (default each trajectory's ``dt`` attribute, else 1e-5 s).
    weights : dict, optional
        Residual scales (default :data:`DEFAULT_WEIGHTS`).

    Returns
    -------
    (M,) ndarray of float
        All samples after the first, fields in the order position, orientation, velocity,
        angular velocity.
    """
    w = dict(DEFAULT_WEIGHTS, **(weights or {}))
    res = []
    for k, ds in enumerate(trajectories):
        t = _check(ds, k)
        step = float(ds.attrs.get("dt", 1e-5)) if dt is None else float(dt)
        sim, n = _replay(ds, t, params, step)
        for f in _FIELDS:
            meas = np.asarray(ds[f].values[1:n], dtype=np.float64)
            s = sim[f][1:n]
            if f == "orientation":
                # q and -q are one rotation: compare with the sign that matches.
                sign = np.where(np.sum(meas * s, axis=1) < 0, -1.0, 1.0)
                s = s * sign[:, None]
            res.append(((s - meas) / w[f]).ravel())
    return np.concatenate(res)


def _to_x(p):
    return np.array([math.log(p["kn"]), p["en2"], math.log(p["kt"]), p["mu"]])


def _from_x(x):
    return {"kn": float(math.exp(x[0])), "en2": float(x[1]), "kt": float(math.exp(x[2])),
            "mu": float(x[3])}


def calibrate(trajectories, initial=None, bounds=None, dt=None, weights=None,
              max_nfev: int = 250) -> CalibrationResult:
    """Fit kn, en2, kt and mu to several single-brick trajectories at once.

    Parameters
    ----------
    trajectories : sequence of xarray.Dataset
        Measured (or :func:`engine.drop_test`) trajectories of one brick falling on the plane
        ``y = 0``: ``time`` (T,) s evenly spaced, ``position`` (T, 3) m, ``orientation`` (T, 4)
        (w, x, y, z), ``velocity`` (T, 3) m/s, ``angular_velocity`` (T, 3) rad/s (lab). The
        first sample must be before the impact. Attributes ``shape_outer_dimensions``,
        ``shape_sweep_radius``, ``shape_density`` give the brick (default the paper's brick).
    initial : dict, optional
        Starting parameters (default Table 1 brick-substrate).
    bounds : dict, optional
        ``{name: (low, high)}`` for any of the four parameters.
    dt : float, s, optional
        Time step of the replays (default each trajectory's ``dt`` attribute, else 1e-5 s).
    weights : dict, optional
        Residual scales, see :data:`DEFAULT_WEIGHTS`.
    max_nfev : int
        Most evaluations of the Nelder-Mead stage (each replays every trajectory); the grid
        adds 49 and the polish about 50.

    Returns
    -------
    CalibrationResult

    Examples
    --------
    >>> import engine
    >>> true = {"kn": 1e5, "en2": 0.5, "kt": 4e4, "mu": 0.4}
    >>> ds = engine.drop_test(height=0.002, velocity=(0.5, -1.0, 0.0), contact=true,
    ...                       duration=0.01, dt=2e-5, output_interval=1e-3)
    >>> fit = calibrate([ds], initial={"kn": 1e5, "en2": 0.4, "kt": 4e4, "mu": 0.4},
    ...                 max_nfev=60)
    >>> abs(fit.params["en2"] - 0.5) < 0.05
    True
    """
    trajectories = list(trajectories)
    if not trajectories:
        raise ValueError("trajectories is empty; expected at least one trajectory")
    for k, ds in enumerate(trajectories):
        _check(ds, k)
    p0 = dict(TABLE1_BRICK_SUBSTRATE.as_dict(), **(initial or {}))
    b = dict(_DEFAULT_BOUNDS, **(bounds or {}))
    for name in list(p0) + list(b):
        if name not in PARAMETERS:
            raise ValueError(f"{name!r} is not a contact parameter; expected one of "
                             f"{', '.join(PARAMETERS)}")
    for name in PARAMETERS:
        lo, hi = b[name]
        if not lo < hi:
            raise ValueError(f"bounds[{name!r}] is {(lo, hi)}; expected low < high")
        if not lo <= p0[name] <= hi:
            raise ValueError(f"initial {name} is {p0[name]}; expected within its bounds "
                             f"{(lo, hi)}")
        if name in ("kn", "kt") and lo <= 0:
            raise ValueError(f"bounds[{name!r}] low is {lo}; expected a positive stiffness")
    lo = np.array([math.log(b["kn"][0]), b["en2"][0], math.log(b["kt"][0]), b["mu"][0]])
    hi = np.array([math.log(b["kn"][1]), b["en2"][1], math.log(b["kt"][1]), b["mu"][1]])

    import numba

    def fun(x):
        return trajectory_residuals(trajectories, _from_x(x), dt=dt, weights=weights)

    # One brick: threads only add synchronisation (and on a busy machine each parallel region
    # waits for time slices), so the replays run on one thread.
    threads = numba.get_num_threads()
    numba.set_num_threads(1)
    try:
        sol = _fit(fun, _to_x(p0), lo, hi, max_nfev)
    finally:
        numba.set_num_threads(threads)
    return _result(sol)


def _fit(fun, x0, lo, hi, max_nfev):
    """Grid, Nelder-Mead, least-squares polish; returns the least-squares solution.

    A trajectory depends on the parameters through the timing of rebounds and sliding, so the
    residuals are far from linear: Gauss-Newton steps from a distant start stall (the linear
    model mispredicts), while the cost itself is well behaved. Hence a coarse grid over the
    two dissipation parameters (stiffnesses at their initial values), Nelder-Mead on all four
    from the best grid point, and a least-squares polish whose Jacobian gives the covariance.
    """
    from scipy.optimize import least_squares, minimize

    def cost(x):
        if np.any(x < lo) or np.any(x > hi):
            return math.inf
        return 0.5 * float(np.sum(fun(x) ** 2))

    best_x, best_c = x0, cost(x0)
    for e in np.linspace(max(lo[1], 0.05), min(hi[1], 0.95), _GRID):
        for m_ in np.linspace(max(lo[3], 0.05), min(hi[3], 1.25), _GRID):
            x = x0.copy()
            x[1], x[3] = e, m_
            c = cost(x)
            if c < best_c:
                best_x, best_c = x, c
    simplex = [best_x] + [np.clip(best_x + d, lo, hi) for d in np.diag([0.2, 0.05, 0.2, 0.05])]
    nm = minimize(cost, best_x, method="Nelder-Mead",
                  options={"initial_simplex": np.array(simplex), "xatol": 1e-4, "fatol": 1e-2,
                           "maxfev": max_nfev})
    start = nm.x if nm.fun <= best_c else best_x
    return least_squares(fun, np.clip(start, lo, hi), bounds=(lo, hi), diff_step=1e-2,
                         max_nfev=10, method="trf")


def _result(sol) -> CalibrationResult:
    params = _from_x(sol.x)
    m = len(sol.fun)
    jac = sol.jac
    stderr = dict.fromkeys(PARAMETERS, math.inf)
    if m > len(PARAMETERS):
        s2 = 2.0 * sol.cost / (m - len(PARAMETERS))
        try:
            cov = s2 * np.linalg.inv(jac.T @ jac)
            sx = np.sqrt(np.clip(np.diag(cov), 0.0, None))
            # Delta method: d(exp(u)) = exp(u) du for the log-stiffnesses.
            stderr = {"kn": float(params["kn"] * sx[0]), "en2": float(sx[1]),
                      "kt": float(params["kt"] * sx[2]), "mu": float(sx[3])}
        except np.linalg.LinAlgError:
            pass
    return CalibrationResult(params=params, stderr=stderr, cost=float(sol.cost),
                             n_residuals=m, success=bool(sol.success), message=str(sol.message))
