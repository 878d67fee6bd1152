"""The VTK reader (flowpost.io.readers.vtk) on DEM codes' files: real MercuryDPM self-test output
and files written in the exact formats of Yade, LIGGGHTS, ExaDEM and MFIX
(tests/data/other-codes/*/make_files.py, whose docstrings give every value).

Each expected value comes from the file itself, read here by a small parser of its own (XML
through ElementTree, legacy ASCII by tokens, ExaDEM's base64/zlib blocks and MFIX's raw
big-endian blocks decoded by hand), or from the formula the generator wrote into it; never from
the reader under test. Damaged files (truncated, bytes changed, lines edited) are read in a
subprocess under a hang guard (tests/flowpost/_fuzz_worker.py): each is read or refused with a
one-line RunFileError naming the file, within 2 s of CPU time, never a traceback, a crash or a
hang.
"""

import base64
import math
import os
import pathlib
import re
import shutil
import tracemalloc
import xml.etree.ElementTree as ET
import zlib

import numpy as np
import pytest

from flowpost.io import RunFileError
from flowpost.io.readers.source import FrameInfo
from flowpost.io.readers.vtk import SOURCE
from tests.flowpost._fuzz_worker import ReaderWorker, faults

DATA = pathlib.Path(__file__).resolve().parents[1] / "data" / "other-codes"
YADE = DATA / "yade-vtkrecorder"
EXPORTER = DATA / "yade-vtkexporter"
LIGGGHTS = DATA / "liggghts-customvtk"
MERCURY = DATA / "mercurydpm-selftest"
MERCURY_SERIES = DATA / "mercurydpm-vtu"
EXADEM = DATA / "exadem-pvtp"
MFIX = DATA / "mfix-des"


def _read(path):
    path = pathlib.Path(path)
    (info,) = SOURCE.frames(path)
    return info, SOURCE.read(info)


# -- independent parsers ---------------------------------------------------------------------


def _xml_ascii(path):
    """Points and point data of an ASCII XML file, by ElementTree: (points, {name: array})."""
    root = ET.parse(path).getroot()
    piece = root.find(".//Piece")
    n = int(piece.get("NumberOfPoints"))

    def values(el):
        comps = int(el.get("NumberOfComponents", "1"))
        kind = {"Float32": np.float32, "Float64": np.float64}.get(el.get("type"), np.float64)
        v = np.array(el.text.split(), kind) if el.text and el.text.split() else np.empty(0)
        return v.reshape(n, comps) if comps > 1 else v

    points = values(piece.find("Points/DataArray"))
    arrays = {el.get("Name"): values(el) for el in piece.findall("PointData/DataArray")}
    return points, arrays


def _legacy_ascii(path):
    """Points and point arrays of a legacy ASCII file (SCALARS, VECTORS and FIELD arrays)."""
    words = pathlib.Path(path).read_text().split()
    k = words.index("POINTS")
    n = int(words[k + 1])
    kind = np.float32 if words[k + 2] == "float" else np.float64
    points = np.array(words[k + 3:k + 3 + 3 * n], kind).reshape(n, 3)
    arrays = {}
    k = words.index("POINT_DATA") + 2 if "POINT_DATA" in words else len(words)
    while k < len(words):
        kw = words[k]
        if kw == "SCALARS":
            name = words[k + 1]
            k += 6                                   # SCALARS name type 1 LOOKUP_TABLE default
            arrays[name], k = np.array(words[k:k + n], float), k + n
        elif kw == "VECTORS":
            name = words[k + 1]
            k += 3
            arrays[name], k = np.array(words[k:k + 3 * n], float).reshape(n, 3), k + 3 * n
        elif kw == "FIELD":
            k += 3
        elif kw == "METADATA":
            k += 3                                   # METADATA INFORMATION 0
        else:                                        # a FIELD array: name comps tuples type
            name, comps, tuples = kw, int(words[k + 1]), int(words[k + 2])
            k += 4
            a = np.array(words[k:k + comps * tuples], float)
            arrays[name], k = (a.reshape(tuples, comps) if comps > 1 else a), k + comps * tuples
    return points, arrays


_TYPES = {"Float64": "<f8", "Float32": "<f4", "Int32": "<i4", "Int64": "<i8", "UInt64": "<u8",
          "UInt8": "u1"}


def _exadem_arrays(path):
    """ExaDEM's inline base64 zlib blocks, decoded: {name: array} (positions under "")."""
    text = pathlib.Path(path).read_text()
    out = {}
    for m in re.finditer(r'<DataArray type="(\w+)" Name="([^"]*)"\s*(?:NumberOfComponents="(\d+)")?'
                         r' *format="binary">\s*(\S+)', text):
        vtype, name, comps, blob = m.group(1), m.group(2), int(m.group(3) or 1), m.group(4)
        header = np.frombuffer(base64.b64decode(blob[:44]), "<u8")
        assert header[0] == 1
        packed = base64.b64decode(blob[44:].rstrip("=") + "=" * (-len(blob[44:].rstrip("=")) % 4))
        raw = zlib.decompress(packed[:header[3]])
        a = np.frombuffer(raw, _TYPES[vtype])
        out[name] = a.reshape(-1, comps) if comps > 1 else a
    return out


def _mfix_blocks(path):
    """MFIX's raw big-endian appended blocks, in order: coordinates, then the point arrays."""
    data = pathlib.Path(path).read_bytes()
    pos = data.index(b"_", data.index(b"<AppendedData")) + 1
    names = re.findall(rb'Name="(\w+)"', data[:data.index(b"<AppendedData")])
    out = {}
    for name in names:
        nbytes = int(np.frombuffer(data[pos:pos + 4], ">i4")[0])
        out[name.decode()] = np.frombuffer(data[pos + 4:pos + 4 + nbytes], ">f4").astype(float)
        pos += 4 + nbytes
    return out


# -- recognising files ---------------------------------------------------------------------------


def test_sniff_by_content(tmp_path):
    for path in (YADE / "default" / "3d-spheres.1000.vtu", EXPORTER / "flow-spheres-00000000.vtk",
                 LIGGGHTS / "legacy-binary" / "dump1000.vtk", LIGGGHTS / "pvtu" / "dump1000.pvtu",
                 EXADEM / "exadem_0000010000.pvtp", MFIX / "PARTICLES.pvd",
                 MERCURY / "NozzleSelfTestParticle_5.vtu"):
        renamed = tmp_path / "renamed.txt"           # the content decides, not the name
        shutil.copy(path, renamed)
        assert SOURCE.sniff(renamed, renamed.read_bytes()[:4096]), path
    not_vtk = {"dump": b"ITEM: TIMESTEP\n0\nITEM: NUMBER OF ATOMS\n1\n",
               "csv": b"X,Y,Z,r\n0,0,0,1\n", "hdf5": b"\x89HDF\r\n\x1a\n" + bytes(100),
               "multiblock": b'<?xml version="1.0"?>\n<VTKFile type="vtkMultiBlockDataSet">',
               "empty": b"", "other-xml": b'<?xml version="1.0"?>\n<svg></svg>'}
    for name, head in not_vtk.items():
        assert not SOURCE.sniff(tmp_path / name, head), name


# -- MercuryDPM: real self-test files -------------------------------------------------------------


@pytest.mark.parametrize("name", ["NozzleSelfTestParticle_5.vtu",
                                  "TriangleWallSelfTestParticle_5.vtu",
                                  "MovingWallsInfiniteWallParticle_139.vtu",
                                  "2020/TriangleWallSelfTestParticle_5.vtu"])
def test_mercurydpm_real_particle_files(name):
    path = MERCURY / name
    points, arrays = _xml_ascii(path)
    stated = float(re.search(rb"<!-- time ([0-9.eE+-]+)-->", path.read_bytes()[:200]).group(1))
    info, data = _read(path)
    assert SOURCE.role(path) == "particles"
    assert info.n == len(points) and info.time == stated
    assert info.step is None                     # Particle_<n>: n counts the files written
    np.testing.assert_array_equal(data.position, points)
    np.testing.assert_array_equal(data.velocity, arrays["Velocity"])
    np.testing.assert_array_equal(data.radius, arrays["Radius"])
    if "Id" in arrays:
        np.testing.assert_array_equal(data.id, arrays["Id"].astype(np.int64))
    else:
        assert data.id is None                   # the 2020 writer had no Id: matched by order
    if "AngularVelocity" in arrays:
        np.testing.assert_array_equal(data.angular_velocity, arrays["AngularVelocity"])
    else:
        assert data.angular_velocity is None
    assert data.mass is None and data.orientation is None


def test_mercurydpm_real_file_values():
    """Numbers read off the files by eye: the nozzle's first particle, the moving wall's one."""
    _, d = _read(MERCURY / "NozzleSelfTestParticle_5.vtu")
    np.testing.assert_allclose(d.position[0], [23.351, -14.1767, -3.90333], rtol=1e-6)
    np.testing.assert_allclose(d.angular_velocity[2], [-270.297, 127.306, -562.373], rtol=1e-6)
    np.testing.assert_allclose(d.radius, 0.008)
    info, d = _read(MERCURY / "MovingWallsInfiniteWallParticle_139.vtu")
    assert info.time == pytest.approx(62.8319)
    np.testing.assert_allclose(d.velocity, [[-0.0488008, 0, -0.100885]], rtol=1e-6)


@pytest.mark.parametrize("name", ["TriangleWallSelfTestWall_0.vtu",
                                  "MovingWallsInfiniteWallWall_139.vtu",
                                  "MovingWallsInfiniteWallInteraction_139.vtu"])
def test_mercurydpm_walls_and_interactions_are_not_particles(name, tmp_path):
    path = MERCURY / name
    assert SOURCE.role(path) == "walls"
    with pytest.raises(RunFileError, match="not particles") as e:
        SOURCE.frames(path)
    assert str(path) in str(e.value)
    # by content too: the same files under names that say nothing
    plain = tmp_path / "frame_7.vtu"
    shutil.copy(path, plain)
    assert SOURCE.role(plain) == "walls"
    kind = "contacts" if "Interaction" in name else "walls"
    with pytest.raises(RunFileError, match=f"holds {kind}"):
        SOURCE.read(FrameInfo(plain, 0, None, None, 1))


# -- Yade VTKRecorder ---------------------------------------------------------------------------


def _yade_default(it):
    k = np.arange(8)
    p0 = np.column_stack([0.01 * (k % 2), 0.01 * ((k // 2) % 2), 0.005 + 0.01 * (k // 4)])
    r = 0.004 + 0.0001 * k
    v = np.column_stack([np.full(8, 1.0), 0.1 * k, np.full(8, -0.5)])
    w = np.column_stack([np.zeros(8), 10.0 + k, np.zeros(8)])
    return p0 + v * it * 1e-5, r, v, w, 2600.0 * 4.0 / 3.0 * np.pi * r**3


@pytest.mark.parametrize("it", [1000, 2000, 3000])
def test_yade_vtkrecorder_spheres(it):
    path = YADE / "default" / f"3d-spheres.{it}.vtu"
    info, d = _read(path)
    position, radius, v, w, mass = _yade_default(it)
    assert (info.n, info.step, info.time) == (8, it, None)    # the iteration, from the name
    np.testing.assert_allclose(d.position, position, atol=1e-8)   # points are float32
    np.testing.assert_allclose(d.radius, radius, rtol=1e-15)
    np.testing.assert_allclose(d.velocity, v, rtol=1e-15)
    np.testing.assert_allclose(d.angular_velocity, w, rtol=1e-15)
    np.testing.assert_allclose(d.mass, mass, rtol=1e-15)
    np.testing.assert_array_equal(d.id, np.arange(2, 10))      # bodies 0, 1 are facets
    assert d.id.dtype == np.int64                              # Yade writes ids as doubles


def test_yade_facets_and_interactions_are_not_particles(tmp_path):
    for name, kind in (("3d-facets.1000.vtu", "walls"), ("3d-intrs.1000.vtp", "contacts")):
        path = YADE / "default" / name
        assert SOURCE.role(path) == "walls"
        plain = tmp_path / f"x{name[-4:]}"           # the content says so as well
        shutil.copy(path, plain)
        assert SOURCE.role(plain) == "walls"
        with pytest.raises(RunFileError, match=f"holds {kind}, not particles"):
            SOURCE.frames(plain)


@pytest.mark.parametrize("it", [0, 500, 1000])
def test_yade_vtkrecorder_ascii_without_ids(it):
    path = YADE / "ascii-noids" / f"flow-spheres.{it}.vtu"
    points, arrays = _xml_ascii(path)
    info, d = _read(path)
    assert (info.n, info.step) == (5, it)
    assert d.id is None                        # no 'id' recorder: a series matches by order
    np.testing.assert_array_equal(d.position, points)
    np.testing.assert_array_equal(d.radius, arrays["radii"])
    np.testing.assert_array_equal(d.velocity, arrays["linVelVec"])
    np.testing.assert_array_equal(d.angular_velocity, arrays["angVelVec"])
    k = np.arange(5)                          # and the generator's formula
    np.testing.assert_allclose(d.position[:, 0], 0.02 * k + 0.2 * k * it * 2e-5, atol=1e-8)
    np.testing.assert_allclose(d.radius, 0.003)


# -- Yade export.VTKExporter -----------------------------------------------------------------------


@pytest.mark.parametrize("s", [0, 1, 2])
def test_yade_vtkexporter_legacy(s):
    path = EXPORTER / f"flow-spheres-{s:08d}.vtk"
    points, arrays = _legacy_ascii(path)
    info, d = _read(path)
    assert info.n == 4
    assert info.step is None and info.time is None    # -<n>.vtk is a snapshot counter
    np.testing.assert_array_equal(d.position, points)
    for key, name in (("radius", "radius"), ("velocity", "vel"), ("angular_velocity", "angVel"),
                      ("mass", "mass")):
        np.testing.assert_array_equal(getattr(d, key), arrays[name])
    np.testing.assert_array_equal(d.id, [0, 1, 2, 3])
    k = np.arange(4)
    np.testing.assert_allclose(d.position[:, 2], 0.2 - 0.001 * s * (1 + k), rtol=1e-6)
    np.testing.assert_allclose(d.mass, 2600 * 4 / 3 * np.pi * (0.01 + 0.001 * k) ** 3, rtol=1e-5)


def test_yade_vtkexporter_facets_and_interactions():
    for name in ("flow-facets-00000000.vtk", "flow-intrs-00000000.vtk"):
        assert SOURCE.role(EXPORTER / name) == "walls"
        with pytest.raises(RunFileError, match="not particles"):
            SOURCE.frames(EXPORTER / name)


# -- LIGGGHTS dump custom/vtk ---------------------------------------------------------------------


def _liggghts(ids, step):
    ids = np.asarray(ids, float)
    t = step * 1e-5
    position = np.column_stack([0.004 * ids + 0.5 * t, np.full(len(ids), 0.01),
                                np.full(len(ids), 0.02) - 0.2 * t])
    radius = 0.0015 + 0.0001 * ids
    return position, radius, 2500.0 * 4.0 / 3.0 * np.pi * radius**3


@pytest.mark.parametrize("step", [1000, 2000])
def test_liggghts_legacy_ascii(step):
    path = LIGGGHTS / "legacy" / f"dump{step}.vtk"
    points, arrays = _legacy_ascii(path)
    info, d = _read(path)
    assert (info.n, info.step, info.time) == (6, step, None)
    np.testing.assert_array_equal(d.id, arrays["id"].astype(int))
    assert sorted(d.id) == [1, 2, 3, 4, 5, 6] and list(d.id) != [1, 2, 3, 4, 5, 6]  # unsorted
    np.testing.assert_array_equal(d.position, points)
    np.testing.assert_array_equal(d.velocity, arrays["v"])
    np.testing.assert_array_equal(d.angular_velocity, arrays["omega"])
    position, radius, mass = _liggghts(d.id, step)
    np.testing.assert_allclose(d.position, position, atol=1e-8)
    np.testing.assert_allclose(d.radius, radius, rtol=1e-12)
    np.testing.assert_allclose(d.mass, mass, rtol=1e-9)
    np.testing.assert_allclose(d.angular_velocity[:, 2], 5.0 * d.id)


def test_liggghts_empty_frame_and_box():
    info, d = _read(LIGGGHTS / "legacy" / "dump0.vtk")     # before fix insert/pack
    assert (info.n, info.step) == (0, 0) and d.position.shape == (0, 3)
    for box in (LIGGGHTS / "legacy" / "dumpboundingBox_0.vtk",
                LIGGGHTS / "pvtu" / "dumpboundingBox_1000.vtr"):
        assert SOURCE.sniff(box, box.read_bytes()[:4096])
        assert SOURCE.role(box) == "walls"


def test_liggghts_legacy_binary_unstructured():
    info, d = _read(LIGGGHTS / "legacy-binary" / "dump1000.vtk")
    assert (info.n, info.step) == (6, 1000)
    position, radius, mass = _liggghts(d.id, 1000)
    np.testing.assert_allclose(d.position, position, atol=1e-8)
    np.testing.assert_allclose(d.radius, radius, rtol=1e-12)
    np.testing.assert_allclose(d.velocity, np.tile([0.5, 0, -0.2], (6, 1)))


@pytest.mark.parametrize("step", [1000, 2000])
def test_liggghts_parallel_pvtu(step):
    path = LIGGGHTS / "pvtu" / f"dump{step}.pvtu"
    info, d = _read(path)
    assert (info.n, info.step) == (6, step)
    assert set(d.id[:3]) == {1, 3, 5} and set(d.id[3:]) == {2, 4, 6}   # process 0, then 1
    position, radius, _ = _liggghts(d.id, step)
    np.testing.assert_allclose(d.position, position, atol=1e-8)
    np.testing.assert_allclose(d.radius, radius, rtol=1e-12)
    assert [p.name for p in SOURCE.members(path)] == [f"dump{step}_0.vtu", f"dump{step}_1.vtu"]


def test_parallel_file_with_a_missing_piece(tmp_path):
    shutil.copytree(LIGGGHTS / "pvtu", tmp_path / "pvtu")
    (tmp_path / "pvtu" / "dump1000_1.vtu").unlink()
    path = tmp_path / "pvtu" / "dump1000.pvtu"
    with pytest.raises(RunFileError, match=r"Piece 1.*dump1000_1\.vtu, which does not exist"):
        SOURCE.frames(path)


# -- ExaDEM -----------------------------------------------------------------------------------


@pytest.mark.parametrize("step", [10000, 20000])
def test_exadem_pvtp(step):
    path = EXADEM / f"exadem_{step:010d}.pvtp"
    info, d = _read(path)
    assert (info.n, info.step, info.time) == (6, step, None)
    pieces = [_exadem_arrays(EXADEM / f"exadem_{step:010d}" / f"{r:09d}.vtp") for r in (0, 1)]
    raw = {k: np.concatenate([p[k] for p in pieces]) for k in pieces[0]}
    np.testing.assert_array_equal(d.id, raw["id"].astype(np.int64))
    np.testing.assert_array_equal(d.position, raw[""])
    np.testing.assert_array_equal(d.velocity, raw["velocity"])
    np.testing.assert_array_equal(d.angular_velocity, raw["vrot"])
    np.testing.assert_array_equal(d.radius, raw["radius"])
    np.testing.assert_array_equal(d.mass, raw["mass"])
    # ExaDEM's quaternion is (w, x, y, z): a turn of 0.1 i rad about z for particle id i
    i = d.id.astype(float)
    np.testing.assert_allclose(d.orientation, np.column_stack(
        [np.cos(0.05 * i), 0 * i, 0 * i, np.sin(0.05 * i)]), atol=1e-15)
    np.testing.assert_allclose(d.position[:, 2], 3.0 - (i + 1) * step * 1e-5, rtol=1e-14)
    assert SOURCE.role(EXADEM / f"exadem_{step:010d}" / "box.vtp") == "walls"


# -- MFIX-DEM -------------------------------------------------------------------------------


def test_mfix_vtp_raw_big_endian():
    path = MFIX / "PARTICLES_0001.vtp"
    blocks = _mfix_blocks(path)
    info, d = _read(path)
    assert info.time == pytest.approx(0.01) and info.step is None    # the Time comment
    np.testing.assert_array_equal(d.position, blocks["coordinates"].reshape(5, 3))
    np.testing.assert_array_equal(d.radius, blocks["Diameter"] / 2)  # a diameter, halved
    np.testing.assert_array_equal(d.velocity, blocks["Velocity"].reshape(5, 3))
    np.testing.assert_array_equal(d.angular_velocity, blocks["Angular_velocity"].reshape(5, 3))
    assert d.id is None
    np.testing.assert_allclose(d.radius, (0.002 + 0.0002 * np.arange(5)) / 2, rtol=1e-7)


def test_mfix_pvd_collection():
    path = MFIX / "PARTICLES.pvd"
    assert SOURCE.role(path) == "particles"
    infos = SOURCE.frames(path)
    stamps = [float(s) for s in re.findall(r'timestep="([^"]+)"', path.read_text())]
    assert [i.time for i in infos] == stamps == [0.0, 0.01, 0.02]
    assert [i.key for i in infos] == [0, 1, 2] and all(i.n == 5 for i in infos)
    assert all(i.file == path and i.step is None for i in infos)
    for i, info in enumerate(infos):
        d = SOURCE.read(info)
        np.testing.assert_allclose(d.position[:, 1], 0.05 - 0.5 * 0.01 * i, rtol=1e-6)
    assert [p.name for p in SOURCE.members(path)] == [f"PARTICLES_{k:04d}.vtp" for k in range(3)]


def test_pvd_parts_walls_and_errors(tmp_path):
    """A ParaView collection of two parts a time (particles and a wall): the wall part is left
    out; a collection of walls only, a missing file, a bad timestep are refused."""
    for name in ("PARTICLES_0000.vtp", "PARTICLES_0001.vtp"):
        shutil.copy(MFIX / name, tmp_path / name)
    shutil.copy(MERCURY / "MovingWallsInfiniteWallWall_139.vtu", tmp_path / "plate.vtu")

    def pvd(name, entries):
        sets = "".join(f'<DataSet timestep="{t}" part="{p}" file="{f}"/>' for t, p, f in entries)
        (tmp_path / name).write_text(f'<?xml version="1.0"?><VTKFile type="Collection" '
                                     f'version="0.1"><Collection>{sets}</Collection></VTKFile>')
        return tmp_path / name

    two = pvd("two.pvd", [(0.5, 0, "PARTICLES_0000.vtp"), (0.5, 1, "plate.vtu"),
                          (1.5, 0, "PARTICLES_0001.vtp"), (1.5, 1, "plate.vtu")])
    infos = SOURCE.frames(two)
    assert [(i.time, i.n) for i in infos] == [(0.5, 5), (1.5, 5)]
    assert len(SOURCE.read(infos[1]).position) == 5
    walls = pvd("walls.pvd", [(0, 0, "plate.vtu")])
    assert SOURCE.role(walls) == "walls"
    with pytest.raises(RunFileError, match="lists no particle file"):
        SOURCE.frames(walls)
    with pytest.raises(RunFileError, match="DataSet 0.*gone.vtp, which does not exist"):
        SOURCE.frames(pvd("missing.pvd", [(0, 0, "gone.vtp")]))
    with pytest.raises(RunFileError, match="timestep is 'soon'"):
        SOURCE.frames(pvd("bad.pvd", [("soon", 0, "PARTICLES_0000.vtp")]))


# -- times and steps from field data, names -------------------------------------------------------


def test_time_value_and_cycle_field_data(tmp_path):
    import pyvista as pv

    mesh = pv.PolyData(np.array([[0.0, 0.0, 0.0], [1.0, 0.0, 0.0]]))
    mesh.point_data["radius"] = [0.1, 0.2]
    mesh.field_data["TimeValue"] = [0.25]
    mesh.field_data["CYCLE"] = [77]
    for name in ("a_123.vtp", "a_123.vtk"):
        mesh.save(tmp_path / name)
        info, d = _read(tmp_path / name)
        # the recorded time and step, not the name's 123
        assert (info.time, info.step) == (0.25, 77), name
        np.testing.assert_array_equal(d.radius, [0.1, 0.2])


def test_a_diameter_is_halved_and_radius_wins(tmp_path):
    import pyvista as pv

    mesh = pv.PolyData(np.zeros((3, 3)) + np.arange(3)[:, None])
    mesh.point_data["diameter"] = [2.0, 4.0, 6.0]
    mesh.save(tmp_path / "d.vtp")
    np.testing.assert_array_equal(_read(tmp_path / "d.vtp")[1].radius, [1.0, 2.0, 3.0])
    mesh.point_data["Radius"] = [0.5, 0.5, 0.5]
    mesh.save(tmp_path / "r.vtp")
    np.testing.assert_array_equal(_read(tmp_path / "r.vtp")[1].radius, [0.5, 0.5, 0.5])


# -- bad values ---------------------------------------------------------------------------------


def _ascii_vtu(tmp_path, name, points, **arrays):
    n = len(points)
    out = ['<?xml version="1.0"?>', '<VTKFile type="UnstructuredGrid" version="0.1">',
           f'<UnstructuredGrid><Piece NumberOfPoints="{n}" NumberOfCells="0"><PointData>']
    for key, values in arrays.items():
        values = np.asarray(values, float)
        comps = 1 if values.ndim == 1 else values.shape[1]
        out.append(f'<DataArray type="Float64" Name="{key}" NumberOfComponents="{comps}" '
                   f'format="ascii">{" ".join(map(repr, values.ravel().tolist()))}</DataArray>')
    out.append('</PointData><Points><DataArray type="Float64" NumberOfComponents="3" '
               f'format="ascii">{" ".join(map(repr, np.ravel(points).tolist()))}</DataArray>'
               "</Points><Cells>"
               '<DataArray type="Int32" Name="connectivity" format="ascii"></DataArray>'
               '<DataArray type="Int32" Name="offsets" format="ascii"></DataArray>'
               '<DataArray type="UInt8" Name="types" format="ascii"></DataArray>'
               "</Cells></Piece></UnstructuredGrid></VTKFile>")
    (tmp_path / name).write_text("\n".join(out))
    return tmp_path / name


@pytest.mark.parametrize("arrays, message", [
    ({"radius": [0.1, -0.1]}, r"array 'radius'.*point 1 is -0.1; expected > 0"),
    ({"radius": [0.1, 0.1], "id": [4, 4]}, "id 4 appears twice"),
    ({"radius": [0.1, 0.1], "id": [1, 2.5]}, "point 1 is 2.5; expected an integer id"),
    ({"radius": [0.1, 0.1], "velocity": [[0, 0, 0], [np.nan, 0, 0]]},
     "array 'velocity'.*point 1 is"),
    ({"radius": [0.1, 0.1], "orient": [[1, 0, 0, 0], [2, 0, 0, 0]]}, "norm 2; expected 1"),
    ({"radius": [0.1, 0.1], "mass": [1.0, -1.0]}, "expected a mass >= 0"),
])
def test_bad_values_are_refused(tmp_path, arrays, message):
    path = _ascii_vtu(tmp_path, "bad.vtu", [[0, 0, 0], [1, 0, 0]], **arrays)
    with pytest.raises(RunFileError, match=message) as e:
        _read(path)
    assert str(e.value).startswith(str(path)) and "\n" not in str(e.value)


def test_non_finite_position_and_huge_counts(tmp_path, monkeypatch):
    path = _ascii_vtu(tmp_path, "nan.vtu", [[0, 0, 0], [1, np.inf, 0]], radius=[0.1, 0.1])
    with pytest.raises(RunFileError, match="point 1 is .*expected a finite position"):
        _read(path)
    # a count no file of this size can hold is refused before VTK allocates it: VTK's reader is
    # never started, and the refusal allocates nothing of the count's size (tracemalloc sees
    # numpy's buffers and Python's objects; 60 million points of float32 are 720 MB)
    import flowpost.io.readers.vtk as vtk_reader

    def vtk_started(path, fmt):
        raise AssertionError(f"VTK's reader was started on {path}")

    monkeypatch.setattr(vtk_reader, "_vtk_read", vtk_started)
    text = (MERCURY / "MovingWallsInfiniteWallParticle_139.vtu").read_text()
    (tmp_path / "huge.vtu").write_text(text.replace('NumberOfPoints="1"',
                                                    'NumberOfPoints="900000000000"'))
    legacy = (LIGGGHTS / "legacy" / "dump1000.vtk").read_text()
    (tmp_path / "huge.vtk").write_text(legacy.replace("POINTS 6 float", "POINTS 60000000 float"))
    for name, message in (("huge.vtu", "NumberOfPoints is 900000000000"),
                          ("huge.vtk", "POINTS.*60000000")):
        tracemalloc.start()
        try:
            with pytest.raises(RunFileError, match=message):
                _read(tmp_path / name)
            peak = tracemalloc.get_traced_memory()[1]
        finally:
            tracemalloc.stop()
        assert peak < 4e6, (name, peak)


def test_a_cell_that_overruns_its_section_is_refused(tmp_path):
    """VTK's legacy reader would read past the cell array's end: refused before it reads."""
    legacy = (LIGGGHTS / "legacy" / "dump1000.vtk").read_text()
    path = tmp_path / "cells.vtk"
    path.write_text(legacy.replace("1 5 \n", "9 5 \n"))
    with pytest.raises(RunFileError, match="VERTICES.*cell 5 claims 9 points past the end"):
        SOURCE.role(path)


def test_legacy_string_arrays(tmp_path):
    """A string array (LIGGGHTS' 'element') is skipped in an ASCII legacy file; a binary one,
    whose strings cannot be walked over, is refused by name."""
    import vtk

    pts = vtk.vtkPoints()
    for i in range(3):
        pts.InsertNextPoint(i, 0, 0)
    pd = vtk.vtkPolyData()
    pd.SetPoints(pts)
    element, radius = vtk.vtkStringArray(), vtk.vtkDoubleArray()
    element.SetName("element")
    radius.SetName("radius")
    for name in ("Si", "O x", ""):
        element.InsertNextValue(name)
        radius.InsertNextValue(0.25)
    pd.GetPointData().AddArray(element)
    pd.GetPointData().AddArray(radius)
    for binary in (False, True):
        path = tmp_path / f"s{int(binary)}.vtk"
        w = vtk.vtkPolyDataWriter()
        w.SetFileName(str(path))
        w.SetInputData(pd)
        w.SetFileTypeToBinary() if binary else w.SetFileTypeToASCII()
        w.Write()
        if binary:
            with pytest.raises(RunFileError, match="data type is 'string'"):
                _read(path)
        else:
            np.testing.assert_array_equal(_read(path)[1].radius, [0.25] * 3)


# -- damaged files, in a subprocess ----------------------------------------------------------------

SCALE = float(os.environ.get("FLOWPOST_FUZZ_SCALE", "1"))
SEED = int(os.environ.get("FLOWPOST_FUZZ_SEED", "2012"))


def read_vtk(trial):
    """The worker's reading of one damaged file (tests/flowpost/_fuzz_worker.py): sniffed,
    its role, and every frame's particle count."""
    path = pathlib.Path(trial["path"])
    if not SOURCE.sniff(path, path.read_bytes()[:4096]):
        return {"outcome": "not vtk"}
    if SOURCE.role(path) != "particles":
        return {"outcome": "walls"}
    return {"outcome": "read", "counts": [len(SOURCE.read(info).position)
                                          for info in SOURCE.frames(path)]}


# (file, members that the trials may damage instead, n particles per frame)
_FUZZED = [
    (YADE / "default" / "3d-spheres.1000.vtu", 8),
    (YADE / "ascii-noids" / "flow-spheres.500.vtu", 5),
    (EXPORTER / "flow-spheres-00000001.vtk", 4),
    (LIGGGHTS / "legacy" / "dump1000.vtk", 6),
    (LIGGGHTS / "legacy-binary" / "dump1000.vtk", 6),
    (LIGGGHTS / "pvtu" / "dump1000.pvtu", 6),
    (MERCURY / "NozzleSelfTestParticle_5.vtu", 3),
    (EXADEM / "exadem_0000010000.pvtp", 6),
    (MFIX / "PARTICLES_0001.vtp", 5),
    (MFIX / "PARTICLES.pvd", 5),
]
_GARBAGE = [b"", b"nan", b"1e999", b"-1", b"abc", b"99999999999", b"<", b'">', b"0x10"]


def _damage(data: bytes, rng) -> bytes:
    op = rng.integers(3)
    if op == 0:                                           # truncated
        return data[:int(rng.integers(len(data)))]
    if op == 1:                                           # bytes changed
        out = bytearray(data)
        for at in rng.integers(0, len(data), int(rng.integers(1, 6))):
            out[at] = int(rng.integers(256))
        return bytes(out)
    lines = data.split(b"\n")                             # a line edited
    at = int(rng.integers(len(lines)))
    edit = rng.integers(4)
    if edit == 0:
        del lines[at]
    elif edit == 1:
        lines.insert(at, lines[int(rng.integers(len(lines)))])
    elif edit == 2:
        lines[at] = _GARBAGE[int(rng.integers(len(_GARBAGE)))]
    else:
        words = lines[at].split(b" ")
        words[int(rng.integers(len(words)))] = _GARBAGE[int(rng.integers(len(_GARBAGE)))]
        lines[at] = b" ".join(words)
    return b"\n".join(lines)


def test_damaged_files_are_read_or_refused(tmp_path):
    rng = np.random.default_rng(SEED)
    bad, outcomes, k = [], set(), 0
    per_file = max(1, round(9 * SCALE))
    with ReaderWorker(read_vtk, preload=("pyvista",)) as worker:
        for original, n in _FUZZED:
            for _ in range(per_file):
                trial = tmp_path / f"t{k}"
                shutil.copytree(original.parent, trial, ignore=shutil.ignore_patterns("*.py"))
                target = trial / original.name
                members = [trial / p.relative_to(original.parent)
                           for p in SOURCE.members(original)]
                if members and rng.random() < 0.5:        # a piece or a file of the collection
                    target = members[int(rng.integers(len(members)))]
                target.write_bytes(_damage(target.read_bytes(), rng))
                path = trial / original.name
                r = worker.run(k, path)
                outcomes.add(r["outcome"])
                # the message may name the damaged piece rather than the collection
                bad += [(str(path), *fault) for fault in faults(r, [trial])]
                if r["outcome"] == "read" and any(c != n for c in r["counts"]):
                    # damage that VTK cannot see changes values, never the particle count...
                    # unless it hit a count that still fits; say which
                    if not all(0 <= c <= 10 * n for c in r["counts"]):
                        bad.append((str(path), f"read {r['counts']} particles; wrote {n}"))
                k += 1
    assert not bad, bad[:5]
    assert {"read", "error"} <= outcomes, outcomes     # the trials found damage, and missed some


# -- whole series through open_run ------------------------------------------------------------------


def _open(path, **kw):
    import flowpost

    return flowpost.open_run(path, **kw)


def test_series_of_yade_spheres_leaves_walls_out():
    run = _open(YADE / "default", dt=1e-5)
    assert (run.n_frames, run.n_particles) == (3, 8)
    np.testing.assert_allclose(run.time, [0.01, 0.02, 0.03])
    assert "3d-facets" in run.series_note and "3d-intrs" in run.series_note
    position, *_ = _yade_default(3000)
    np.testing.assert_allclose(run.frame(2).position, position, atol=1e-8)


def test_series_of_liggghts_dumps_matches_ids():
    run = _open(LIGGGHTS / "legacy", dt=1e-5)
    assert (run.n_frames, run.n_particles) == (3, 6)
    np.testing.assert_allclose(run.time, [0.0, 0.01, 0.02])
    assert list(run.particles_per_frame) == [0, 6, 6]
    position, *_ = _liggghts(np.arange(1, 7), 2000)          # rows in id order
    np.testing.assert_allclose(run.frame(2).position, position, atol=1e-8)


def test_series_of_mercurydpm_files_times_from_their_comments():
    run = _open(MERCURY_SERIES)
    assert (run.n_frames, run.n_particles) == (3, 4)
    np.testing.assert_allclose(run.time, [0.0, 0.005, 0.01])
    assert list(run.particles_per_frame) == [4, 4, 3]          # particle 3 deleted


def test_series_of_exadem_pvtp_files():
    run = _open(EXADEM, dt=1e-5)
    assert (run.n_frames, run.n_particles) == (2, 6)
    np.testing.assert_allclose(run.time, [0.1, 0.2])


def test_series_of_a_pvd_and_of_a_pvtu_pattern():
    run = _open(MFIX / "PARTICLES.pvd")
    assert (run.n_frames, run.n_particles) == (3, 5)
    np.testing.assert_allclose(run.time, [0.0, 0.01, 0.02])
    run = _open(str(LIGGGHTS / "pvtu" / "dump*.pvtu"), dt=1e-5)
    assert (run.n_frames, run.n_particles) == (2, 6)


def test_series_of_vtkexporter_snapshots_needs_a_frame_interval():
    run = _open(EXPORTER, frame_interval=0.001)
    assert (run.n_frames, run.n_particles) == (3, 4)
    np.testing.assert_allclose(run.time, [0.0, 0.001, 0.002])
    np.testing.assert_allclose(run.frame(2).position[:, 2],
                               0.2 - 0.002 * (1 + np.arange(4)), rtol=1e-6)
    assert math.isclose(run.frame(0).velocity[3, 2], -4.0)
