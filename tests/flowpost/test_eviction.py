import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from flowpost.fronts.eviction import evict_isolated
from tests.flowpost import naive


def test_planted_isolated_particles_are_exactly_the_evicted_ones():
    rng = np.random.default_rng(0)
    # a dense block: 2000 centres in a 0.2 m cube have a nearest neighbour ~ 0.013 m away < 0.03 m
    block = rng.uniform(0.0, 0.2, size=(2000, 3))
    # planted loners: at least 0.5 m from the block and from each other
    loners = np.array([[1.0, 0, 0], [0, 1.0, 0], [0, 0, 1.0], [-1.0, -1.0, -1.0]])
    centres = np.vstack([block, loners])
    kept = evict_isolated(centres, radius=0.03)
    assert kept[:2000].all()
    assert not kept[2000:].any()


def test_matches_brute_force_on_a_sparse_cloud():
    rng = np.random.default_rng(1)
    centres = rng.uniform(0.0, 1.0, size=(400, 3))  # sparse: about half are isolated at 0.1 m
    kept = evict_isolated(centres, radius=0.1)
    np.testing.assert_array_equal(kept, naive.evict_isolated(centres, 0.1))
    assert 0 < kept.sum() < len(kept)


def test_pair_at_exactly_the_radius_is_kept():
    centres = np.array([[0.0, 0.0, 0.0], [0.25, 0.0, 0.0]])  # 0.25 is exact in binary
    assert evict_isolated(centres, radius=0.25).all()
    assert not evict_isolated(centres, radius=0.2).any()


def test_coincident_centres_keep_each_other():
    assert evict_isolated(np.zeros((2, 3))).all()


@pytest.mark.parametrize("n", [0, 1])
def test_fewer_than_two_particles_are_all_evicted(n):
    kept = evict_isolated(np.zeros((n, 3)))
    assert kept.shape == (n,) and not kept.any()


@pytest.mark.parametrize(
    "centres, radius, word",
    [
        (np.zeros((5, 2)), 0.03, "centres"),
        (np.array([[0.0, np.nan, 0.0]]), 0.03, "centres"),
        (np.zeros((5, 3)), 0.0, "radius"),
        (np.zeros((5, 3)), -1.0, "radius"),
    ],
)
def test_bad_input_names_the_argument(centres, radius, word):
    with pytest.raises(ValueError, match=word):
        evict_isolated(centres, radius=radius)


@settings(max_examples=30, deadline=None)
@given(seed=st.integers(0, 10_000), shift=st.floats(-100, 100))
def test_invariant_under_permutation_and_translation(seed, shift):
    rng = np.random.default_rng(seed)
    centres = rng.uniform(0.0, 0.5, size=(60, 3))
    kept = evict_isolated(centres, radius=0.1)
    perm = rng.permutation(60)
    # translation by a dyadic amount keeps the distances' rounding nearly unchanged; use a margin
    np.testing.assert_array_equal(evict_isolated(centres[perm], radius=0.1), kept[perm])
    np.testing.assert_array_equal(kept, naive.evict_isolated(centres, 0.1))
    moved = evict_isolated(centres + shift, radius=0.1)
    d = np.linalg.norm(centres[:, None] - centres[None], axis=-1)
    np.fill_diagonal(d, np.inf)
    clear = np.abs(d.min(axis=1) - 0.1) > 1e-9  # not on the edge, where rounding may flip it
    np.testing.assert_array_equal(moved[clear], kept[clear])
