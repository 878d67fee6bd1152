"""Drop test (paper Sect. 3.2): one brick dropped on a horizontal plane, its trajectory.

The calibration experiments of the paper film single bricks falling on the substrate; this is
their numerical twin, used to check the contact law (rebound height = en2 x drop height for a
flat impact) and to identify parameters.
"""

from __future__ import annotations

import numpy as np
import xarray as xr

from flowpost import quaternion as quat
from flowpost._validation import as_array, as_nonnegative, as_positive

from .shapes import Shape, brick
from .system import TABLE1_BRICK_SUBSTRATE, ContactParameters, System
from .walls import Plane

__all__ = ["drop_test", "lowest_point_offset"]


def lowest_point_offset(shape: Shape, orientation) -> float:
    """Height of the centre above the brick's lowest point for an orientation, m."""
    R = quat.to_matrix(quat.normalise(np.asarray(orientation, dtype=np.float64)))
    return float(np.abs(R[1]) @ shape.half_extents + shape.sweep_radius)


def drop_test(shape=None, height=0.1, orientation=(1, 0, 0, 0), velocity=(0, 0, 0),
              angular_velocity=(0, 0, 0), contact=None, duration=0.5, dt=5e-6,
              output_interval=1e-4) -> xr.Dataset:
    """Drop one brick on the plane y = 0 and return its trajectory.

    Parameters
    ----------
    shape : Shape, optional
        Default :func:`engine.shapes.brick` (31 x 15 x 8 mm, 1,700 kg/m^3).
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
        Over ``time`` (s): ``position`` (time, 3) m, ``orientation`` (time, 4),
        ``velocity`` (time, 3) m/s, ``angular_velocity`` (time, 3) rad/s, ``energy`` (time) J
        (total, a check of the dissipation accounting). Attributes hold the initial state, the
        contact parameters, dt and the shape, so a trajectory can be replayed.

    Examples
    --------
    >>> ds = drop_test(height=0.01, duration=0.01, output_interval=1e-3)
    >>> ds.sizes["time"], round(float(ds.position[-1, 1] - ds.position[0, 1]), 4)
    (11, -0.0005)
    """
    shape = brick() if shape is None else shape
    if not isinstance(shape, Shape):
        raise ValueError(f"shape is a {type(shape).__name__}; expected an engine.shapes.Shape")
    height = as_nonnegative(height, "height")
    q0 = quat.normalise(as_array(orientation, "orientation", shape=(4,)))
    v0 = as_array(velocity, "velocity", shape=(3,))
    w0 = as_array(angular_velocity, "angular_velocity", shape=(3,))
    duration = as_positive(duration, "duration")
    dt = as_positive(dt, "dt")
    output_interval = as_positive(output_interval, "output_interval")
    per = int(round(output_interval / dt))
    if per < 1 or abs(per * dt - output_interval) > 1e-9 * output_interval:
        raise ValueError(f"output_interval is {output_interval}; expected a multiple of dt ({dt})")
    if contact is None:
        cp = TABLE1_BRICK_SUBSTRATE
    else:
        if not isinstance(contact, dict) or set(contact) != {"kn", "en2", "kt", "mu"}:
            raise ValueError(f"contact is {contact!r}; expected a dict with kn, en2, kt, mu")
        cp = ContactParameters(**{k: float(v) for k, v in contact.items()})
    x0 = np.array([0.0, height + lowest_point_offset(shape, q0), 0.0])
    system = System([shape], [0], x0[None], q0[None], v0[None], w0[None],
                    [Plane([0, 0, 0], [0, 1, 0], name="ground")], cp, cp, dt)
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
        "height": height, "initial_position": x0, "initial_orientation": q0,
        "initial_velocity": v0, "initial_angular_velocity": w0, "dt": dt,
        "kn": cp.kn, "en2": cp.en2, "kt": cp.kt, "mu": cp.mu,
        "shape_outer_dimensions": shape.outer_dimensions, "shape_sweep_radius": shape.sweep_radius,
        "shape_density": shape.density, "mass": shape.mass,
    })
    return ds
