"""Deposit metrics on synthetic deposits of known geometry (Fig. 3 definitions)."""

from __future__ import annotations

import math

import numpy as np
import pytest

from flowpost.deposit import (
    DepositMetrics,
    deposit_metrics,
    main_mass,
    run_deposit_metrics,
    substrate_height,
)


def lattice(x, y, z):
    return np.stack(np.meshgrid(x, y, z, indexing="ij"), -1).reshape(-1, 3)


def box_deposit(x0=0.3, length=0.5, height=0.06, width=0.24, step=0.01):
    return lattice(np.arange(x0, x0 + length + step / 2, step), np.arange(0, height + step / 2, step),
                   np.arange(-width / 2, width / 2 + step / 2, step))


def test_box_deposit_extents_and_centre():
    final = box_deposit()
    # released from the same box moved 0.8 m up and 0.9 m back (a shift, same shape)
    initial = final + [-0.9, 0.8, 0.0]
    m = deposit_metrics(final, initial)
    assert isinstance(m, DepositMetrics)
    # front at x0 + length = 0.8 m; transition at 0
    assert m.runout == pytest.approx(0.8)
    assert m.length == pytest.approx(0.5)
    assert m.width == pytest.approx(0.24)
    assert m.height == pytest.approx(0.06)
    # uniform lattice symmetric about its mid-plane: x_cm = x0 + L/2
    assert m.x_cm == pytest.approx(0.55)
    # centre of mass drops 0.8 m over 0.9 m of travel
    assert m.travel_angle_deg == pytest.approx(math.degrees(math.atan2(0.8, 0.9)))
    # top of the released mass: y = 0.06 + 0.8 = 0.86 at x from -0.6 to -0.1 (the first in argmax
    # order is the lowest x, -0.6); front point (0.8, y = 0): drop 0.86 over 1.4 m
    assert m.fahrboeschung_deg == pytest.approx(math.degrees(math.atan2(0.86, 1.4)))
    assert m.n_deposit == len(final)


def test_transition_line_shifts_runout_only():
    final = box_deposit()
    m0 = deposit_metrics(final, final + [-1, 1, 0])
    m1 = deposit_metrics(final, final + [-1, 1, 0], transition_x=0.1)
    assert m1.runout == pytest.approx(m0.runout - 0.1)
    assert m1.length == pytest.approx(m0.length)


def test_wedge_deposit():
    # A triangular prism: height h(x) = H (1 - (x - x0) / L) on [x0, x0 + L], width W. Its centroid
    # in x is that of the triangle (x0, 0), (x0, H), (x0 + L, 0): x0 + L / 3.
    x0, length, height, width, step = 0.2, 0.6, 0.12, 0.3, 0.004
    g = box_deposit(x0, length, height, width, step)
    inside = g[:, 1] <= height * (1 - (g[:, 0] - x0) / length) + 1e-12
    wedge = g[inside]
    m = deposit_metrics(wedge, wedge - [1.0, -1.0, 0.0], radius=0.01)
    assert m.runout == pytest.approx(x0 + length)
    assert m.length == pytest.approx(length)
    assert m.width == pytest.approx(width)
    assert m.height == pytest.approx(height)
    # lattice discretisation error of the centroid is below one step
    assert m.x_cm == pytest.approx(x0 + length / 3, abs=step)


def test_stray_particles_do_not_move_the_extents():
    final = box_deposit()
    initial = final + [-0.9, 0.8, 0.0]
    ref = deposit_metrics(final, initial)
    # a lone brick far ahead, a pair of bricks off to the side, one high above the pile
    strays = np.array([[1.5, 0.0, 0.0], [0.5, 0.0, 0.6], [0.51, 0.0, 0.6], [0.5, 0.4, 0.0]])
    m = deposit_metrics(np.vstack([final, strays]), np.vstack([initial, strays + [-1, 1, 0]]))
    for name in ("runout", "length", "width", "height", "x_cm", "travel_angle_deg"):
        assert getattr(m, name) == pytest.approx(getattr(ref, name)), name
    assert m.n_deposit == len(final)


def test_kept_mask_excludes_particles():
    final = box_deposit()
    kept = final[:, 0] < 0.6  # only the rear part may form the deposit
    m = deposit_metrics(final, final + [-1, 1, 0], kept=kept)
    assert m.runout == pytest.approx(0.59)


def test_height_on_the_slope_is_above_the_substrate():
    # a 45 deg slope: substrate at x = -0.2 is y = 0.2; a point 0.05 above it
    pts = np.array([[-0.2, 0.25, 0.0], [-0.19, 0.24, 0.0], [0.0, 0.01, 0.0]])
    assert substrate_height(pts[:, 0], 45.0) == pytest.approx([0.2, 0.19, 0.0])
    m = deposit_metrics(pts, pts + [-1, 1, 0], radius=0.5, slope_angle_deg=45.0)
    assert m.height == pytest.approx(0.05)
    m_flat = deposit_metrics(pts, pts + [-1, 1, 0], radius=0.5)
    assert m_flat.height == pytest.approx(0.25)


def test_vertices_and_masses_are_used():
    centres = np.array([[0.0, 0.0, 0.0], [0.02, 0.0, 0.0]])
    half = np.array([[-0.01, 0, 0], [0.01, 0, 0], [0, 0.005, 0.004], [0, -0.005, -0.004]])
    points = centres[:, None, :] + half
    mass = np.array([3.0, 1.0])
    m = deposit_metrics(centres, centres - [1, -1, 0], points=points, mass=mass)
    assert m.runout == pytest.approx(0.03)
    assert m.length == pytest.approx(0.04)
    assert m.width == pytest.approx(0.008)
    # (3 * 0 + 1 * 0.02) / 4
    assert m.x_cm == pytest.approx(0.005)


def test_main_mass_picks_largest_group():
    c = np.array([[0, 0, 0], [5, 0, 0], [5.01, 0, 0], [5.02, 0, 0]], dtype=float)
    assert main_mass(c, 0.03).tolist() == [False, True, True, True]
    assert not main_mass(c, 0.03, kept=np.zeros(4, bool)).any()


@pytest.mark.parametrize("kwargs, match", [
    ({"centres": np.zeros((3, 2))}, "centres"),
    ({"initial_centres": np.zeros((2, 3))}, "initial_centres"),
    ({"kept": np.ones(3)}, "kept"),
    ({"kept": np.zeros(3, bool)}, "no particle"),
    ({"mass": -np.ones(3)}, "mass"),
    ({"points": np.zeros((3, 8, 2))}, "points"),
    ({"radius": 0.0}, "radius"),
])
def test_bad_input(kwargs, match):
    args = {"centres": np.zeros((3, 3)), "initial_centres": np.ones((3, 3))}
    args.update(kwargs)
    with pytest.raises(ValueError, match=match):
        deposit_metrics(**args)


def test_run_deposit_metrics_matches_direct_call(tmp_path):
    from flowpost.data import make_run_file
    from flowpost.io import open_run

    path = make_run_file(tmp_path / "r.h5", n_frames=4, n_particles=60, seed=3)
    with open_run(path) as run:
        m = run_deposit_metrics(run, radius=0.2)
        corners = run.corners(-1)
        first = run.corners(0)
        mass = run.mass
        pos0, pos1 = run.frame(0).position, run.frame(-1).position
    assert m.n_deposit == 60
    assert m.runout == pytest.approx(corners[..., 0].max())
    assert m.width == pytest.approx(corners[..., 2].max() - corners[..., 2].min())
    assert m.x_cm == pytest.approx(np.average(pos1[:, 0], weights=mass))
    # the synthetic bricks move only along +X: the centre of mass does not drop (0 degrees)
    assert m.travel_angle_deg == pytest.approx(0.0, abs=1e-9)
    top = first.reshape(-1, 3)[np.argmax(first[..., 1])]
    front = corners.reshape(-1, 3)[np.argmax(corners[..., 0])]
    assert m.fahrboeschung_deg == pytest.approx(
        math.degrees(math.atan2(top[1] - front[1], front[0] - top[0])))
    assert np.isfinite(pos0).all()


def test_main_mass_matches_the_naive_search():
    from tests.flowpost import naive

    rng = np.random.default_rng(0)
    for trial in range(5):
        c = rng.random((120, 3)) * [0.5, 0.1, 0.3]
        kept = rng.random(120) > 0.1
        for radius in (0.02, 0.04):
            np.testing.assert_array_equal(main_mass(c, radius, kept),
                                          naive.main_mass(c, radius, kept),
                                          err_msg=f"trial {trial}, radius {radius}")


# -- the groups of linked particles: cells and union-find, against the listed links -------------

ROOT = __import__("pathlib").Path(__file__).resolve().parents[2]


def groups_from_links(centres, radius):
    """The groups as the deposit metrics first computed them: every link listed by
    ``cKDTree.query_pairs`` (O(N^2) links for a dense cloud), then
    ``scipy.sparse.csgraph.connected_components``."""
    from scipy.sparse import coo_matrix
    from scipy.sparse.csgraph import connected_components
    from scipy.spatial import cKDTree

    n = len(centres)
    pairs = cKDTree(centres).query_pairs(radius, output_type="ndarray")
    graph = coo_matrix((np.ones(len(pairs)), (pairs[:, 0], pairs[:, 1])), shape=(n, n))
    count, labels = connected_components(graph, directed=False)
    return labels, count


def clouds(seed):
    """Clouds that stress the cells: uniform, on a lattice whose spacing is the radius (links
    decided by the last bit of a squared distance), with duplicates, a dense blob with strays,
    and clusters so far apart that the cells' coordinates lose their rounding."""
    rng = np.random.default_rng(seed)
    n = int(rng.integers(2, 600))
    yield "uniform", rng.random((n, 3)) * rng.uniform(0.05, 0.6, 3), 0.03
    grid = np.stack(np.meshgrid(*[np.arange(6)] * 3, indexing="ij"), -1).reshape(-1, 3)
    lattice = grid[rng.random(len(grid)) < 0.55] * 0.01 + rng.uniform(-1, 1, 3)
    yield "lattice", lattice, 0.01
    dup = rng.random((n, 3)) * 0.2
    yield "duplicates", np.vstack([dup, dup[: n // 2]]), 0.02
    blob = np.vstack([rng.random((2000, 3)) * 0.01, rng.random((30, 3)) * 2.0])
    yield "blob and strays", blob, 0.03
    far = np.vstack([rng.random((50, 3)) * 0.05, rng.random((50, 3)) * 0.05 + 3e8])
    yield "clusters 3e8 m apart", far, 0.03
    farther = np.vstack([rng.random((50, 3)) * 0.05, rng.random((50, 3)) * 0.05 + 1e14])
    yield "clusters 1e14 m apart", farther, 0.03


@pytest.mark.parametrize("seed", range(8))
def test_linked_groups_equal_the_listed_links(seed):
    from flowpost.fronts.eviction import linked_groups

    for name, centres, radius in clouds(seed):
        labels, count = linked_groups(centres, radius)
        want, want_count = groups_from_links(centres, radius)
        assert count == want_count, name
        np.testing.assert_array_equal(labels, want, err_msg=name)


def test_main_mass_equals_the_listed_links_on_random_clouds_with_candidates():
    rng = np.random.default_rng(11)
    for trial in range(40):
        n = int(rng.integers(1, 500))
        c = rng.random((n, 3)) * rng.uniform(0.05, 0.5, 3)
        kept = rng.random(n) > 0.3
        for radius in (0.01, 0.03):
            got = main_mass(c, radius, kept)
            want = np.zeros(n, bool)
            index = np.flatnonzero(kept)
            if len(index):
                labels, _ = groups_from_links(c[index], radius)
                want[index[labels == np.argmax(np.bincount(labels))]] = True
            np.testing.assert_array_equal(got, want, err_msg=f"trial {trial}, radius {radius}")


@pytest.mark.parametrize("name", ["packing-600-seed0-934454dd81dd6f8c.npz",
                                  "state-6300-seed0.npz"])
def test_main_mass_on_the_committed_packings(name):
    from flowpost.fronts.eviction import linked_groups

    centres = np.load(ROOT / "examples" / "packings" / name)["position"]
    for radius in (0.008, 0.012, 0.016, 0.03):
        labels, count = linked_groups(centres, radius)
        want, want_count = groups_from_links(centres, radius)
        assert count == want_count, radius
        np.testing.assert_array_equal(labels, want, err_msg=str(radius))
    # and the main mass of the naive breadth-first search (a distance matrix: 600 bricks only)
    if len(centres) <= 1000:
        for radius in (0.012, 0.03):
            np.testing.assert_array_equal(main_mass(centres, radius),
                                          naive_main_mass(centres, radius))


def naive_main_mass(centres, radius):
    from tests.flowpost import naive

    return naive.main_mass(centres, radius)


def test_a_dense_cloud_is_one_group_without_listing_its_links():
    """200,000 centres in a 2 cm cube with a 3 cm link: every pair is linked, 2e10 links that
    the listed-links method would hold (hundreds of GB); the cells link them in O(N)."""
    from flowpost.fronts.eviction import linked_groups

    c = np.random.default_rng(3).random((200_000, 3)) * 0.02
    labels, count = linked_groups(c, 0.03)
    assert count == 1 and not labels.any()
    assert main_mass(c, 0.03).all()


def test_linked_groups_of_nothing_and_bad_input():
    from flowpost.fronts.eviction import linked_groups

    labels, count = linked_groups(np.zeros((0, 3)), 0.03)
    assert count == 0 and labels.shape == (0,)
    with pytest.raises(ValueError, match="radius"):
        linked_groups(np.zeros((3, 3)), -1.0)
    with pytest.raises(ValueError, match="centres"):
        linked_groups(np.zeros((3, 2)), 0.03)


def test_run_deposit_metrics_of_a_frame_selection(tmp_path):
    from flowpost.data import make_run_file
    from flowpost.io import open_run

    path = make_run_file(tmp_path / "r.h5", n_frames=6, n_particles=80, seed=4)
    with open_run(path) as run:
        m = run_deposit_metrics(run, radius=0.2, frames=[1, 3])
        want = deposit_metrics(run.frame(3).position, run.frame(1).position,
                               points=run.corners(3), initial_points=run.corners(1),
                               mass=run.weights, radius=0.2,
                               transition_x=float(run.scene.get("transition_x", 0.0)),
                               slope_angle_deg=run.scene.get("slope_angle_deg"))
        assert m == want
        assert run_deposit_metrics(run, radius=0.2) == run_deposit_metrics(
            run, radius=0.2, frames=range(6))
        with pytest.raises(ValueError, match="frames"):
            run_deposit_metrics(run, frames=[2, 9])


def test_a_cell_that_is_not_linked_whole_goes_to_the_k_d_tree(monkeypatch):
    """The kernel checks, not assumes, that a cell's centres are all linked: given cells too wide
    for the radius it gives up, and the groups come from the k-d tree's links, the same."""
    from flowpost.fronts import _eviction_kernels, eviction

    c = np.array([[0.0, 0.0, 0.0], [0.05, 0.0, 0.0], [0.07, 0.0, 0.0]])
    cell = np.zeros((3, 3), dtype=np.int64)
    _, _, ok = _eviction_kernels.linked_labels(c, cell, np.arange(3), 0.03)
    assert not ok
    monkeypatch.setattr(eviction, "CELL_SIDE", 10.0)
    rng = np.random.default_rng(5)
    centres = rng.random((300, 3)) * 0.3
    labels, count = eviction.linked_groups(centres, 0.02)
    want, want_count = groups_from_links(centres, 0.02)
    assert count == want_count > 1
    np.testing.assert_array_equal(labels, want)
