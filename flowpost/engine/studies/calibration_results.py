"""What a calibration gives: the identified parameters of a contact class with their
uncertainty (:class:`ContactFit`), both classes of Table 1 (:class:`Calibration`), and where a
fit stands while it runs (:class:`FitProgress`).

:func:`summarise` turns a solved least-squares problem into a :class:`ContactFit` (the
covariance, the 95 % intervals and the identification rule of
:mod:`flowpost.engine.studies.calibrate`, "Uncertainty"); the fit itself is
:mod:`flowpost.engine.studies.calibration_fit`'s.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from .impact_replay import params_of

__all__ = ["ContactFit", "Calibration", "FitProgress", "summarise", "PARAMETERS"]

#: The identified parameters, in the order of the fitted vector.
PARAMETERS = ("kn", "en2", "kt", "mu")
_Z95 = 1.959963984540054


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
        False where the data cannot pin the parameter (:mod:`flowpost.engine.studies.calibrate`,
        "Uncertainty").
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
    """Where a fit stands: what :func:`~flowpost.engine.studies.calibrate.fit_impacts` gives its
    ``progress`` as each replay ends.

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


def summarise(cls, prob, sol, estimated, interrupted=False, replays=0):
    """The :class:`ContactFit` of a solved problem ``prob`` at ``sol`` (``x``, ``jac``, ``cost``,
    ``status``, ``message``): the covariance of the contact variables from ``(J^T J)^-1``, the
    95 % intervals and whether each parameter is identified."""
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
