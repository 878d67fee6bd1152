"""Drop test (paper Sect. 3.2): one brick dropped on a horizontal plane, its trajectory.

The calibration experiments of the paper film single bricks falling on the substrate; this is
their numerical twin, used to check the contact law (rebound height = en2 x drop height for a
flat impact) and to identify parameters.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import xarray as xr
from numpy.typing import ArrayLike

from flowpost.core import quaternion as quat
from flowpost.core.checks import as_array, as_nonnegative, as_positive
from flowpost.engine.dem.shapes import Shape, box_vertices, brick
from flowpost.engine.dem.system import TABLE1_BRICK_SUBSTRATE, ContactParameters, System
from flowpost.engine.dem.walls import Plane, TriangleMesh

__all__ = ["drop_test", "impact", "impact_system", "FixedBrick", "lowest_point_offset"]

#: Wall contact class of a fixed target brick (the System books its dissipation under it).
FIXED_BRICK_CLASS = "fixed_brick"


def lowest_point_offset(shape: Shape, orientation) -> float:
    """Height of the centre above the brick's lowest point for an orientation, m."""
    R = quat.to_matrix(quat.normalise(np.asarray(orientation, dtype=np.float64)))
    return float(np.abs(R[1]) @ shape.half_extents + shape.sweep_radius)


@dataclass(frozen=True)
class FixedBrick:
    """A brick held fixed in the lab: the target of a brick-brick impact test.

    Attributes
    ----------
    position : (3,) ndarray of float, m
        Centre of mass.
    orientation : (4,) ndarray of float
        Unit quaternion (w, x, y, z), body -> lab.
    shape : Shape
        Default :func:`flowpost.engine.dem.shapes.brick`.

    Notes
    -----
    The System has no immobile bodies, so the target is a closed triangulated box of the
    brick's outer dimensions (core + sweep radius): its faces are exact, its rounded edges
    and corners (radius ``sweep_radius``, 1 mm for the paper's brick) become sharp.
    """

    position: np.ndarray
    orientation: np.ndarray = (1.0, 0.0, 0.0, 0.0)
    shape: Shape = None

    def __post_init__(self):
        object.__setattr__(self, "position", as_array(self.position, "target position",
                                                      shape=(3,)))
        q = quat.normalise(as_array(self.orientation, "target orientation", shape=(4,)))
        object.__setattr__(self, "orientation", q)
        if self.shape is None:
            object.__setattr__(self, "shape", brick())
        elif not isinstance(self.shape, Shape):
            raise ValueError(f"target shape is a {type(self.shape).__name__}; expected an "
                             "flowpost.engine.dem.shapes.Shape")

    def mesh(self) -> TriangleMesh:
        """The outer box as a closed, outward-wound triangle mesh, contact ``fixed_brick``."""
        from scipy.spatial import ConvexHull

        local = box_vertices(self.shape.half_extents + self.shape.sweep_radius)
        verts = local @ quat.to_matrix(self.orientation).T + self.position
        tris = ConvexHull(verts).simplices.copy()
        for t in tris:
            a, b, c = verts[t]
            # Counter-clockwise seen from outside: the normal points away from the centre.
            if np.dot(np.cross(b - a, c - a), a - self.position) < 0:
                t[1], t[2] = t[2], t[1]
        return TriangleMesh(verts, tris, name="target", contact=FIXED_BRICK_CLASS)


def _contact_parameters(contact) -> ContactParameters:
    if contact is None:
        return TABLE1_BRICK_SUBSTRATE
    if isinstance(contact, ContactParameters):
        return contact
    if not isinstance(contact, dict) or set(contact) != {"kn", "en2", "kt", "mu"}:
        raise ValueError(f"contact is {contact!r}; expected a dict with kn, en2, kt, mu")
    return ContactParameters(**{k: float(v) for k, v in contact.items()})


def impact_system(shape, position, orientation, velocity, angular_velocity, contact, dt,
                  target=None) -> System:
    """A System of one brick and its obstacle: the plane y = 0, or a fixed brick.

    Parameters
    ----------
    shape : Shape
    position : (3,) array_like of float, m
    orientation : (4,) array_like of float
    velocity, angular_velocity : (3,) array_like of float, m/s and rad/s (lab)
    contact : dict or ContactParameters
        The contact class the brick meets its obstacle with.
    dt : float, s
    target : FixedBrick, optional
        Default: no brick, the plane ``y = 0``.

    Returns
    -------
    System
    """
    cp = _contact_parameters(contact)
    if target is None:
        walls, extra = [Plane([0, 0, 0], [0, 1, 0], name="ground")], None
    else:
        walls, extra = [target.mesh()], {FIXED_BRICK_CLASS: cp}
    return System([shape], [0], np.asarray(position, dtype=np.float64)[None],
                  np.asarray(orientation, dtype=np.float64)[None],
                  np.asarray(velocity, dtype=np.float64)[None],
                  np.asarray(angular_velocity, dtype=np.float64)[None], walls, cp, cp, dt,
                  wall_contacts=extra)


def drop_test(shape: Shape | None = None, height: float = 0.1,
              orientation: ArrayLike = (1, 0, 0, 0), velocity: ArrayLike = (0, 0, 0),
              angular_velocity: ArrayLike = (0, 0, 0), contact: dict | None = None,
              duration: float = 0.5, dt: float = 5e-6,
              output_interval: float = 1e-4) -> xr.Dataset:
    """Drop one brick on the plane y = 0 and return its trajectory.

    Parameters
    ----------
    shape : Shape, optional
        Default :func:`flowpost.engine.dem.shapes.brick` (31 x 15 x 8 mm, 1,700 kg/m^3).
    height : float, m
        Gap between the brick's lowest point and the plane at t = 0.
    orientation : (4,) array_like
        Initial unit quaternion (w, x, y, z).
    velocity, angular_velocity : (3,) array_like, m/s and rad/s (lab)
    contact : dict, optional
        ``{"kn", "en2", "kt", "mu"}``; default Table 1 brick-substrate.
    duration, dt, output_interval : float, s

    Returns
    -------
    xarray.Dataset
        As :func:`impact` returns, with the attribute ``height``.

    Examples
    --------
    >>> ds = drop_test(height=0.01, duration=0.01, output_interval=1e-3)
    >>> ds.sizes["time"], round(float(ds.position[-1, 1] - ds.position[0, 1]), 4)
    (11, -0.0005)
    """
    shape = brick() if shape is None else shape
    if not isinstance(shape, Shape):
        raise ValueError(f"shape is a {type(shape).__name__}; expected an flowpost.engine.dem.shapes.Shape")
    height = as_nonnegative(height, "height")
    q0 = quat.normalise(as_array(orientation, "orientation", shape=(4,)))
    x0 = np.array([0.0, height + lowest_point_offset(shape, q0), 0.0])
    ds = impact(shape, x0, q0, velocity, angular_velocity, contact, duration, dt,
                output_interval)
    ds.attrs["height"] = height
    return ds


def impact(shape=None, position=(0.0, 0.05, 0.0), orientation=(1, 0, 0, 0),
           velocity=(0, 0, 0), angular_velocity=(0, 0, 0), contact=None, duration=0.5,
           dt=5e-6, output_interval=1e-4, target=None) -> xr.Dataset:
    """Throw one brick at the plane y = 0 or at a fixed brick and return its trajectory.

    Parameters
    ----------
    shape : Shape, optional
        Default :func:`flowpost.engine.dem.shapes.brick` (31 x 15 x 8 mm, 1,700 kg/m^3).
    position : (3,) array_like of float, m
        Initial centre of mass.
    orientation : (4,) array_like
        Initial unit quaternion (w, x, y, z).
    velocity, angular_velocity : (3,) array_like, m/s and rad/s (lab)
    contact : dict, optional
        ``{"kn", "en2", "kt", "mu"}`` of the contact with the obstacle; default Table 1
        brick-substrate.
    duration, dt, output_interval : float, s
    target : FixedBrick, optional
        The brick it hits (no ground then); default the plane ``y = 0``.

    Returns
    -------
    xarray.Dataset
        Over ``time`` (s): ``position`` (time, 3) m, ``orientation`` (time, 4),
        ``velocity`` (time, 3) m/s, ``angular_velocity`` (time, 3) rad/s, ``energy`` (time) J
        (total, a check of the dissipation accounting). Attributes hold the initial state, the
        contact parameters, dt, the shape and the target (``target_position``,
        ``target_orientation``), so a trajectory can be replayed.

    Examples
    --------
    >>> t = FixedBrick(position=(0.0, 0.004, 0.0))
    >>> ds = impact(position=(0.0, 0.02, 0.0), velocity=(0.0, -1.0, 0.0), target=t,
    ...             duration=0.02, dt=2e-5, output_interval=1e-3)
    >>> float(ds.velocity[-1, 1]) > 0  # bounced off the fixed brick
    True
    """
    shape = brick() if shape is None else shape
    if not isinstance(shape, Shape):
        raise ValueError(f"shape is a {type(shape).__name__}; expected an flowpost.engine.dem.shapes.Shape")
    x0 = as_array(position, "position", shape=(3,))
    q0 = quat.normalise(as_array(orientation, "orientation", shape=(4,)))
    v0 = as_array(velocity, "velocity", shape=(3,))
    w0 = as_array(angular_velocity, "angular_velocity", shape=(3,))
    duration = as_positive(duration, "duration")
    dt = as_positive(dt, "dt")
    output_interval = as_positive(output_interval, "output_interval")
    per = int(round(output_interval / dt))
    if per < 1 or abs(per * dt - output_interval) > 1e-9 * output_interval:
        raise ValueError(f"output_interval is {output_interval}; expected a multiple of dt ({dt})")
    if target is not None and not isinstance(target, FixedBrick):
        raise ValueError(f"target is a {type(target).__name__}; expected an "
                         "flowpost.engine.studies.drop_test.FixedBrick or None")
    cp = _contact_parameters(contact)
    system = impact_system(shape, x0, q0, v0, w0, cp, dt, target)
    n_out = int(round(duration / output_interval))
    rows = {k: np.empty((n_out + 1, m)) for k, m in
            (("position", 3), ("orientation", 4), ("velocity", 3), ("angular_velocity", 3))}
    energy = np.empty(n_out + 1)
    times = np.empty(n_out + 1)

    def record(i):
        rows["position"][i] = system.pos[0]
        rows["orientation"][i] = system.quat[0]
        rows["velocity"][i] = system.vel[0]
        rows["angular_velocity"][i] = system.omg[0]
        energy[i] = system.total_energy()
        times[i] = system.time

    record(0)
    for i in range(1, n_out + 1):
        res = system.advance(per)
        if res.unstable:
            raise RuntimeError(f"drop test unstable at t = {system.time:.6g} s; try a smaller dt")
        record(i)
    comp = {"position": ["x", "y", "z"], "velocity": ["x", "y", "z"],
            "angular_velocity": ["x", "y", "z"], "orientation": ["w", "x", "y", "z"]}
    units = {"position": "m", "velocity": "m/s", "angular_velocity": "rad/s", "orientation": "1"}
    data = {k: (("time", "component" if k != "orientation" else "quaternion_component"), v,
                {"units": units[k]}) for k, v in rows.items()}
    data["energy"] = ("time", energy, {"units": "J", "long_name": "total energy"})
    ds = xr.Dataset(data, coords={"time": ("time", times, {"units": "s"}),
                                  "component": comp["position"],
                                  "quaternion_component": comp["orientation"]})
    ds.attrs.update({
        "initial_position": x0, "initial_orientation": q0,
        "initial_velocity": v0, "initial_angular_velocity": w0, "dt": dt,
        "kn": cp.kn, "en2": cp.en2, "kt": cp.kt, "mu": cp.mu,
        "shape_outer_dimensions": shape.outer_dimensions, "shape_sweep_radius": shape.sweep_radius,
        "shape_density": shape.density, "mass": shape.mass,
    })
    if target is not None:
        ds.attrs.update({"target_position": target.position,
                         "target_orientation": target.orientation,
                         "target_outer_dimensions": target.shape.outer_dimensions,
                         "target_sweep_radius": target.shape.sweep_radius})
    return ds
