"""A particle table from a data set VTK has read: the arrays found by the names DEM codes give
them, checked, with the frame's time and step; or, for walls and contacts, what the file is.

The names, first match wins, are those of :mod:`flowpost.io.readers.vtk`'s table. Units: VTK
states none; the numbers are taken as SI (m, m/s, rad/s, kg, s).
"""

from __future__ import annotations

import math
import pathlib
from typing import NamedTuple

import numpy as np

from flowpost.io.readers.source import FrameData
from flowpost.io.readers.vtk_files import COMMENT_TIME, name_step, named_role, read_head
from flowpost.io.schema import RunFileError

__all__ = ["Summary", "mesh_table"]

_RADIUS = ("radius", "radii", "Radius", "RADIUS")
_DIAMETER = ("diameter", "Diameter", "DIAMETER")
_VELOCITY = ("velocity", "Velocity", "vel", "v", "linVelVec", "velocity_lin", "VELOCITY")
_OMEGA = ("angular_velocity", "AngularVelocity", "angVel", "angVelVec", "omega", "velocity_ang",
          "Angular_velocity", "AngVelocity", "vrot")
_ID = ("id", "Id", "ID", "ids", "Particle_ID", "particle")
_MASS = ("mass", "Mass", "MASS")
_ORIENT = ("orient",)
_CONTACT_ARRAYS = ("Overlap", "ContactRadius", "forceN", "absForceT")


class Summary(NamedTuple):
    """What a file holds, without its arrays."""

    kind: str              # "particles", "walls" or "contacts"
    why: str               # for a file that is not particles: what it is
    n: int
    time: float | None
    step: int | None




def _cell_dimensions(mesh) -> set[int]:
    """The dimensions (0 vertices, 1 lines, 2 faces, 3 volumes) of the mesh's cells."""
    from vtkmodules import vtkCommonDataModel as dm

    vtk_obj = mesh
    if isinstance(vtk_obj, dm.vtkPolyData):
        dims = set()
        for count, dim in ((vtk_obj.GetNumberOfVerts(), 0), (vtk_obj.GetNumberOfLines(), 1),
                           (vtk_obj.GetNumberOfPolys(), 2), (vtk_obj.GetNumberOfStrips(), 2)):
            if count:
                dims.add(dim)
        return dims
    if mesh.n_cells == 0:
        return set()
    # vtkCellTypeUtilities since VTK 9.6, vtkCellTypes before
    utilities = getattr(dm, "vtkCellTypeUtilities", dm.vtkCellTypes)
    return {utilities.GetDimension(int(t)) for t in np.unique(np.asarray(mesh.celltypes))}


def _find(data, names, components):
    """The first of ``names`` in ``data`` with ``components`` components: (name, array)."""
    for name in names:
        if name in data.keys():
            a = np.asarray(data[name])
            if a.dtype.kind not in "fiub":
                continue
            comps = 1 if a.ndim == 1 else a.shape[1]
            if comps == components and a.ndim <= 2:
                return name, a
    return None, None


def _field_value(mesh, names):
    fd = mesh.field_data
    for name in names:
        if name in fd.keys():
            a = np.asarray(fd[name]).ravel()
            if a.size and a.dtype.kind in "fiu":
                return name, a[0]
    return None, None


def _finite(path, name, a, expected="a finite number"):
    bad = ~np.isfinite(a)
    if bad.any():
        i = int(np.flatnonzero(bad.reshape(len(a), -1).any(axis=1))[0])
        raise RunFileError(path, f"array {name!r}", f"point {i} is {a[i]}; expected {expected}")


def mesh_table(path: pathlib.Path, mesh) -> tuple[Summary, FrameData | None]:
    """The summary of a read file and, for particles, its arrays, checked."""
    pd = mesh.point_data
    n = int(mesh.n_points)
    time = step = None
    name, value = _field_value(mesh, ("TimeValue", "TIME"))
    if name is not None:
        time = float(value)
        if not math.isfinite(time):
            raise RunFileError(path, f"field data {name!r}", f"is {time}; expected a finite time")
    else:
        m = COMMENT_TIME.search(read_head(path, 4096))
        if m:
            time = float(m.group(1).replace(b"D", b"E").replace(b"d", b"e"))
    name, value = _field_value(mesh, ("CYCLE",))
    if name is not None and float(value).is_integer():
        step = int(value)
    elif time is None:
        step = name_step(path)

    r_name, radius = _find(pd, _RADIUS, 1)
    d_name, diameter = (None, None) if r_name else _find(pd, _DIAMETER, 1)
    named = named_role(path)
    kind, why = "particles", ""
    if named:
        kind, why = named
    elif r_name is None and d_name is None:
        dims = _cell_dimensions(mesh)
        if dims - {0}:
            if dims <= {0, 1}:
                kind, why = "contacts", "it holds lines (contacts between centres) and no radius"
            else:
                kind, why = "walls", ("it holds triangles, polygons or volumes (walls or "
                                      "meshes) and no radius array")
        elif any(c in pd.keys() for c in _CONTACT_ARRAYS) and _find(pd, _VELOCITY, 3)[0] is None:
            kind, why = "contacts", "it holds points with contact arrays (Overlap, ...)"
    if kind != "particles":
        return Summary(kind, why, n, time, step), None

    position = np.asarray(mesh.points, dtype=np.float64).reshape(n, 3)
    _finite(path, "points", position, "a finite position")
    if r_name is not None:
        radius = radius.astype(np.float64)
    elif d_name is not None:
        radius = 0.5 * diameter.astype(np.float64)
        r_name = d_name
    if radius is not None:
        bad = np.flatnonzero(~(radius > 0) | ~np.isfinite(radius))
        if len(bad):
            raise RunFileError(path, f"array {r_name!r}", f"point {int(bad[0])} is "
                                                          f"{radius[bad[0]]:g}; expected > 0")
    arrays = {}
    for key, names, comps in (("velocity", _VELOCITY, 3), ("angular_velocity", _OMEGA, 3),
                              ("mass", _MASS, 1), ("orientation", _ORIENT, 4)):
        name, a = _find(pd, names, comps)
        if name is not None:
            a = a.astype(np.float64)
            _finite(path, name, a)
            arrays[key] = a
    if "mass" in arrays and (arrays["mass"] < 0).any():
        i = int(np.flatnonzero(arrays["mass"] < 0)[0])
        raise RunFileError(path, "array 'mass'", f"point {i} is {arrays['mass'][i]:g}; "
                                                 "expected a mass >= 0")
    if "orientation" in arrays:
        q = arrays["orientation"]
        norm = np.linalg.norm(q, axis=1)
        bad = np.flatnonzero(np.abs(norm - 1.0) > 1e-3)
        if len(bad):
            raise RunFileError(path, "array 'orient'", f"point {int(bad[0])} has a quaternion of "
                                                       f"norm {norm[bad[0]]:g}; expected 1")
        arrays["orientation"] = q / norm[:, None]
    ids = None
    id_name, raw = _find(pd, _ID, 1)
    if id_name is not None:
        if raw.dtype.kind == "f":
            _finite(path, id_name, raw, "an integer id")
            if (raw != np.round(raw)).any() or (np.abs(raw) > 2**53).any():
                i = int(np.flatnonzero((raw != np.round(raw)) | (np.abs(raw) > 2**53))[0])
                raise RunFileError(path, f"array {id_name!r}", f"point {i} is {float(raw[i]):g}; "
                                                               "expected an integer id")
        elif raw.dtype.kind == "u" and raw.size and raw.max() > np.iinfo(np.int64).max:
            i = int(np.argmax(raw))
            raise RunFileError(path, f"array {id_name!r}", f"point {i} is {raw[i]}; expected an "
                                                           "id below 2^63")
        ids = raw.astype(np.int64)
        order = np.argsort(ids, kind="stable")
        twice = np.flatnonzero(np.diff(ids[order]) == 0)
        if len(twice):
            a, b = sorted(order[twice[0]:twice[0] + 2])
            raise RunFileError(path, f"array {id_name!r}", f"id {ids[a]} appears twice (points "
                                                           f"{a} and {b}); expected unique ids")
    data = FrameData(position=position, id=ids, velocity=arrays.get("velocity"),
                     angular_velocity=arrays.get("angular_velocity"),
                     orientation=arrays.get("orientation"), radius=radius,
                     mass=arrays.get("mass"))
    return Summary("particles", "", n, time, step), data

