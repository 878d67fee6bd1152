"""The replay of a filmed impact and the likelihood of its poses (paper Sect. 3.2): what
:mod:`flowpost.engine.studies.calibrate` fits.

This module reads a trajectory (:func:`read_impact`: its poses, frame grid, obstacle and
candidate starting states), replays it (:func:`misfit`) and whitens its residuals
(:func:`whiten`, :func:`cost`). The replays run in worker processes through
:mod:`flowpost.engine.studies.replay_pool`; the joint least-squares problem of a contact class
over them is :mod:`flowpost.engine.studies.impact_problem`.

What is fitted
    The data of a trajectory are the poses a camera system measures: positions and
    orientations (or 3-D marker points, turned into poses by :func:`poses_from_markers`) at
    time stamps on a frame grid. Velocities and angular velocities, where a file has them,
    are not data: a lab obtains them by differentiating the poses, so they carry no
    independent information and their errors are correlated with the poses'. Their first
    row is one of the candidate starting states below, and so are a synthetic trajectory's
    ``initial_*`` attributes (:func:`flowpost.engine.drop_test` writes them).

    Every trajectory is replayed (:func:`flowpost.engine.studies.drop_test.impact_system`)
    from an initial state at its first time stamp that is **estimated with the contact
    parameters**: twelve nuisance parameters per trajectory (position, a small rotation of the
    orientation, velocity and angular velocity). Taking the initial state from the first
    noisy sample, as this module once did, biases the fit: a 0.2 mm error of the starting
    height moves the impact by a tenth of a millisecond, and the parameters absorb it (e_n^2
    came out 7 to 30 standard errors away from the truth, seed to seed; with an exact first
    sample the same fit was unbiased). A free-flight fit of the frames before the impact (ballistic position,
    constant angular velocity) gives the default starting values; the candidate whose replay
    fits best at the starting parameters is kept. With only 2-3 flight frames the free
    flight is too rough (0.1 m/s, 1 rad/s) for the fit to recover from.

The replay's time step in contact
    The switch from loading to unloading of eq. 1 happens at a whole step, and the force
    drops there from k_n h to e_n^2 k_n h: the step on which it falls moves the rebound
    velocity by up to about ``(1 - e_n^2) omega dt / (1 + e_n)`` (omega = sqrt(k_n / m)),
    1 % for Table 1's bricks at dt = 1e-5 s. So a replay at 1e-5 s is a sawtooth function of
    its initial state with a period of v dt (15 um in height at 1.5 m/s) and an amplitude of
    0.2-0.35 mm rms over a 30-frame trajectory, as large as a camera's noise: a fit stalls in
    one of its teeth (the cost at the optimum found came out 9 to 13 times the cost at the
    truth, for four impacts at 0.2 mm and two at 0.5 mm), and data made at the replay's own
    step put the truth at the one point where the replay matches them exactly.

    Frames in which the brick may touch its obstacle are therefore replayed with
    ``contact_dt`` (the parts of such a frame farther away than the brick can travel within
    them keep ``dt``). The sawtooth shrinks with the step: for 28-frame impacts at 0.2 mm
    noise the cost at the truth jumps by 0.5-4 from one micrometre of initial height to the
    next at 1e-6 s, by 0.5-2 at 5e-7 s and by 0.1-0.2 at 2.5e-7 s (data made at 1e-7 s).
    A fit stops where a step gains less than the jitter, and one standard error is worth
    0.5 of cost: at 1e-6 s a leave-one-impact-out refit of examples/calibration stopped
    after moving e_n^2 by 1e-5, where its Gauss-Newton step was 0.006 for a predicted gain
    of 1.8 (the jackknife spreads came out 3 to 9 times below the standard errors). Hence
    the default :data:`CONTACT_DT` = 2.5e-7 s; a replay of a 30-frame impact then costs
    0.08-0.2 s of one core, most of it in the 5,000-18,000 steps near the obstacle (the
    engine takes about 8 us a step for one brick; bench/calibrate_bench.py). The jitter in
    units of the noise goes as ``contact_dt / sigma``: 1e-6 s serves 1 mm of noise as
    2.5e-7 s serves 0.2 mm.

    A flat landing (a face, or a long edge, parallel to the obstacle) stays a knife edge at
    any step: which corner meets the obstacle first decides how the brick tips; such an
    impact is a poor calibration experiment.

The replay's time step in free flight
    Away from the obstacle the brick flies under gravity, which velocity Verlet integrates
    exactly, and spins freely, which a step of 1e-5 s integrates to far below a camera's
    noise; so the free-flight step :data:`DEFAULT_DT` = 1e-5 s is a default of the replay,
    not of the data. A synthetic trajectory's ``dt`` attribute (the step
    :func:`flowpost.engine.drop_test` made it with) is not used: for data made at 1e-7 s,
    finer than the replay, it made every replay step at 1e-7 s, 100 times more steps in
    flight and 2.5 times more in contact (about 2 s a replay instead of 0.13 s), and it
    replayed such data at their own step, the very match the fine data are there to avoid.

Replays in parallel
    Every replay is independent: a Jacobian is 14 replays per impact (16 for brick-brick),
    the starting grid 25 per impact. :class:`~flowpost.engine.studies.replay_pool.ReplayPool`
    runs each batch on worker processes (``spawn``, one Numba thread each, about 3 s of one
    core to start), whose numbers are those of this process, bit for bit.

The cost is the Gaussian likelihood of the measurement noise
    Residuals are position differences divided by the position noise sigma_p (m) and rotation
    differences (the rotation vector of ``q_measured q_simulated^-1``, rad) divided by the
    orientation noise sigma_o. Unless given, the two sigmas are estimated from the residuals
    at the optimum (pooled per contact class; the fit is redone when they change by more than
    10 %), so the reduced chi-square is one by construction.
"""

from __future__ import annotations

import logging
import math
from dataclasses import dataclass, field

import numpy as np

from flowpost.core import quaternion as quat
from flowpost.engine.dem.shapes import brick
from flowpost.io.schema import GRAVITY_VECTOR

from .drop_test import FixedBrick, impact_system, lowest_point_offset

__all__ = ["poses_from_markers", "trajectory_residuals", "Impact", "read_impact", "rotvec",
           "params_of", "theta_of", "misfit", "cost", "CONTACT_DT", "DEFAULT_DT", "N_STATE",
           "SIGMA0", "whiten"]

log = logging.getLogger(__name__)

#: Nuisance parameters per trajectory: its initial position, rotation, velocity, angular velocity.
N_STATE = 12
#: Starting sigmas when the flight before the impact is too short to estimate them, m and rad.
SIGMA0 = {"position": 1e-3, "orientation": 1e-2}
#: Default replay step near the obstacle, s (see the module notes).
CONTACT_DT = 2.5e-7
#: Default replay step in free flight, s (see the module notes).
DEFAULT_DT = 1e-5
_GRAVITY = np.array(GRAVITY_VECTOR)        # m/s^2, the shared layer's (flowpost.io.schema)
#: A frame is "before the impact" while the brick is this far, m, from its obstacle.
_FLIGHT_GAP = 1e-3
#: Replay: a frame (or one of the _CHUNKS parts of a frame near the obstacle) is stepped
#: finely when the brick could close its gap less this margin, m, within it.
_NEAR_MARGIN = 1e-4
_CHUNKS = 10
_G = float(np.linalg.norm(_GRAVITY))


# -- data -------------------------------------------------------------------------------------

def poses_from_markers(markers, body_points):
    """Rigid poses from 3-D marker points (Kabsch / orthogonal Procrustes, frame by frame).

    Parameters
    ----------
    markers : (T, K, 3) array_like of float, m
        Lab positions of K >= 3 non-collinear markers at T frames.
    body_points : (K, 3) array_like of float, m
        The markers in the body frame (about the centre of mass, the brick's principal axes).

    Returns
    -------
    position : (T, 3) ndarray of float, m
    orientation : (T, 4) ndarray of float
        Unit quaternions (w, x, y, z), body -> lab, sign-continuous along T.

    Examples
    --------
    >>> b = np.array([[0.01, 0, 0], [0, 0.004, 0], [0, 0, 0.007], [-0.01, 0, 0]])
    >>> q = quat.from_axis_angle([0, 0, 1], 0.3)
    >>> m = (quat.rotate(q, b) + [1.0, 2.0, 3.0])[None]
    >>> p, o = poses_from_markers(m, b)
    >>> np.allclose(p, [[1, 2, 3]]), np.allclose(o, [q])
    (True, True)
    """
    m = np.asarray(markers, dtype=np.float64)
    b = np.asarray(body_points, dtype=np.float64)
    if m.ndim != 3 or m.shape[2] != 3 or m.shape[1] < 3:
        raise ValueError(f"markers has shape {m.shape}; expected (T, K, 3) with K >= 3")
    if b.shape != m.shape[1:]:
        raise ValueError(f"body_points has shape {b.shape}; expected {m.shape[1:]} (one "
                         "body-frame point per marker)")
    bc = b - b.mean(axis=0)
    if np.linalg.matrix_rank(bc, tol=1e-9) < 2:
        raise ValueError("body_points are collinear; expected at least 3 non-collinear markers")
    mc = m.mean(axis=1)
    h = np.einsum("ki,tkj->tij", bc, m - mc[:, None])
    u, _, vt = np.linalg.svd(h)
    d = np.sign(np.linalg.det(np.einsum("tij,tjk->tik", u, vt)))
    u[:, :, 2] *= d[:, None]
    rot = np.einsum("tij,tjk->tki", u, vt)
    q = np.array([quat.from_matrix(r) for r in rot])
    position = mc - np.einsum("tij,j->ti", rot, b.mean(axis=0))
    return position, _sign_continuous(q)


def _sign_continuous(q):
    q = np.array(q, dtype=np.float64)
    for i in range(1, len(q)):
        if np.dot(q[i], q[i - 1]) < 0:
            q[i] = -q[i]
    return q


def rotvec(q):
    """(n, 4) unit quaternions -> (n, 3) rotation vectors, rad (the shorter rotation)."""
    q = np.where(q[:, :1] < 0, -q, q)
    s = np.linalg.norm(q[:, 1:], axis=1)
    angle = 2.0 * np.arctan2(s, q[:, 0])
    scale = np.where(s > 1e-12, angle / np.where(s > 1e-12, s, 1.0), 2.0)
    return q[:, 1:] * scale[:, None]


def _from_rotvec(r):
    a = float(np.linalg.norm(r))
    if a < 1e-15:
        return np.array([1.0, 0.0, 0.0, 0.0])
    return quat.from_axis_angle(r / a, a)


@dataclass
class Impact:
    """One trajectory, checked: frames on a grid, poses, the obstacle, the starting state."""

    frames: np.ndarray          # (T,) int, frame index from the first sample
    interval: float             # s, frame grid
    position: np.ndarray        # (T, 3) m
    orientation: np.ndarray     # (T, 4)
    shape: object
    target: FixedBrick | None
    dt: float                   # s, replay step in free flight, per steps to a frame
    per: int
    ratio: int                  # steps of dt / ratio in a part that may hold a contact
    chunks: int                 # parts of a frame near the obstacle, each looked at alone
    radius: float               # m, centre of mass to the farthest point of the brick
    q_ref: np.ndarray = field(default=None)
    state0: np.ndarray = field(default=None)
    starts: list = field(default=None)
    flight: int = 0


def _attr_shape(a, prefix):
    key = f"{prefix}outer_dimensions"
    if key not in a:
        return brick()
    o = np.asarray(a[key], dtype=np.float64).ravel()
    return brick(length=float(o[0]), height=float(o[1]), width=float(o[2]),
                 sweep_radius=float(a.get(f"{prefix}sweep_radius", 0.001)),
                 density=float(a.get(f"{prefix}density", a.get("shape_density", 1700.0))))


def read_impact(ds, k, name, contact_class, dt, contact_dt=None):
    where = f"{name}[{k}]"
    if "time" not in ds.variables:
        raise ValueError(f"{where} has no 'time' variable; expected time stamps, s")
    t = np.asarray(ds["time"].values, dtype=np.float64)
    if t.ndim != 1 or len(t) < 5:
        raise ValueError(f"{where} has {t.size} time stamps; expected at least 5")
    steps = np.diff(t)
    if np.any(steps <= 0):
        raise ValueError(f"{where} time is not increasing")
    interval = float(np.min(steps))
    frames = np.rint((t - t[0]) / interval).astype(np.int64)
    if np.max(np.abs(t - t[0] - frames * interval)) > 0.01 * interval:
        raise ValueError(f"{where} time stamps are not on a frame grid (the smallest step "
                         f"{interval:.6g} s; missing frames are fine, uneven ones are not)")
    if "position" in ds.variables and "orientation" in ds.variables:
        pos = np.asarray(ds["position"].values, dtype=np.float64)
        q = np.asarray(ds["orientation"].values, dtype=np.float64)
        if pos.shape != (len(t), 3):
            raise ValueError(f"{where}.position has shape {pos.shape}; expected ({len(t)}, 3)")
        if q.shape != (len(t), 4):
            raise ValueError(f"{where}.orientation has shape {q.shape}; expected "
                             f"({len(t)}, 4) quaternions (w, x, y, z)")
        norm = np.linalg.norm(q, axis=1)
        if not np.all(norm > 0):
            raise ValueError(f"{where}.orientation has zero quaternions")
        q = _sign_continuous(q / norm[:, None])
    elif "markers" in ds.variables and "marker_body" in ds.variables:
        pos, q = poses_from_markers(ds["markers"].values, ds["marker_body"].values)
    else:
        raise ValueError(f"{where} has neither position + orientation nor markers + "
                         "marker_body; expected the poses of the brick or its marker points")
    if not (np.all(np.isfinite(pos)) and np.all(np.isfinite(q))):
        raise ValueError(f"{where} has non-finite positions or orientations")
    a = ds.attrs
    if contact_class == "brick_brick":
        if "target_position" not in a:
            raise ValueError(f"{where} has no target_position attribute; a brick-brick impact "
                             "needs the pose of the fixed brick (target_position, "
                             "target_orientation)")
        target = FixedBrick(np.asarray(a["target_position"], dtype=np.float64).ravel(),
                            np.asarray(a.get("target_orientation", (1, 0, 0, 0)),
                                       dtype=np.float64).ravel(),
                            _attr_shape(a, "target_"))
    else:
        target = None
    # Not the trajectory's own dt attribute (the step a synthetic one was made with): see the
    # module notes, "The replay's time step in free flight".
    step = DEFAULT_DT if dt is None else float(dt)
    if not step > 0:
        raise ValueError(f"dt is {step}; expected a positive time step, s")
    contact_dt = CONTACT_DT if contact_dt is None else float(contact_dt)
    if not contact_dt > 0:
        raise ValueError(f"contact_dt is {contact_dt}; expected a positive time step, s")
    per = max(1, int(math.ceil(interval / step - 1e-9)))
    fine = max(1, int(math.ceil(interval / per / contact_dt - 1e-9)))
    shape = _attr_shape(a, "shape_")
    imp = Impact(frames, interval, pos, q, shape, target, interval / per, per, fine,
                  max(c for c in range(1, _CHUNKS + 1) if per % c == 0),
                  float(np.linalg.norm(shape.half_extents)) + shape.sweep_radius)
    _starting_state(imp, where)
    imp.starts = [imp.state0]
    if "velocity" in ds.variables and "angular_velocity" in ds.variables:
        v0 = np.asarray(ds["velocity"].values, dtype=np.float64)
        w0 = np.asarray(ds["angular_velocity"].values, dtype=np.float64)
        if v0.shape == (len(t), 3) and w0.shape == (len(t), 3) \
                and np.all(np.isfinite(v0[0])) and np.all(np.isfinite(w0[0])):
            imp.starts.append(np.concatenate([imp.state0[:6], v0[0], w0[0]]))
    names = ("initial_position", "initial_orientation", "initial_velocity",
             "initial_angular_velocity")
    if all(n in a for n in names):
        x0, q0, v0, w0 = (np.asarray(a[n], dtype=np.float64).ravel() for n in names)
        if (x0.size, q0.size, v0.size, w0.size) == (3, 4, 3, 3) and np.linalg.norm(q0) > 0:
            rel = quat.multiply(q0 / np.linalg.norm(q0), quat.conjugate(imp.q_ref))
            imp.starts.append(np.concatenate([x0, rotvec(rel[None])[0], v0, w0]))
    return imp


def _gap(imp, pos, q):
    """A lower bound of the distance from the brick to its obstacle, m (separating axes of
    the obstacle's faces)."""
    if imp.target is None:
        return pos[1] - lowest_point_offset(imp.shape, q)
    tgt = imp.target
    axes = quat.to_matrix(tgt.orientation)
    reach_t = tgt.shape.half_extents + tgt.shape.sweep_radius
    r = quat.to_matrix(q)
    best = -math.inf
    for i in range(3):
        n = axes[:, i]
        own = float(np.abs(r.T @ n) @ imp.shape.half_extents + imp.shape.sweep_radius)
        best = max(best, abs(float(n @ (pos - tgt.position))) - own - reach_t[i])
    return best


def _starting_state(imp, where):
    """Free flight of the frames before the impact: ballistic position, constant spin."""
    n = 0
    while n < len(imp.frames) and _gap(imp, imp.position[n], imp.orientation[n]) > _FLIGHT_GAP:
        n += 1
    if n < 2:
        raise ValueError(f"{where} has {n} frame(s) more than {_FLIGHT_GAP * 1e3:g} mm from "
                         "the obstacle before the impact; expected at least 2 (start the "
                         "trajectory earlier)")
    t = imp.frames[:n] * imp.interval
    a = np.column_stack([np.ones(n), t])
    rhs = imp.position[:n] - 0.5 * np.outer(t ** 2, _GRAVITY)
    coef = np.linalg.lstsq(a, rhs, rcond=None)[0]
    q_ref = imp.orientation[0]
    rel = rotvec(np.array([quat.multiply(q, quat.conjugate(q_ref))
                            for q in imp.orientation[:n]]))
    rc = np.linalg.lstsq(a, rel, rcond=None)[0]
    imp.q_ref = q_ref
    imp.state0 = np.concatenate([coef[0], rc[0], coef[1], rc[1]])
    imp.flight = n


# -- replay and residuals ---------------------------------------------------------------------

def params_of(theta):
    return {"kn": float(math.exp(theta[0])), "en2": float(theta[1]),
            "kt": float(math.exp(theta[2])), "mu": float(theta[3])}


def theta_of(p):
    return np.array([math.log(p["kn"]), p["en2"], math.log(p["kt"]), p["mu"]])


def _near(imp, system, span):
    """Whether the brick may touch its obstacle within ``span`` s of free flight."""
    v = float(np.linalg.norm(system.vel[0]))
    w = float(np.linalg.norm(system.omg[0]))
    reach = (v + w * imp.radius) * span + 0.5 * _G * span * span + _NEAR_MARGIN
    return _gap(imp, system.pos[0], system.quat[0]) < reach


def _replay(imp, theta, state):
    """Positions (T, 3) and orientations (T, 4) at the measured frames, or None if unstable.

    A frame in which the brick may touch its obstacle is advanced in ``imp.chunks`` parts,
    and a part in which it may touch is stepped ``imp.ratio`` times finer than ``imp.dt`` (see
    the module notes). The System ends each ``advance`` with its velocities synchronised, so
    the step may change between calls; its ``time`` is not used here.
    """
    q0 = quat.multiply(_from_rotvec(state[3:6]), imp.q_ref)
    system = impact_system(imp.shape, state[0:3], q0, state[6:9], state[9:12],
                           params_of(theta), imp.dt, imp.target)
    fine = imp.dt / imp.ratio
    part = imp.per // imp.chunks
    pos = np.empty((len(imp.frames), 3))
    qs = np.empty((len(imp.frames), 4))
    pos[0], qs[0] = system.pos[0], system.quat[0]

    def advance(steps, near):
        system.dt = fine if near else imp.dt
        return not system.advance(steps * imp.ratio if near else steps).unstable

    for i in range(1, len(imp.frames)):
        for _frame in range(int(imp.frames[i] - imp.frames[i - 1])):
            if not _near(imp, system, imp.interval):
                ok = advance(imp.per, False)
            else:
                ok = all(advance(part, _near(imp, system, part * imp.dt))
                         for _part in range(imp.chunks))
            if not ok:
                return None
        pos[i], qs[i] = system.pos[0], system.quat[0]
    return pos, qs


def misfit(imp, theta, state):
    """Unwhitened residuals of one trajectory, (6 T,): position differences, m, frame by frame
    (x, y, z), then rotation vectors of ``q_measured q_replayed^-1``, rad; None if the replay
    went unstable."""
    out = _replay(imp, theta, state)
    if out is None:
        return None
    pos, qs = out
    dq = np.array([quat.multiply(m, quat.conjugate(s))
                   for m, s in zip(imp.orientation, qs, strict=True)])
    return np.concatenate([(pos - imp.position).ravel(), rotvec(dq).ravel()])


def whiten(raw, n, sigma):
    """Whitened residuals (6 n,) of one trajectory of n frames from :func:`misfit`'s output."""
    if raw is None:
        # An unstable replay (a stiffness too large for dt): a large, finite misfit that the
        # trust region steps back from.
        return np.full(6 * n, 1e3)
    return np.concatenate([raw[:3 * n] / sigma["position"], raw[3 * n:] / sigma["orientation"]])


def _residual(imp, theta, state, sigma):
    """Whitened residuals of one trajectory: positions then rotations, frame by frame."""
    return whiten(misfit(imp, theta, state), len(imp.frames), sigma)


def cost(imp, theta, state, sigma):
    return 0.5 * float(np.sum(_residual(imp, theta, state, sigma) ** 2))


def trajectory_residuals(trajectories, params, noise=None, dt=None,
                         contact_class="brick_substrate", contact_dt=None) -> np.ndarray:
    """Whitened residuals of trajectories replayed from their free-flight starting states.

    Parameters
    ----------
    trajectories : sequence of xarray.Dataset
        As :func:`fit_impacts` takes them.
    params : dict
        ``kn`` N/m, ``en2``, ``kt`` N/m, ``mu``.
    noise : dict, optional
        ``position`` m and ``orientation`` rad (default 1 mm and 0.01 rad).
    dt : float, s, optional
        Replay time step in free flight (default :data:`DEFAULT_DT`).
    contact_class : {"brick_substrate", "brick_brick"}
    contact_dt : float, s, optional
        Replay time step near the obstacle (default :data:`CONTACT_DT`).

    Returns
    -------
    (M,) ndarray of float
        Per trajectory: position differences over frames (x, y, z), then rotation vectors.
    """
    impacts = [read_impact(ds, k, "trajectories", contact_class, dt, contact_dt)
               for k, ds in enumerate(trajectories)]
    sigma = dict(SIGMA0, **(noise or {}))
    theta = theta_of(params)
    return np.concatenate([_residual(i, theta, i.state0, sigma) for i in impacts])

