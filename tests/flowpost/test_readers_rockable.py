"""Rockable conf files: flowpost.io.readers.rockable.SOURCE on real files of Rockable's repository
(tests/data/other-codes/rockable-*/, MANIFEST there), checked against independent parses of the
text, against the contact gaps Rockable itself wrote, and on damaged copies; and the corners of
rounded polyhedra (Run.corners) against exact geometry."""

import pathlib
import shutil

import numpy as np
import pytest
from scipy.spatial import ConvexHull

from flowpost.core.quaternion import from_axis_angle, rotate
from flowpost.io import RunFileError, RunWriter, ShapeRecord, open_run
from flowpost.io.readers.rockable import SOURCE, read_shape_library
from tests.flowpost._fuzz_worker import ReaderWorker, faults

DATA = pathlib.Path(__file__).resolve().parents[1] / "data" / "other-codes"
PRISMS50 = DATA / "rockable-50-prisms"          # conf0: format 29-11-2018, conf1: 21-08-2022
PRISMS2 = DATA / "rockable-2-prisms"            # homotheties 4 (the plane) and 0.5 (the prisms)
CONFS = [PRISMS50 / "conf0", PRISMS50 / "conf1", PRISMS2 / "conf0", PRISMS2 / "conf1"]


# -- an independent reading of the text: str.split of the lines -------------------------------

def _keyword(path, kw):
    """The values of the last header line starting with ``kw`` (before Particles)."""
    values = None
    for line in path.read_text().splitlines():
        words = line.split()
        if words and words[0] == "Particles":
            break
        if words and words[0] == kw:
            values = words[1:]
    return values


def _body_rows(path):
    """The token lists of the body rows (comment rows skipped) of the Particles block."""
    lines = path.read_text().splitlines()
    start = next(i for i, line in enumerate(lines) if line.startswith("Particles "))
    n = int(lines[start].split()[1])
    rows = [line.split() for line in lines[start + 1:] if not line.startswith("#")]
    return rows[:n]


def _shp_block(path, name):
    """``{keyword: [value lines]}`` of the block of shape ``name`` in a .shp file."""
    blocks = path.read_text().split("<")[1:]
    text = next(b for b in blocks if f"name {name}\n" in b).split(">")[0]
    lines = [line.split() for line in text.splitlines() if line.strip()]
    out, k = {}, 0
    while k < len(lines):
        kw, rest = lines[k][0], lines[k][1:]
        if kw in ("nv", "ne", "nf"):
            count = int(rest[0])
            out[kw] = lines[k + 1: k + 1 + count]
            k += 1 + count
        else:
            out[kw] = rest
            k += 1
    return out


def _frame(path):
    (info,) = SOURCE.frames(path)
    return info, SOURCE.read(info)


# -- the real files ------------------------------------------------------------------------------

@pytest.mark.parametrize("conf", CONFS, ids=lambda p: f"{p.parent.name}/{p.name}")
def test_real_confs_read_as_their_text_says_walls_excluded(conf):
    rows = _body_rows(conf)
    n_driven = int(_keyword(conf, "nDriven")[0])
    bodies = rows[n_driven:]
    assert n_driven in (1, 6) and len(bodies) in (2, 50)
    info, data = _frame(conf)
    assert SOURCE.sniff(conf, conf.read_bytes()[:4096])
    assert info.n == len(bodies) and info.step is None
    assert info.time == float(_keyword(conf, "t")[0])
    # the walls' names never appear among the particles' rows
    assert {r[0] for r in rows[:n_driven]}.isdisjoint({r[0] for r in bodies})
    np.testing.assert_array_equal(data.id, np.arange(len(bodies)))
    cols = np.array([[float(x) for x in r[4:]] for r in bodies])
    np.testing.assert_array_equal(data.position, cols[:, 0:3])
    np.testing.assert_array_equal(data.velocity, cols[:, 3:6])
    np.testing.assert_allclose(data.orientation, cols[:, 9:13], rtol=0, atol=1e-12)
    np.testing.assert_array_equal(data.angular_velocity, cols[:, 13:16])
    # mass = h^3 volume density[group] (Rockable::loadConf)
    h = np.array([float(r[3]) for r in bodies])
    rho = {int(g): float(v) for g, v in
           (line.split()[1:3] for line in conf.read_text().splitlines()
            if line.startswith("density "))}
    volume = float(_shp_block(conf.parent / "Shape.shp", "Prisme")["volume"][0])
    np.testing.assert_allclose(data.mass, h**3 * volume * np.array([rho[int(r[1])] for r in bodies]),
                               rtol=1e-15)
    assert "Rockable has no unit system" in SOURCE.units_note(conf)
    assert "axes='x,z,-y' puts Y up" in SOURCE.units_note(conf)    # gravity 0 0 -9.81, a rotation
    assert any(f"nDriven {n_driven}" in note and "excluded" in note for note in SOURCE.notes(conf))


@pytest.mark.parametrize("conf", CONFS, ids=lambda p: f"{p.parent.name}/{p.name}")
def test_shapes_are_the_shp_blocks_scaled_by_the_homothety(conf):
    block = _shp_block(conf.parent / "Shape.shp", "Prisme")
    (shape,) = SOURCE.shapes(conf)                    # one shape, one homothety per folder
    h = float(_body_rows(conf)[-1][3])
    assert h == (0.5 if conf.parent == PRISMS2 else 1.0000000000000002)
    assert len(shape.vertices) == int(len(block["nv"])) == 6
    assert len(shape.edges) == len(block["ne"]) == 9
    assert len(shape.faces) == len(block["nf"]) == 5 and shape.faces.shape[1] == 4
    np.testing.assert_array_equal(shape.vertices, h * np.array(block["nv"], dtype=float))
    np.testing.assert_array_equal(shape.faces[0], [0, 1, 2, -1])       # "3 0 1 2", padded
    assert shape.sweep_radius == h * float(block["radius"][0])
    assert shape.volume == pytest.approx(h**3 * float(block["volume"][0]), rel=1e-15)
    group = int(_body_rows(conf)[-1][1])
    rho = next(float(line.split()[2]) for line in conf.read_text().splitlines()
               if line.startswith(f"density {group} "))
    mass = h**3 * float(block["volume"][0]) * rho
    np.testing.assert_allclose(shape.principal_inertia,
                               h**2 * np.array(block["I/m"], dtype=float) * mass, rtol=1e-15)
    _, data = _frame(conf)
    np.testing.assert_array_equal(data.shape, 0)


@pytest.mark.parametrize("conf", [PRISMS50 / "conf1", PRISMS2 / "conf1"],
                         ids=lambda p: p.parent.name)
def test_lab_vertices_give_the_gaps_rockable_wrote_for_its_wall_contacts(conf):
    """Rockable's Interactions rows hold, for each vertex-face contact (type 2) of body i's
    vertex isub with face jsub of body j, the gap dn between the rounded surfaces. With j the
    horizontal plane PlanXY (body 0, unrotated, its core at height z0), dn = |z_v - z0| - r_i -
    r_j: our lab vertices pos + Q (h vertex) and sweep radii h r must give the same numbers."""
    lines = conf.read_text().splitlines()
    start = next(i for i, line in enumerate(lines) if line.startswith("Interactions "))
    contacts = [line.split() for line in lines[start + 1: start + 1 + int(lines[start].split()[1])]]
    rows = _body_rows(conf)
    n_driven = int(_keyword(conf, "nDriven")[0])
    plane = rows[0]
    assert plane[0] == "PlanXY" and plane[13:17] == ["1.0000000000000000e+00"] + [
        "0.0000000000000000e+00"] * 3
    z0 = float(plane[6])
    r_plane = float(plane[3]) * float(_shp_block(conf.parent / "Shape.shp", "PlanXY")["radius"][0])
    _, data = _frame(conf)
    (shape,) = SOURCE.shapes(conf)
    lab = data.position[:, None, :] + rotate(data.orientation[:, None, :], shape.vertices[None])
    checked = 0
    for c in contacts:
        i, j, kind, isub = int(c[0]), int(c[1]), int(c[2]), int(c[3])
        if j == 0 and kind == 2 and i >= n_driven:
            z = lab[i - n_driven, isub, 2]
            assert abs(z - z0) - shape.sweep_radius - r_plane == pytest.approx(float(c[8]),
                                                                               abs=1e-9)
            checked += 1
    assert checked >= 8


def test_comment_and_disabled_rows_in_the_particles_block(tmp_path):
    """'#' rows are comments (not counted in N); a '!' row is a disabled body, counted in N and
    not loaded (Rockable::loadConf): the bodies after it move up one index."""
    lines = (PRISMS50 / "conf0").read_text().splitlines()
    start = next(i for i, line in enumerate(lines) if line.startswith("Particles "))
    body = start + 1 + 6 + 3                     # the fourth prism
    lines[body] = "!" + lines[body]
    lines.insert(start + 1 + 6, "# a comment row among the bodies")
    (tmp_path / "conf0").write_text("\n".join(lines) + "\n")
    shutil.copy(PRISMS50 / "Shape.shp", tmp_path)
    info, data = _frame(tmp_path / "conf0")
    expected = [r for r in _body_rows(PRISMS50 / "conf0")[6:]]
    del expected[3]
    assert info.n == 49
    np.testing.assert_array_equal(data.position, [[float(x) for x in r[4:7]] for r in expected])


def test_a_conf_as_exadem_writes_it(tmp_path):
    """ExaDEM's write_conf_rockable (src/io/sim_dump_writer_rockable.cpp): no density, nDriven
    written twice, bodies in its MPI ranks' order: read, without ids nor masses, with a note."""
    rows = _body_rows(PRISMS50 / "conf1")[6:9]
    text = ["Rockable 29-11-2018", "t 0.25", "dt 1e-05", "iconf 3", "periodicity 0 0 0",
            "nDriven 0", "shapeFile shape.shp", "nDriven 0", "precision 13", "Particles 3"]
    text += [" ".join(r) for r in rows]
    (tmp_path / "conf3").write_text("\n".join(text) + "\n")
    shutil.copy(PRISMS50 / "Shape.shp", tmp_path / "shape.shp")
    info, data = _frame(tmp_path / "conf3")
    assert (info.n, info.time) == (3, 0.25)
    assert data.id is None and np.all(np.isnan(data.mass))
    assert not SOURCE.keeps_order(tmp_path / "conf3") and SOURCE.keeps_order(PRISMS50 / "conf1")
    np.testing.assert_array_equal(data.position, [[float(x) for x in r[4:7]] for r in rows])
    assert np.all(np.isnan(SOURCE.shapes(tmp_path / "conf3")[0].principal_inertia))
    notes = " ".join(SOURCE.notes(tmp_path / "conf3"))
    assert "no ids" in notes and "one conf at a time" in notes and "masses unknown" in notes
    assert "no gravity" in SOURCE.units_note(tmp_path / "conf3")


def test_a_homothety_per_body_makes_a_shape_per_homothety(tmp_path):
    """Bodies of one shape with homotheties 0.5, 1 and 2 share three ShapeRecords, in the order
    the homotheties first appear, each scaled by its homothety."""
    lines = (PRISMS50 / "conf0").read_text().splitlines()
    start = next(i for i, line in enumerate(lines) if line.startswith("Particles "))
    for k, h in ((7, "0.5"), (9, "2"), (12, "0.5")):        # prisms 0, 2 and 5
        words = lines[start + k].split()
        words[3] = h
        lines[start + k] = " ".join(words)
    (tmp_path / "conf0").write_text("\n".join(lines) + "\n")
    shutil.copy(PRISMS50 / "Shape.shp", tmp_path)
    shapes = SOURCE.shapes(tmp_path / "conf0")
    _, data = _frame(tmp_path / "conf0")
    assert [s.name for s in shapes] == ["Prisme x0.5", "Prisme", "Prisme x2"]
    assert np.bincount(data.shape).tolist() == [2, 47, 1]
    assert data.shape[[0, 1, 2, 5]].tolist() == [0, 1, 2, 0]
    height = 2 * 0.31732683535398853                     # the prism's core along its body z
    for s, h in zip(shapes, (0.5, 1.0000000000000002, 2.0), strict=True):
        assert np.ptp(s.vertices[:, 2]) == pytest.approx(h * height, rel=1e-15)
        assert s.sweep_radius == pytest.approx(h * 0.010000000000000002, rel=1e-15)
    assert data.mass[0] == pytest.approx(data.mass[1] / 8, rel=1e-14)


# -- bad input ---------------------------------------------------------------------------------------

def _copy(tmp_path, conf=PRISMS50 / "conf0", shp=True):
    shutil.copy(conf, tmp_path / "conf0")
    if shp:
        shutil.copy(conf.parent / "Shape.shp", tmp_path / "Shape.shp")
    return tmp_path / "conf0"


def _error(call, *args):
    with pytest.raises(RunFileError) as info:
        call(*args)
    message = str(info.value)
    assert "\n" not in message
    return message


def test_a_missing_shape_library_is_named(tmp_path):
    conf = _copy(tmp_path, shp=False)
    message = _error(SOURCE.shapes, conf)
    assert str(conf) in message and "Shape.shp" in message and "no such file" in message
    message = _error(SOURCE.read, SOURCE.frames(conf)[0])
    assert "Shape.shp" in message


def test_an_unreadable_shape_library_is_named(tmp_path):
    conf = _copy(tmp_path, shp=False)
    (tmp_path / "Shape.shp").mkdir()                 # there, but not a file
    message = _error(SOURCE.shapes, conf)
    assert message.startswith(str(tmp_path / "Shape.shp")) and "not a file" in message
    (tmp_path / "Shape.shp").rmdir()
    (tmp_path / "Shape.shp").write_bytes(b"\x00\x01binary")
    message = _error(SOURCE.shapes, conf)
    assert message.startswith(str(tmp_path / "Shape.shp")) and "NUL" in message


def test_a_damaged_shape_library(tmp_path):
    conf = _copy(tmp_path)
    shp = tmp_path / "Shape.shp"
    text = (PRISMS50 / "Shape.shp").read_text()
    cases = {
        "ends inside": text[: text.index("nf 5") + 20],                      # truncated
        "expected a number": text.replace("radius 0.010000000000000002", "radius 0.01x"),
        "names vertex 7": text.replace("4 1 2 5 4 \n", "4 1 2 5 7 \n"),
        "preCompDone n": text.replace("name Prisme\nradius 0.010000000000000002\npreCompDone y",
                                      "name Prisme\nradius 0.010000000000000002\npreCompDone n"),
        "is not in": text.replace("name Prisme", "name Prism"),
    }
    for expected, damaged in cases.items():
        assert damaged != text, expected
        shp.write_text(damaged)
        message = _error(SOURCE.shapes, conf)
        assert expected in message and (str(shp) in message or str(conf) in message), message


def test_a_conf_truncated_in_its_particles_block(tmp_path):
    text = (PRISMS50 / "conf0").read_text()
    cut = text[: text.index("Prisme", text.index("Particles ")) + 2000]
    conf = tmp_path / "conf0"
    conf.write_text(cut)
    shutil.copy(PRISMS50 / "Shape.shp", tmp_path)
    message = _error(SOURCE.frames, conf)
    assert message.startswith(f"{conf} at line ") and "truncated" in message
    conf.write_text(cut[: cut.rindex("\n")] + "\n")          # cut at the end of a row
    message = _error(SOURCE.frames, conf)
    assert "of the 56 bodies" in message and "truncated" in message
    # cut inside the last value of the last body: 23 values still, but no end of line
    last = text.index("\nInteractions")
    assert text[last - 3: last] == "0.0"
    conf.write_text(text[: last - 1])
    message = _error(SOURCE.frames, conf)
    assert "ends inside body 56" in message and "truncated" in message


def test_damaged_confs_say_what_and_where(tmp_path):
    text = (PRISMS50 / "conf0").read_text()
    row = text.index("Prisme", text.index("Particles "))
    cases = {
        "expected 'Rockable dd-mm-yyyy'": "Rockabl" + text[8:],
        "Q.w Q.x": text[:row] + "Prisme 1 0 1.0 0 0 0" + text[text.index("\n", row):],
        "is 'abc'; expected a number": text[:row] + text[row:].replace("0.0 0.0 0.0", "abc 0.0 0.0", 1),
        "unit quaternion": text[:row] + text[row:].replace("0.3040711933595138", "0.9040711933595138", 1),
        "nDriven is 99": text.replace("nDriven 6", "nDriven 99"),
        "no 'Particles N'": text.replace("Particles 56", "Parti 56"),
        "a body row after": text.replace("Particles 56", "Particles 55"),
        "homothety -1": text[:row] + text[row:].replace("1 0 1.0000000000000002", "1 0 -1", 1),
    }
    conf = tmp_path / "conf0"
    shutil.copy(PRISMS50 / "Shape.shp", tmp_path)
    for expected, damaged in cases.items():
        assert damaged != text, expected
        conf.write_text(damaged)
        message = _error(lambda: (SOURCE.read(SOURCE.frames(conf)[0]), SOURCE.shapes(conf)))
        assert message.startswith(str(conf)) and expected in message, (expected, message)


def test_sniff_by_content():
    head = (PRISMS2 / "conf1").read_bytes()[:4096]
    assert SOURCE.sniff(pathlib.Path("anything"), head)
    for other in (b"ITEM: TIMESTEP\n0\n", b"\x89HDF\r\n", b"Rockable\n", b"t 0\ndt 1e-5\n",
                  b"redirection\ninput/\nx.conf\n", (PRISMS2 / "Shape.shp").read_bytes()[:4096]):
        assert not SOURCE.sniff(pathlib.Path("conf0"), other)


# -- corners of rounded polyhedra -----------------------------------------------------------------

def _one_body_run(path, shape, q=(1.0, 0, 0, 0), centre=(0.0, 0.0, 0.0)):
    with RunWriter(path, [shape], [0], [1.0], energy_names=()) as w:
        w.append_frame(0, 0.0, [centre], [q], [[0, 0, 0]], [[0, 0, 0]])
    return path


def _face_planes(vertices, faces):
    """Outward unit normals and offsets of the faces listed in the .shp (cross products of
    the face's own vertices, oriented away from the centroid): independent of qhull."""
    centre = vertices.mean(axis=0)
    normals, offsets = [], []
    for f in faces:
        idx = f[f >= 0]
        p = vertices[idx]
        n = np.cross(p[1] - p[0], p[2] - p[0])
        n /= np.linalg.norm(n)
        if n @ (p[0] - centre) < 0:
            n = -n
        normals.append(n)
        offsets.append(n @ p[0])
    return np.array(normals), np.array(offsets)


def _distance_is_exactly_r(points, vertices, faces, r):
    """Each point p is r from a core vertex v, and v is the point of the (convex) core nearest
    to p: (p - v).(x - v) <= 0 for every core vertex x, the condition of a projection onto a
    convex set (checking the vertices suffices, the core being their hull). So d(p, core) = r.
    ``faces`` (of the .shp) are checked to be the faces of that hull: the core is convex."""
    normals, offsets = _face_planes(vertices, faces)
    assert np.all(vertices @ normals.T - offsets <= 1e-12 * np.abs(vertices).max())
    gap = np.linalg.norm(points[:, None, :] - vertices[None], axis=2)
    nearest = vertices[np.argmin(gap, axis=1)]
    np.testing.assert_allclose(gap.min(axis=1), r, rtol=1e-12)
    outward = np.einsum("pk,pvk->pv", points - nearest, vertices[None] - nearest[:, None, :])
    assert np.all(outward <= 1e-9 * r * np.abs(vertices).max())


def _steiner_volume(vertices, faces, r):
    """Exact volume of a convex polyhedron swept by a sphere, V + S r + (sum_e L_e theta_e / 2)
    r^2 + 4/3 pi r^3 (theta_e the angle between the normals of the two faces at edge e); and
    the volume of the core, its face slabs and the flat chamfers of its edges (a triangle of
    sides r, r at angle theta_e along each edge): V + S r + sum_e L_e r^2 sin(theta_e) / 2."""
    normals, _ = _face_planes(vertices, faces)
    area, edges = 0.0, {}
    for k, f in enumerate(faces):
        idx = [int(i) for i in f[f >= 0]]
        p = vertices[idx]
        area += 0.5 * np.linalg.norm(sum(np.cross(p[i], p[(i + 1) % len(p)])
                                         for i in range(len(p))))
        for a, b in zip(idx, idx[1:] + idx[:1], strict=True):
            edges.setdefault(frozenset((a, b)), []).append(k)
    rounded = chamfers = 0.0
    for e, (f1, f2) in edges.items():
        a, b = tuple(e)
        length = np.linalg.norm(vertices[a] - vertices[b])
        theta = np.arccos(np.clip(normals[f1] @ normals[f2], -1, 1))
        rounded += length * theta / 2 * r**2
        chamfers += length * np.sin(theta) / 2 * r**2
    core = ConvexHull(vertices).volume
    return (core + area * r + rounded + 4 / 3 * np.pi * r**3, core + area * r + chamfers)


def test_corners_of_a_rockable_prism_lie_on_its_rounded_surface(tmp_path):
    (shape,) = SOURCE.shapes(PRISMS2 / "conf1")         # homothety 0.5, r = 0.0327
    r = shape.sweep_radius
    q = from_axis_angle([1.0, 2.0, 0.5], 0.7)
    centre = np.array([0.3, -1.0, 2.0])
    with open_run(_one_body_run(tmp_path / "prism.h5", shape, q, centre)) as run:
        corners = run.corners(0)[0]
        core = run.corners(0, outer=False)[0]
    np.testing.assert_allclose(core, centre + rotate(q, shape.vertices), atol=1e-14)
    body = rotate(np.array([q[0], -q[1], -q[2], -q[3]]), corners - centre)   # back to the body
    # one point per vertex (in the vertices' order), then 6 vertices x 3 faces each (a triangle
    # and two rectangles)
    assert body.shape == (6 + 18, 3)
    _distance_is_exactly_r(body, shape.vertices, shape.faces, r)
    np.testing.assert_allclose(np.linalg.norm(body[:6] - shape.vertices, axis=1), r, rtol=1e-12)
    exact, chamfered = _steiner_volume(shape.vertices, shape.faces, r)
    # the hull holds the core, its faces' slabs and the flat chamfers of its edges, and lies
    # inside the rounded body
    assert chamfered < ConvexHull(body).volume < exact
    # Rockable's own (Monte Carlo) volume of the unscaled prism is the rounded one, to 0.2 %
    block = _shp_block(PRISMS50 / "Shape.shp", "Prisme")
    v50 = np.array(block["nv"], dtype=float)
    faces = np.array([[int(x) for x in f[1:]] + [-1] * (5 - len(f)) for f in block["nf"]])
    assert _steiner_volume(v50, faces, float(block["radius"][0]))[0] == pytest.approx(
        float(block["volume"][0]), rel=2e-3)


def test_corners_of_a_rotated_cube_core_against_the_minkowski_sum(tmp_path):
    """A cube core of side a, turned in its body frame (no longer the axis-aligned box whose
    outer box the brick rule gives), swept by r. The 24 face points (8 vertices x 3 faces) span the
    cube with its edges and corners cut flat: a^3 + 6 a^2 r (the face slabs) + 12 a r^2 / 2 (a
    right triangle of legs r along each edge) + 8 r^3 / 6 (a corner tetrahedron at each
    vertex); the exact Minkowski sum is a^3 + 6 a^2 r + 3 pi a r^2 + 4/3 pi r^3. Before them, the
    8 vertices moved by r along their diagonals (points of the rounded corners)."""
    a, r = 0.02, 0.003
    signs = np.array([[x, y, z] for x in (-1, 1) for y in (-1, 1) for z in (-1, 1)], float)
    turn = from_axis_angle([0.0, 0.0, 1.0], np.radians(30))
    vertices = rotate(turn, signs * a / 2)
    faces = np.array([[i for i in range(8) if signs[i, ax] == s] for ax in range(3)
                      for s in (-1, 1)])
    faces = faces[:, [0, 1, 3, 2]]                     # around each face
    cube = ShapeRecord("cube", vertices, np.zeros((0, 2), int), faces, r,
                       a**3 + 6 * a**2 * r + 3 * np.pi * a * r**2 + 4 / 3 * np.pi * r**3,
                       np.full(3, np.nan))
    with open_run(_one_body_run(tmp_path / "cube.h5", cube)) as run:
        points = run.corners(0)[0]
    assert points.shape == (8 + 24, 3)
    _distance_is_exactly_r(points, vertices, faces, r)
    # the first 8 along each vertex's diagonal (the mean of its three face normals)
    np.testing.assert_allclose(points[:8], vertices + r * rotate(turn, signs) / np.sqrt(3),
                               rtol=0, atol=1e-15)
    chamfered = a**3 + 6 * a**2 * r + 6 * a * r**2 + 4 / 3 * r**3
    assert ConvexHull(points[8:]).volume == pytest.approx(chamfered, rel=1e-12)
    assert chamfered < ConvexHull(points).volume < cube.volume


def test_corners_of_the_library_shapes(tmp_path):
    """Every swept shape of the 50-prism library: the octahedron (four faces at each vertex)
    and the prism give points at distance r; the sphere its six axis points; a plane (one
    face, a flat core) its vertices, then each moved by r along both normals of its plane."""
    library = read_shape_library(PRISMS50 / "Shape.shp")
    assert sorted(library) == ["Octahedron", "PlanXY", "PlanXZ", "PlanYZ", "Prisme", "Sphere"]
    for name, n_points in (("Octahedron", 6 + 6 * 4), ("Prisme", 6 + 6 * 3), ("Sphere", 6),
                           ("PlanXZ", 4 + 8)):
        s = library[name]
        record = ShapeRecord(name, s.vertices, s.edges, s.faces, s.radius, s.volume,
                             np.full(3, np.nan))
        with open_run(_one_body_run(tmp_path / f"{name}.h5", record)) as run:
            points = run.corners(0)[0]
        assert len(points) == n_points, name
        if name in ("Octahedron", "Prisme"):
            _distance_is_exactly_r(points, s.vertices, s.faces, s.radius)
        elif name == "Sphere":
            np.testing.assert_allclose(np.linalg.norm(points, axis=1), s.radius, rtol=1e-15)
        else:                                          # the plane y = 0, 2.5 x 11, r = 0.0125
            np.testing.assert_array_equal(points[:4], s.vertices)
            np.testing.assert_allclose(np.abs(points[4:, 1]), s.radius, rtol=1e-15)
            np.testing.assert_allclose(np.ptp(points, axis=0), [2.5, 2 * s.radius, 11.0])


# -- damaged files, each read in a subprocess under a hang guard (tests/flowpost/_fuzz_worker.py) --

def read_rockable(trial):
    """The worker's reading of one damaged conf (tests/flowpost/_fuzz_worker.py): sniffed, its
    frame, shapes and notes; whether the values read can be."""
    path = pathlib.Path(trial["path"])
    if not SOURCE.sniff(path, path.read_bytes()[:4096]):
        return {"outcome": "not sniffed"}
    (info,) = SOURCE.frames(path)
    data = SOURCE.read(info)
    shapes = SOURCE.shapes(path)
    SOURCE.units_note(path), SOURCE.notes(path)
    q = np.linalg.norm(data.orientation, axis=1) if info.n else np.ones(1)
    return dict(outcome="read", n=info.n, finite=bool(np.all(np.isfinite(data.position))),
                unit=bool(np.allclose(q, 1.0)), n_shapes=len(shapes),
                shape_ok=bool(np.all(data.shape < len(shapes))))


@pytest.fixture(scope="module")
def worker():
    with ReaderWorker(read_rockable) as w:
        yield w


def _check(results, paths):
    """Every outcome a read of values that can be or a one-line RunFileError naming the conf or
    its Shape.shp, each within CPU_LIMIT_S of CPU time; the set of outcomes."""
    bad = []
    for r in results:
        conf = paths[r["k"]]
        bad += [(str(conf), *fault) for fault in faults(r, [conf, conf.parent / "Shape.shp"])]
        if r["outcome"] == "read":
            if not (r["finite"] and r["unit"] and r["shape_ok"] and 0 <= r["n"] <= 56):
                bad.append((str(conf), "read values that cannot be", r))
    assert not bad, f"{len(bad)} of {len(results)} trials failed: {bad[:4]}"
    return {r["outcome"] for r in results}


def _edit(lines, rng):
    lines = list(lines)
    at = int(rng.integers(len(lines)))
    op = int(rng.integers(5))
    if op == 0:
        del lines[at]
    elif op == 1:
        lines.insert(at, lines[int(rng.integers(len(lines)))])
    elif op == 2:
        lines[at] = str(rng.choice(["", "nan", "1e999", "#", "!", "Particles 3", "nDriven 2",
                                    "abc", "0.5 0.5", "<", ">", "nv 3"]))
    elif op == 3:
        words = lines[at].split() or [""]
        words[int(rng.integers(len(words)))] = str(rng.choice(["nan", "-1", "x", "1e999", "0"]))
        lines[at] = " ".join(words)
    else:
        words = lines[at].split()
        if words:
            del words[int(rng.integers(len(words)))]
        lines[at] = " ".join(words)
    return "\n".join(lines) + "\n"


def test_damaged_confs_and_libraries_never_crash_or_hang(tmp_path, worker):
    rng = np.random.default_rng(41)
    conf_bytes = (PRISMS50 / "conf0").read_bytes()
    conf_lines = conf_bytes.decode().splitlines()
    shp_lines = (PRISMS50 / "Shape.shp").read_text().splitlines()
    paths, results = [], []
    for k in range(120):
        folder = tmp_path / f"t{k:03d}"
        folder.mkdir()
        shutil.copy(PRISMS50 / "Shape.shp", folder)
        kind = k % 4
        if kind == 0:                                  # bytes of the conf changed
            data = bytearray(conf_bytes)
            for at in rng.integers(0, len(data), int(rng.integers(1, 6))):
                data[at] = int(rng.integers(256))
            (folder / "conf0").write_bytes(bytes(data))
        elif kind == 1:                                # the conf cut anywhere
            (folder / "conf0").write_bytes(conf_bytes[: int(rng.integers(len(conf_bytes)))])
        elif kind == 2:                                # lines of the conf edited
            (folder / "conf0").write_text(_edit(conf_lines, rng))
        else:                                          # lines of the library edited
            (folder / "conf0").write_bytes(conf_bytes)
            (folder / "Shape.shp").write_text(_edit(shp_lines, rng))
        paths.append(folder / "conf0")
        results.append(worker.run(k, folder / "conf0"))
    outcomes = _check(results, paths)
    assert {"read", "error"} <= outcomes, outcomes


# -- through flowpost.open_run, once the series reader is there ----------------------------------

def test_a_folder_of_confs_through_open_run(tmp_path):
    """The two confs of the 50 prisms (format 29-11-2018 at t = 0, Rockable's output in format
    21-08-2022 at t = 2.39999 s) as one run: the same 50 bodies matched by their index, the
    times of the files, and corners on the prisms' rounded surfaces in flowpost's axes."""
    for name in ("conf0", "conf1", "Shape.shp"):
        shutil.copy(PRISMS50 / name, tmp_path)
    rows = _body_rows(PRISMS50 / "conf1")[6:]
    cols = np.array([[float(x) for x in r[4:]] for r in rows])
    flip = np.array([[1.0, 0, 0], [0, 0, 1.0], [0, -1.0, 0]])      # --axes x,z,-y
    with open_run(tmp_path, axes="x,z,-y") as run:
        assert (run.n_frames, run.n_particles) == (2, 50)
        np.testing.assert_allclose(run.time, [0.0, 2.39999])
        fr = run.frame(1)
        np.testing.assert_allclose(fr.position, cols[:, 0:3] @ flip.T, rtol=0, atol=1e-15)
        np.testing.assert_allclose(fr.velocity, cols[:, 3:6] @ flip.T, rtol=0, atol=1e-15)
        np.testing.assert_allclose(run.mass, 1.0000000000000002**3 * 0.1214885806101087
                                   * 0.01097, rtol=1e-12)
        corners = run.corners(1)
        (shape,) = run.shapes
    assert corners.shape == (50, 6 + 18, 3)
    # back in each body's frame (the file's axes, then the conjugate of its quaternion): r away
    q = cols[:, 9:13] / np.linalg.norm(cols[:, 9:13], axis=1, keepdims=True)
    conj = q * [1, -1, -1, -1]
    body = rotate(conj[:, None, :], corners @ flip - cols[:, None, 0:3])
    _distance_is_exactly_r(body.reshape(-1, 3), shape.vertices, shape.faces, shape.sweep_radius)
