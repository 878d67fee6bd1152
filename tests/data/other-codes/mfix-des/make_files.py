"""Write the MFIX-DEM particle files of this folder: ``python make_files.py``.

No MFIX particle output is published in a public repository, so these are written here byte for
byte as MFIX's ``vtp`` module writes them (``WRITE_VTP_FILE`` / ``OPEN_VTP_FILE_BIN`` /
``WRITE_GEOMETRY_IN_VTP_BIN`` / ``WRITE_SCALAR_IN_VTP_BIN`` / ``WRITE_VECTOR_IN_VTP_BIN`` /
``CLOSE_VTP_FILE_BIN`` and ``UPDATE_AND_CLOSE_PVD_FILE`` of model/des/vtp_mod.f at commit
da773872d7511392ad24453638a4c15d14084860 of github.com/sjzMa/mfix-2015) for a VTK region of
particles (``VTK_DATA = 'P'``, ``VTK_FILEBASE = 'PARTICLES'``, time-dependent file
names), serial I/O:

- ``PARTICLES_<frame %04d>.vtp``: ``PolyData``, ``byte_order="BigEndian"``, a comment
  ``<!-- Time = <t> sec. -->`` (gfortran list-directed output of the double ``TIME``), the
  header lines list-directed (hence a leading blank, integers in 12 columns), the points and
  ``Diameter`` (``VTK_PART_DIAMETER``), ``Velocity`` (``VTK_PART_VEL``) and
  ``Angular_velocity`` (``VTK_PART_ANGULAR_VEL``) as raw appended ``Float32`` data, each block
  preceded by its length (a 4-byte integer), big-endian (``CONVERT='BIG_ENDIAN'``); no
  vertex cells, no particle ids;
- ``PARTICLES.pvd``: one ``<DataSet timestep="<t E14.8>" group="" part="0" file="..."/>`` a
  frame.

Frames at t = 0, 0.01, 0.02 s. Particle k = 0..4 (in MFIX's order, unchanged: no ids, so a
series matches them by order)::

    position = (0.01 k, 0.05 - 0.5 t, 0)  m     Diameter = 0.002 + 0.0002 k  m
    Velocity = (0, -0.5, 0)  m/s     Angular_velocity = (0, 0, 3 k)  rad/s
"""

import pathlib

import numpy as np

HERE = pathlib.Path(__file__).resolve().parent
TIMES = (0.0, 0.01, 0.02)
N = 5


def list_directed_real8(x: float) -> str:
    """gfortran's list-directed output of a REAL(8) (``G0``-like, 17 digits, width 25)."""
    if x == 0:
        return "   0.0000000000000000     "
    mantissa, exponent = f"{x:.16E}".split("E")
    return f"   {mantissa}E{int(exponent):+04d}"


def e14_8(x: float) -> str:
    """Fortran ``E14.8``: ``0.10000000E-01``."""
    if x == 0:
        return "0.00000000E+00"
    exponent = int(np.floor(np.log10(abs(x)))) + 1
    return f"{x / 10.0**exponent:.8f}E{exponent:+03d}".rjust(14)


def i12(n: int) -> str:
    return f"{n:12d}"


def vtp(path: pathlib.Path, t: float):
    k = np.arange(N)
    coords = np.column_stack([0.01 * k, np.full(N, 0.05 - 0.5 * t), np.zeros(N)])
    fields = [("Diameter", 1, 0.002 + 0.0002 * k),
              ("Velocity", 3, np.tile([0.0, -0.5, 0.0], (N, 1))),
              ("Angular_velocity", 3, np.column_stack([np.zeros(N), np.zeros(N), 3.0 * k]))]
    lines = ['<?xml version="1.0"?>',
             " <!-- Time =" + list_directed_real8(t) + " sec. -->",
             '<VTKFile type="PolyData" version="0.1" byte_order="BigEndian">',
             "  <PolyData>",
             '     <Piece NumberOfPoints="' + i12(N) + '"  NumberOfVerts="0" NumberOfLines ="0" '
             'NumberOfStrips="0" NumberOfPolys="0" >',
             "       <Points>",
             '         <DataArray type="Float32" Name="coordinates" NumberOfComponents="3" '
             'format="appended" offset="' + i12(0) + '" />',
             "       </Points>",
             ' <PointData Scalars="Diameter" Vectors="Velocity">']
    offset = 4 + 12 * N
    for name, comps, _ in fields:
        extra = '"  NumberOfComponents="3' if comps == 3 else ""
        lines.append(f'        <DataArray type="Float32" Name="{name}{extra}" format="appended" '
                     f'offset="{i12(offset)}" />')
        offset += 4 + 4 * comps * N
    lines += ["       </PointData>", "       <Verts> </Verts>", "       <Lines> </Lines>",
              "       <Strips> </Strips>", "       <Polys> </Polys>", "     </Piece>",
              "   </PolyData>", '   <AppendedData encoding="raw">']
    out = ("\n".join(lines) + "\n").encode() + b" _"
    for block in (coords, *(f[2] for f in fields)):
        data = np.asarray(block, ">f4").tobytes()
        out += np.array([len(data)], ">i4").tobytes() + data
    out += b"\n  </AppendedData>\n</VTKFile>\n"
    path.write_bytes(out)


def main():
    entries = []
    for frame, t in enumerate(TIMES):
        name = f"PARTICLES_{frame:04d}.vtp"
        vtp(HERE / name, t)
        entries.append(f'      <DataSet timestep="{e14_8(t)}" group="" part="0" file="{name}"/>')
    (HERE / "PARTICLES.pvd").write_text(
        '<?xml version="1.0"?>\n'
        '<VTKFile type="Collection" version="0.1" byte_order="LittleEndian">\n'
        "   <Collection>\n" + "\n".join(entries) + "\n</Collection>\n</VTKFile>\n")


if __name__ == "__main__":
    main()
