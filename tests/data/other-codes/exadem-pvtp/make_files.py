"""Write the ExaDEM ParaView files of this folder: ``python make_files.py``.

ExaDEM (Apache-2.0) publishes no particle output, so these files are written here byte for byte
as its writer writes them: ``ParaviewWriteTools::write_particles`` of exaNBody
(src/io/include/exanb/io/write_paraview.h and vtk_writer_binary.h at commit
d94494be4078cdafb7da9c937e18092e597e1535 of github.com/Collab4exaNBody/exaNBody), called by
ExaDEM's ``dump_data_paraview`` (data/config/config_iteration_dump.msp at commit
0d0dc656266dc8c969f6177b2ce294b4a3dbafbc of github.com/Collab4exaNBody/exaDEM):

- ``exadem_<step %010d>.pvtp``: the summary (``PPolyData``, ``header_type="UInt64"``, the
  ``PPointData`` attributes spelled ``Scalar``/``Vector``, a ``PPoints`` array without a name),
  one ``<Piece Source="exadem_<step>/<rank %09d>.vtp"/>`` per MPI process;
- ``exadem_<step>/<rank>.vtp``: ``binary_mode: true`` (the default): each array zlib-compressed
  in one block, its header (4 ``uint64``: 1 block, raw size, 0, compressed size) and its data
  base64-encoded separately without padding, then ``=`` and ``==`` appended (as the writer does);
  the particles as one poly-vertex cell (``NumberOfVerts="1"``, ``Int64`` connectivity, an ASCII
  ``offsets`` of one value); positions ``Float64`` in an array named ``""``;
- ``exadem_<step>/box.vtp``: the domain, 8 points and 6 quadrilaterals, written once.

Fields: ExaDEM's default list (``processor_id``, ``radius``, ``type``, ``velocity``, ``id``,
``orient``, ``stress``) plus ``vrot`` and ``mass`` (``write_paraview_generic_fields: fields:
[..., "vrot", "mass"]``), in the order of the grid's field set. ``orient`` is the quaternion
(w, x, y, z), body to lab (ExaDEM places a vertex at ``centre + Q * v``).

Steps 10000 and 20000 (``dt`` 1e-5 s: t = 0.1, 0.2 s), two processes: ids 2, 0, 1 on rank 0 and
5, 3, 4 on rank 1 (the order of the grid's cells). Particle id i = 0..5::

    position = (1.0 i, 2.0, 3.0) + (0, 0, -(i + 1)) t  m     velocity = (0, 0, -(i + 1))  m/s
    radius = 0.5  m     mass = 2500 * 4/3 pi 0.5^3  kg     vrot = (0.5 i, 0, 0)  rad/s
    orient = (cos(0.05 i), 0, 0, sin(0.05 i))   (a turn of 0.1 i rad about z)
    type = 0     stress = diag(i, 0, 0)     processor_id = the rank
"""

import base64
import math
import pathlib
import shutil
import zlib

import numpy as np

HERE = pathlib.Path(__file__).resolve().parent
DT = 1e-5
RANKS = ([2, 0, 1], [5, 3, 4])
S2, S4, S6, S8, S10 = (" " * k for k in (2, 4, 6, 8, 10))


def b64(raw: bytes) -> str:
    """base-n's ``encode_b64``: no padding."""
    return base64.b64encode(raw).decode().rstrip("=")


def binary(values: np.ndarray) -> str:
    raw = np.ascontiguousarray(values).tobytes()
    packed = zlib.compress(raw, -1)
    header = np.array([1, len(raw), 0, len(packed)], "<u8").tobytes()
    return S10 + b64(header) + "=" + b64(packed) + "=="


def fields(ids, rank, step):
    ids = np.asarray(ids)
    t = step * DT
    half = 0.05 * ids
    stress = np.zeros((len(ids), 9))
    stress[:, 0] = ids
    return [  # (name, VTK type, components, values)
        ("processor_id", "Int32", 1, np.full(len(ids), rank, "<i4")),
        ("radius", "Float64", 1, np.full(len(ids), 0.5)),
        ("type", "UInt8", 1, np.zeros(len(ids), "u1")),
        ("velocity", "Float64", 3,
         np.column_stack([np.zeros(len(ids)), np.zeros(len(ids)), -(ids + 1.0)])),
        ("id", "UInt64", 1, ids.astype("<u8")),
        ("orient", "Float64", 4, np.column_stack([np.cos(half), np.zeros(len(ids)),
                                                  np.zeros(len(ids)), np.sin(half)])),
        ("stress", "Float64", 9, stress),
        ("vrot", "Float64", 3, np.column_stack([0.5 * ids, np.zeros(len(ids)),
                                                np.zeros(len(ids))])),
        ("mass", "Float64", 1, np.full(len(ids), 2500.0 * 4.0 / 3.0 * math.pi * 0.5**3)),
    ], np.column_stack([1.0 * ids, np.full(len(ids), 2.0), 3.0 - (ids + 1.0) * t])


def piece(path, ids, rank, step):
    arrays, position = fields(ids, rank, step)
    n = len(ids)
    out = ['<?xml version="1.0"?>',
           '<VTKFile type="PolyData" version="1.0" byte_order="LittleEndian" header_type="UInt64" '
           'compressor="vtkZLibDataCompressor">',
           S2 + "<PolyData>",
           S4 + f'<Piece  NumberOfPoints="{n}" NumberOfVerts="1" NumberOfLines="0" '
                'NumberOfStrips="0" NumberOfPolys="0">',
           S6 + "<PointData>"]
    for name, vtype, comps, values in arrays:
        extra = f' NumberOfComponents="{comps}"' if comps > 1 else ""
        out += [S8 + f'<DataArray type="{vtype}" Name="{name}"{extra} format="binary">',
                binary(values), S8 + "</DataArray>"]
    out += [S6 + "</PointData>", S6 + "<CellData>", S6 + "</CellData>", S6 + "<Points>",
            S8 + '<DataArray type="Float64" Name=""  NumberOfComponents="3" format="binary">',
            binary(position.astype("<f8")), S8 + "</DataArray>",
            S6 + "</Points>", S6 + "<Verts>",
            S8 + '<DataArray type="Int64" Name="connectivity" format="binary">',
            binary(np.arange(n, dtype="<i8")), S8 + "</DataArray>",
            S8 + '<DataArray type="Int64" Name="offsets"  format="ascii">', S10 + str(n),
            S8 + "</DataArray>",
            S6 + "</Verts>", S4 + "</Piece>", S2 + "</PolyData>", "</VTKFile>", ""]
    path.write_text("\n".join(out))


def summary(path, subdir, step):
    arrays, _ = fields([0], 0, step)
    scalars = ", ".join(a[0] for a in arrays if a[2] == 1)
    vectors = ", ".join(a[0] for a in arrays if a[2] > 1)
    out = ['<?xml version="1.0"?>',
           S2 + '<VTKFile type="PPolyData" version="1.0" byte_order="LittleEndian" '
                'header_type="UInt64" compressor="vtkZLibDataCompressor">',
           S4 + '<PPolyData GhostLevel="0">',
           S4 + f'<PPointData Scalar="{scalars}" Vector="{vectors}">']
    for name, vtype, comps, _ in arrays:
        extra = f' NumberOfComponents="{comps}"' if comps > 1 else ""
        out.append(S6 + f'<PDataArray type="{vtype}" Name="{name}"{extra}/>')
    out += [S4 + "</PPointData>", S4 + "<PPoints>",
            S6 + '<PDataArray type="Float64" NumberOfComponents="3"/>', S4 + "</PPoints>"]
    out += [S4 + f'<Piece Source="{subdir}/{rank:09d}.vtp"/>' for rank in range(len(RANKS))]
    out += [S2 + "</PPolyData>", "</VTKFile>", ""]
    path.write_text("\n".join(out))


def box(path):
    corners = [(0, 0, 0), (10, 0, 0), (10, 10, 0), (0, 10, 0),
               (0, 0, 10), (10, 0, 10), (10, 10, 10), (0, 10, 10)]
    out = ['<?xml version="1.0"?>',
           '<VTKFile type="PolyData" version="1.0" byte_order="LittleEndian" >',
           S2 + "<PolyData>",
           S4 + '<Piece NumberOfPoints="8" NumberOfVerts="0" NumberOfLines="0" NumberOfStrips="0" '
                'NumberOfPolys="6">',
           S6 + "<Points>", S8 + '<DataArray type="Float32" NumberOfComponents="3" format="ascii">',
           S10 + " ".join(f"{c[0]} {c[1]} {c[2]}" for c in corners),
           S8 + "</DataArray>", S6 + "</Points>", S6 + "<Polys>",
           S8 + '<DataArray type="Int32" Name="connectivity" format="ascii">',
           S10 + "0 1 2 3 4 5 6 7 0 1 5 4 2 3 7 6 0 4 7 3 1 2 6 5", S8 + "</DataArray>",
           S8 + '<DataArray type="Int32" Name="offsets" format="ascii"> ', S10 + "4 8 12 16 20 24",
           S8 + "</DataArray>", S6 + "</Polys>", S4 + "</Piece>", S2 + "</PolyData>",
           "</VTKFile>", ""]
    path.write_text("\n".join(out))


def main():
    for step in (10000, 20000):
        name = f"exadem_{step:010d}"
        shutil.rmtree(HERE / name, ignore_errors=True)
        (HERE / name).mkdir()
        summary(HERE / f"{name}.pvtp", name, step)
        for rank, ids in enumerate(RANKS):
            piece(HERE / name / f"{rank:09d}.vtp", ids, rank, step)
        box(HERE / name / "box.vtp")


if __name__ == "__main__":
    main()
