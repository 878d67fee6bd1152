"""Write the Yade ``export.VTKExporter`` files of this folder: ``python make_files.py``.

Yade is GPL-licensed, so no file of its is copied here: these are written character for
character as ``yade.export.VTKExporter`` (py/export.py) writes them, a legacy VTK ASCII file per
call, each value through ``"%g"``::

    vtkExporter = export.VTKExporter('flow')
    vtkExporter.exportSpheres(what=[('id', 'b.id'), ('vel', 'b.state.vel'),
                                    ('angVel', 'b.state.angVel'), ('mass', 'b.state.mass')])
    vtkExporter.exportFacets()
    vtkExporter.exportInteractions(what=[('fn', 'i.phys.normalForce.norm()')])

``exportSpheres`` was called three times (``flow-spheres-00000000.vtk`` .. ``00000002``: the
number is VTKExporter's snapshot counter, not an iteration); the facets and interactions once.
Sphere k = 0..3 (body id k; the facets are bodies 4 and 5), snapshot s = 0, 1, 2::

    position = (0.05 k, 0.1, 0.2 - 0.001 s (1 + k))  m     radius = 0.01 + 0.001 k  m
    vel = (0, 0, -(1 + k))  m/s     angVel = (k, 0, 0)  rad/s     mass = 2600 * 4/3 pi r^3  kg
"""

# ruff: noqa: UP031  (printf-style formats: the very "%g" the code writes with)

import math
import pathlib

HERE = pathlib.Path(__file__).resolve().parent
HEAD = "# vtk DataFile Version 3.0.\n%s\nASCII\n\nDATASET POLYDATA\nPOINTS %d double\n"


def spheres(path, rows):
    with open(path, "w") as out:
        out.write(HEAD % ("comment", len(rows)))
        for b in rows:
            out.write("%g %g %g\n" % b["pos"])
        out.write("\nPOINT_DATA %d\nSCALARS radius double 1\nLOOKUP_TABLE default\n" % len(rows))
        for b in rows:
            out.write("%g\n" % b["radius"])
        for name in ("id", "vel", "angVel", "mass"):
            if isinstance(rows[0][name], tuple):
                out.write("\nVECTORS %s double\n" % name)
                for b in rows:
                    out.write("%g %g %g\n" % b[name])
            else:
                out.write("\nSCALARS %s double 1\nLOOKUP_TABLE default\n" % name)
                for b in rows:
                    out.write("%g\n" % b[name])


def facets(path, triangles):
    with open(path, "w") as out:
        out.write(HEAD % ("comment", 3 * len(triangles)))
        for tri in triangles:
            for p in tri:
                out.write("%g %g %g\n" % p)
        out.write("\nPOLYGONS %d %d\n" % (len(triangles), 4 * len(triangles)))
        for i in range(len(triangles)):
            out.write("3 %d %d %d\n" % (3 * i, 3 * i + 1, 3 * i + 2))


def interactions(path, pairs, forces):
    with open(path, "w") as out:
        out.write(HEAD % ("comment", 2 * len(pairs)))
        for a, b in pairs:
            out.write("%g %g %g\n" % a)
            out.write("%g %g %g\n" % b)
        out.write("LINES %d %d\n" % (len(pairs), 3 * len(pairs)))
        for j in range(len(pairs)):
            out.write("2 %d %d\n" % (2 * j, 2 * j + 1))
        out.write("\nCELL_DATA %d\n" % len(pairs))
        out.write("\nSCALARS fn double 1\nLOOKUP_TABLE default\n")
        for f in forces:
            out.write("%g\n" % f)


def main():
    for s in range(3):
        rows = []
        for k in range(4):
            r = 0.01 + 0.001 * k
            rows.append({"pos": (0.05 * k, 0.1, 0.2 - 0.001 * s * (1 + k)), "radius": r, "id": k,
                         "vel": (0.0, 0.0, -(1.0 + k)), "angVel": (float(k), 0.0, 0.0),
                         "mass": 2600.0 * 4.0 / 3.0 * math.pi * r**3})
        spheres(HERE / ("flow-spheres-%08d.vtk" % s), rows)
    facets(HERE / "flow-facets-00000000.vtk",
           [((-1, -1, 0), (1, -1, 0), (1, 1, 0)), ((-1, -1, 0), (1, 1, 0), (-1, 1, 0))])
    interactions(HERE / "flow-intrs-00000000.vtk",
                 [((0, 0.1, 0.2), (0.05, 0.1, 0.2)), ((0.05, 0.1, 0.2), (0.1, 0.1, 0.2))],
                 [1.5, 2.5])


if __name__ == "__main__":
    main()
