"""Write the Yade VTKRecorder files of this folder: ``python make_files.py``.

Yade is GPL-licensed and no small VTKRecorder output is published under a licence this project
can redistribute, so these files are written here the way ``VTKRecorder::action``
(pkg/dem/VTKRecorder.cpp) writes them: through VTK's own XML writers, with the same arrays,
names, types and cells:

- ``<fileName>spheres.<iter>.vtu``: a ``vtkUnstructuredGrid`` of ``VTK_VERTEX`` cells, one a
  sphere, its points ``float`` (``vtkPoints``' default type), point data ``radii`` (always),
  ``id`` and ``mass`` (recorders ``id``, ``mass``; doubles, as Yade writes them) and, with the
  ``velocity`` recorder, ``linVelVec``, ``angVelVec``, ``linVelLen``, ``angVelLen``;
- ``<fileName>facets.<iter>.vtu``: ``VTK_TRIANGLE`` cells, no point data;
- ``<fileName>intrs.<iter>.vtp``: a ``vtkPolyData`` of lines between the centres of the bodies
  in contact, cell data ``forceN`` and ``absForceT``.

VTKRecorder's defaults are VTK's: appended data, base64-encoded, zlib-compressed (``compress``
false leaves VTK's own compressor in place); ``ascii=True`` sets the ASCII data mode.

``default/``: ``VTKRecorder(fileName='3d-', recorders=['spheres', 'velocity', 'id', 'mass',
'facets', 'intr'], iterPeriod=1000)`` with ``O.dt = 1e-5``, iterations 1000, 2000, 3000. Bodies
0 and 1 are facets, 2 to 9 spheres. Sphere k = 0..7 (id k + 2)::

    p0 = (0.01 (k % 2), 0.01 ((k // 2) % 2), 0.005 + 0.01 (k // 4))  m
    r  = 0.004 + 0.0001 k  m           mass = 2600 * 4/3 pi r^3  kg
    v  = (1.0, 0.1 k, -0.5)  m/s       w = (0, 10 + k, 0)  rad/s
    position at iteration n = p0 + v n dt   (free flight, no gravity)

``ascii-noids/``: ``VTKRecorder(fileName='flow-', recorders=['spheres', 'velocity'],
ascii=True, iterPeriod=500)`` with ``O.dt = 2e-5``, iterations 0, 500, 1000: no ``id`` array (the
``id`` recorder is off), so a series matches the spheres by order. Sphere k = 0..4::

    p0 = (0.02 k, 0, 0.01)  m    r = 0.003  m    v = (0.2 k, 0, 0)  m/s    w = (0, 0, k)  rad/s
"""

import pathlib
import shutil

import numpy as np
import vtk

HERE = pathlib.Path(__file__).resolve().parent


def _points(xyz):
    pts = vtk.vtkPoints()          # float, as Yade's spheresPos
    for p in xyz:
        pts.InsertNextPoint(*p)
    return pts


def _array(name, values):
    values = np.asarray(values, float)
    a = vtk.vtkDoubleArray()
    a.SetName(name)
    a.SetNumberOfComponents(1 if values.ndim == 1 else values.shape[1])
    for v in values:
        a.InsertNextTuple(np.atleast_1d(v).tolist())
    return a


def _write(writer, data, path, ascii):
    writer.SetFileName(str(path))
    writer.SetInputData(data)
    if ascii:
        writer.SetDataModeToAscii()
    writer.Write()


def spheres(path, position, radius, ids=None, mass=None, velocity=None, omega=None, ascii=False):
    ug = vtk.vtkUnstructuredGrid()
    ug.SetPoints(_points(position))
    cells = vtk.vtkCellArray()
    for i in range(len(position)):
        cells.InsertNextCell(1, [i])
    ug.SetCells(vtk.VTK_VERTEX, cells)
    pd = ug.GetPointData()
    pd.AddArray(_array("radii", radius))
    if ids is not None:
        pd.AddArray(_array("id", ids))
    if mass is not None:
        pd.AddArray(_array("mass", mass))
    if velocity is not None:
        pd.AddArray(_array("linVelVec", velocity))
        pd.AddArray(_array("angVelVec", omega))
        pd.AddArray(_array("linVelLen", np.linalg.norm(velocity, axis=1)))
        pd.AddArray(_array("angVelLen", np.linalg.norm(omega, axis=1)))
    _write(vtk.vtkXMLUnstructuredGridWriter(), ug, path, ascii)


def facets(path, vertices):
    ug = vtk.vtkUnstructuredGrid()
    ug.SetPoints(_points(vertices.reshape(-1, 3)))
    cells = vtk.vtkCellArray()
    for f in range(len(vertices)):
        cells.InsertNextCell(3, [3 * f, 3 * f + 1, 3 * f + 2])
    ug.SetCells(vtk.VTK_TRIANGLE, cells)
    _write(vtk.vtkXMLUnstructuredGridWriter(), ug, path, False)


def interactions(path, centres, pairs):
    pd = vtk.vtkPolyData()
    pd.SetPoints(_points(centres))
    lines = vtk.vtkCellArray()
    for a, b in pairs:
        lines.InsertNextCell(2, [a, b])
    pd.SetLines(lines)
    pd.GetCellData().AddArray(_array("forceN", [0.5 * (j + 1) for j in range(len(pairs))]))
    pd.GetCellData().AddArray(_array("absForceT", [0.1 * (j + 1) for j in range(len(pairs))]))
    _write(vtk.vtkXMLPolyDataWriter(), pd, path, False)


def default(folder):
    dt = 1e-5
    k = np.arange(8)
    p0 = np.column_stack([0.01 * (k % 2), 0.01 * ((k // 2) % 2), 0.005 + 0.01 * (k // 4)])
    r = 0.004 + 0.0001 * k
    mass = 2600.0 * 4.0 / 3.0 * np.pi * r**3
    v = np.column_stack([np.full(8, 1.0), 0.1 * k, np.full(8, -0.5)])
    w = np.column_stack([np.zeros(8), 10.0 + k, np.zeros(8)])
    tri = np.array([[[-0.05, -0.05, 0.0], [0.1, -0.05, 0.0], [0.1, 0.1, 0.0]],
                    [[-0.05, -0.05, 0.0], [0.1, 0.1, 0.0], [-0.05, 0.1, 0.0]]])
    for it in (1000, 2000, 3000):
        pos = p0 + v * it * dt
        spheres(folder / f"3d-spheres.{it}.vtu", pos, r, ids=k + 2, mass=mass, velocity=v,
                omega=w)
        facets(folder / f"3d-facets.{it}.vtu", tri)
        interactions(folder / f"3d-intrs.{it}.vtp", pos, [(0, 1), (0, 2), (1, 3)])


def ascii_noids(folder):
    dt = 2e-5
    k = np.arange(5)
    p0 = np.column_stack([0.02 * k, np.zeros(5), np.full(5, 0.01)])
    v = np.column_stack([0.2 * k, np.zeros(5), np.zeros(5)])
    w = np.column_stack([np.zeros(5), np.zeros(5), k.astype(float)])
    for it in (0, 500, 1000):
        spheres(folder / f"flow-spheres.{it}.vtu", p0 + v * it * dt, np.full(5, 0.003),
                velocity=v, omega=w, ascii=True)


def main():
    for name, make in (("default", default), ("ascii-noids", ascii_noids)):
        folder = HERE / name
        shutil.rmtree(folder, ignore_errors=True)
        folder.mkdir()
        make(folder)


if __name__ == "__main__":
    main()
