"""Write the MercuryDPM ParaView files of this folder: ``python make_files.py``.

A time series in the exact text MercuryDPM's VTK writers write (BSD 3-clause, Kernel/VTKWriter
at commit fb0ebf1d47d46acc10f2e21c29018d43ef585932 of github.com/kuwt/MercuryDPM_fork):
``BaseVTKWriter::makeVTKFileWithHeader`` (the ``<!-- time t-->`` comment, the file name
``<name><Particle|Wall|Interaction>_<counter>.vtu``, the counter counting the files written, not
time steps), ``SphericalParticleVtkWriter::writeVTK`` (``Position``, ``Velocity``,
``AngularVelocity`` when rotation is on, ``Radius``, ``speciesType``, ``Id``; every value through
``operator<<`` at the default precision, positions, velocities and angular velocities cast to
``float``), the walls' and interactions' writers as in the self-test files of
../mercurydpm-selftest/. Real single frames of the same writers are in that folder.

``Chute``, ``setSaveCount`` every 0.005 s: ``ChuteParticle_0.vtu`` .. ``_2`` at t = 0, 0.005,
0.01 s, ``ChuteInteraction_0..2.vtu``, ``ChuteWall_0.vtu`` (the walls, written once). Particle
id i = 0..3, in the order MercuryDPM keeps them (id order; particle 3 deleted in frame 2 leaves
ids 0..2)::

    position = (0.002 (i + 1), 0.001, 0.003) + (0.1 (i + 1), 0, 0) t  m
    Velocity = (0.1 (i + 1), 0, 0)  m/s     AngularVelocity = (0, 1.5 i, 0)  rad/s
    Radius = 0.0005  m
"""

# ruff: noqa: UP031  (printf-style formats: the very "%g" the code writes with)

import pathlib

import numpy as np

HERE = pathlib.Path(__file__).resolve().parent


def f(x):
    """``operator<<`` of a ``float`` at the default precision."""
    return "%g" % float(np.float32(x))


def d(x):
    """``operator<<`` of a ``double`` at the default precision."""
    return "%g" % x


def header(time, n, n_cells):
    return ('<?xml version="1.0"?>\n' f"<!-- time {d(time)}-->\n"
            '<VTKFile type="UnstructuredGrid" version="0.1" byte_order="LittleEndian">\n'
            "<UnstructuredGrid>\n"
            f'<Piece NumberOfPoints="{n}" NumberOfCells="{n_cells}">\n')


def positions(points):
    out = ("<Points>\n"
           '  <DataArray type="Float32" Name="Position" NumberOfComponents="3" format="ascii">\n')
    for p in points:
        out += f"\t{f(p[0])} {f(p[1])} {f(p[2])}\n"
    return out + "  </DataArray>\n</Points>\n"


FOOTER = ("<Cells>\n"
          '  <DataArray type="Int32" Name="connectivity" format="ascii">\n  </DataArray>\n'
          '  <DataArray type="Int32" Name="offsets" format="ascii">\n  </DataArray>\n'
          '  <DataArray type="UInt8"  Name="types" format="ascii">\n  </DataArray>\n'
          "</Cells>\n</Piece>\n</UnstructuredGrid>\n</VTKFile>\n")


def particles(path, time, ids):
    ids = np.asarray(ids)
    pos = np.column_stack([0.002 * (ids + 1), np.full(len(ids), 0.001), np.full(len(ids), 0.003)])
    vel = np.column_stack([0.1 * (ids + 1), np.zeros(len(ids)), np.zeros(len(ids))])
    pos = pos + vel * time
    omega = np.column_stack([np.zeros(len(ids)), 1.5 * ids, np.zeros(len(ids))])
    out = header(time, len(ids), 0) + positions(pos) + '<PointData  Vectors="vector">\n'
    out += '  <DataArray type="Float32" Name="Velocity" NumberOfComponents="3" format="ascii">\n'
    out += "".join(f" {f(v[0])} {f(v[1])} {f(v[2])}\n" for v in vel) + "  </DataArray>\n"
    out += ('  <DataArray type="Float32" Name="AngularVelocity" NumberOfComponents="3" '
            'format="ascii">\n')
    out += "".join(f"\t{f(w[0])} {f(w[1])} {f(w[2])}\n" for w in omega) + "  </DataArray>\n"
    out += '  <DataArray type="Float32" Name="Radius" format="ascii">\n'
    out += "".join(f"\t{d(0.0005)}\n" for _ in ids) + "  </DataArray>\n"
    out += '  <DataArray type="Float32" Name="speciesType" format="ascii">\n'
    out += "".join("\t0\n" for _ in ids) + "  </DataArray>\n"
    out += '  <DataArray type="Int32" Name="Id" format="ascii">\n'
    out += "".join(f"\t{i}\n" for i in ids) + "  </DataArray>\n"
    path.write_text(out + "</PointData>\n" + FOOTER)


def interactions(path, time, n):
    points = [(0.002 * (j + 1.5), 0.001, 0.003) for j in range(n)]
    out = header(time, n, 0) + positions(points) + '<PointData  Vectors="vector">\n'
    for name, comps, value in (("Normal", 3, "1 0 0"), ("Overlap", 1, "1e-05"),
                               ("ContactRadius", 1, "0.0001"), ("Force", 3, "0.01 0 0"),
                               ("TangentialOverlap", 1, "0"), ("Torque", 3, "0 0 0")):
        extra = ' NumberOfComponents="3"' if comps == 3 else ""
        out += f'  <DataArray type="Float32" Name="{name}"{extra} format="ascii">\n'
        out += "".join(f"\t{value}\n" for _ in range(n)) + "  </DataArray>\n"
    path.write_text(out + "</PointData>\n" + FOOTER)


def walls(path):
    out = header(0.0, 4, 1) + positions([(-1, -1, 0), (-1, 1, 0), (1, 1, 0), (1, -1, 0)])
    out += ("<Cells>\n"
            '  <DataArray type="Int32" Name="connectivity" format="ascii">\n\t3 0 1 2 3 \n'
            "  </DataArray>\n"
            '  <DataArray type="Int32" Name="offsets" format="ascii">\n\t5\n  </DataArray>\n'
            '  <DataArray type="UInt8"  Name="types" format="ascii">\n\t7\n  </DataArray>\n'
            "</Cells>\n<CellData>\n</CellData>\n</Piece>\n</UnstructuredGrid>\n</VTKFile>\n")
    path.write_text(out)


def main():
    for k, (time, ids) in enumerate(((0.0, [0, 1, 2, 3]), (0.005, [0, 1, 2, 3]),
                                     (0.01, [0, 1, 2]))):
        particles(HERE / f"ChuteParticle_{k}.vtu", time, ids)
        interactions(HERE / f"ChuteInteraction_{k}.vtu", time, len(ids) - 1)
    walls(HERE / "ChuteWall_0.vtu")


if __name__ == "__main__":
    main()
