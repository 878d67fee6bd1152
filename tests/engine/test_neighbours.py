import pathlib

import numpy as np
from scipy.optimize import linprog

from flowpost.core import quaternion as quat
from flowpost.engine.dem._neighbour_kernels import build_pairs, obb_separated
from flowpost.engine.dem.contacts import pair_contacts
from flowpost.engine.dem.shapes import brick
from flowpost.engine.dem.system import TABLE1_BRICK_BRICK, TABLE1_BRICK_SUBSTRATE, System
from flowpost.engine.dem.walls import Plane

EXAMPLES = pathlib.Path(__file__).resolve().parents[2] / "examples"


def _boxes_intersect_lp(xa, Ra, ea, xb, Rb, eb):
    """Twin of the separating-axis test: is there a point y inside both boxes? Each box is
    |R^T (y - x)| <= e, six linear inequalities; ask linprog for any feasible y."""
    A, b = [], []
    for x, R, e in ((xa, Ra, ea), (xb, Rb, eb)):
        for k in range(3):
            A.append(R[:, k])
            b.append(e[k] + R[:, k] @ x)
            A.append(-R[:, k])
            b.append(e[k] - R[:, k] @ x)
    res = linprog(np.zeros(3), A_ub=np.array(A), b_ub=np.array(b), bounds=[(None, None)] * 3,
                  method="highs")
    return res.status == 0


def test_obb_test_against_linear_programming_twin():
    rng = np.random.default_rng(5)
    e = np.array([0.0155, 0.004, 0.0075])
    agree = {True: 0, False: 0}
    for _ in range(300):
        Ra = quat.to_matrix(quat.normalise(rng.normal(size=4)))
        Rb = quat.to_matrix(quat.normalise(rng.normal(size=4)))
        xb = rng.uniform(-0.04, 0.04, 3)
        inter = _boxes_intersect_lp(np.zeros(3), Ra, e, xb, Rb, e)
        assert obb_separated(np.zeros(3), Ra, e, xb, Rb, e) == (not inter)
        agree[inter] += 1
    assert agree[True] > 20 and agree[False] > 20


def test_verlet_list_holds_every_touching_pair_during_a_flow():
    # Bricks dropped in a heap: at every check, each pair in contact (brute force over all
    # pairs) must be in the Verlet list, although the list is built on oriented boxes and only
    # rebuilt when a point of a body has moved by skin / 2.
    rng = np.random.default_rng(2)
    shape = brick()
    n = 40
    pos = np.column_stack([rng.uniform(-0.03, 0.03, n), 0.01 + 0.012 * np.arange(n),
                           rng.uniform(-0.02, 0.02, n)])
    q = quat.normalise(rng.normal(size=(n, 4)))
    w = rng.normal(scale=30.0, size=(n, 3))
    s = System([shape], np.zeros(n, dtype=np.int64), pos, q, np.zeros((n, 3)), w,
               [Plane([0, 0, 0], [0, 1, 0])], TABLE1_BRICK_BRICK, TABLE1_BRICK_SUBSTRATE, 5e-6)
    touching_seen = 0
    for _ in range(12):
        s.advance(1500)
        listed = {tuple(p) for p in s.pairs.tolist()}
        for i in range(n):
            for j in range(i + 1, n):
                if np.linalg.norm(s.pos[i] - s.pos[j]) > 2 * shape.bounding_radius:
                    continue
                c = pair_contacts(shape, s.pos[i], s.quat[i], shape, s.pos[j], s.quat[j])
                if len(c.feature):
                    touching_seen += 1
                    assert (i, j) in listed
    assert touching_seen > 20
    assert s.rebuilds > 3


def test_oriented_list_is_shorter_than_bounding_spheres():
    # Flat bricks side by side in a layer: bounding spheres (radius 17 mm) reach far beyond the
    # 8 mm height, so the sphere list holds the next layers too; boxes do not.
    shape = brick()
    g = np.stack(np.meshgrid(np.arange(6) * 0.032, np.arange(6) * 0.0085, np.arange(6) * 0.016,
                             indexing="ij"), axis=-1).reshape(-1, 3)
    n = len(g)
    rot = np.tile(np.eye(3), (n, 1, 1))
    ext = np.tile(shape.half_extents + shape.sweep_radius, (n, 1))
    brad = np.full(n, shape.bounding_radius)
    boxes = build_pairs(g, brad, 0.002, rot, ext)
    huge = np.tile([1.0, 1.0, 1.0], (n, 1))  # boxes that never reject: the sphere list
    spheres = build_pairs(g, brad, 0.002, rot, huge)
    assert len(boxes) < 0.6 * len(spheres)
    # Face neighbours (gaps of 1 mm along x and z, 0.5 mm along y) are kept.
    kept = {tuple(p) for p in boxes.tolist()}
    assert (0, 1) in kept  # next along z


def test_wall_grid_finds_the_pairs_of_every_body_against_every_element():
    """Case B's triangulated slope (thousands of elements): the gridded wall list equals the
    list of every body against every element, and both the NumPy twin's distances."""
    from flowpost.engine import load_scenario
    from flowpost.engine.dem._neighbour_kernels import build_wall_pairs
    from flowpost.engine.dem.walls import compile_walls

    from .naive import wall_pairs

    sc = load_scenario(EXAMPLES / "case-B.toml")
    wa = compile_walls(sc.walls)
    assert len(wa.wtype) > 1000
    rng = np.random.default_rng(4)
    # bodies over the rough slope and the plane, most within a few mm of the surface
    n = 3000
    x = rng.uniform(-1.4, 1.4, n)
    z = rng.uniform(-0.6, 0.6, n)
    y = np.where(x < 0, -x, 0.0) + rng.uniform(-0.02, 0.04, n)
    pos = np.stack([x, y, z], axis=1)
    brad = np.full(n, brick().bounding_radius)
    skin = 0.002
    active = np.ones(len(wa.wtype), dtype=bool)
    active[rng.choice(len(active), 50, replace=False)] = False  # removed elements stay out
    grid, goff = build_wall_pairs(pos, brad, skin, wa.wtype, wa.wdata, active, wa.lo, wa.hi, 0)
    every, eoff = build_wall_pairs(pos, brad, skin, wa.wtype, wa.wdata, active, wa.lo, wa.hi,
                                   10**9)
    assert len(every) > 5 * n  # bodies near the mesh reach several elements each
    np.testing.assert_array_equal(grid, every)
    np.testing.assert_array_equal(goff, eoff)
    some = rng.choice(n, 40, replace=False)
    expect = wall_pairs(pos[some], brad[some], skin, wa.wtype, wa.wdata, active)
    got = [(int(np.flatnonzero(some == b)[0]), int(w)) for b, w in grid if b in some]
    assert sorted(got) == sorted(expect) and len(expect) > 40
