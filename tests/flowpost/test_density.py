import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from flowpost.fronts.density import bin_edges, x_density
from tests.flowpost import naive


def test_matches_histogram_per_frame_with_varying_lengths_and_kept():
    rng = np.random.default_rng(0)
    frames = [rng.uniform(-0.5, 1.5, size=n) for n in (100, 250, 0, 30)]
    kept = [rng.random(len(x)) < 0.8 for x in frames]
    d = x_density(frames, [0.0, 0.1, 0.2, 0.3], bin_width=0.05, x_range=(-0.5, 1.5), kept=kept)
    edges = d.attrs["x_edges"]
    np.testing.assert_allclose(edges, -0.5 + 0.05 * np.arange(41))
    np.testing.assert_array_equal(d.values, naive.x_density(frames, edges, kept))
    # segment centres are mid-edges
    np.testing.assert_allclose(d.x.values, 0.5 * (edges[1:] + edges[:-1]))
    assert d.dims == ("time", "x")
    assert d.x.attrs["units"] == "m" and d.time.attrs["units"] == "s"


def test_array_input_and_default_range_on_bin_multiples():
    x = np.array([[0.013, 0.027, 0.031], [0.044, 0.044, 0.011]])
    d = x_density(x, [0.0, 1.0], bin_width=0.01)
    # min 0.011 -> floor to 0.01, max 0.044 -> ceil to 0.05: segments [0.01, 0.02) ... [0.04, 0.05]
    np.testing.assert_allclose(d.attrs["x_edges"], [0.01, 0.02, 0.03, 0.04, 0.05])
    np.testing.assert_array_equal(d.values, [[1, 1, 1, 0], [1, 0, 0, 2]])


def test_points_outside_range_are_not_counted_and_upper_edge_is_included():
    d = x_density([np.array([-1.0, 0.0, 0.5, 1.0, 2.0])], [0.0], bin_width=0.5, x_range=(0, 1))
    np.testing.assert_array_equal(d.values, [[1, 2]])


def test_bin_edges_cover_the_range():
    np.testing.assert_allclose(bin_edges((0.0, 1.0), 0.1), np.linspace(0, 1, 11))


@pytest.mark.parametrize(
    "kwargs, word",
    [
        (dict(x_by_frame=[np.zeros(3)], time=[0.0, 1.0]), "time"),
        (dict(x_by_frame=[np.zeros(3)], time=[0.0], bin_width=0), "bin_width"),
        (dict(x_by_frame=[np.array([np.nan])], time=[0.0]), "x_by_frame"),
        (dict(x_by_frame=[np.zeros((3, 2))], time=[0.0]), "x_by_frame"),
        (dict(x_by_frame=[np.zeros(3)], time=[0.0], kept=[np.ones(2, bool)]), "kept"),
        (dict(x_by_frame=[np.zeros(3)], time=[0.0], x_range=(1.0, 0.0)), "x_range"),
    ],
)
def test_bad_input_names_the_argument(kwargs, word):
    with pytest.raises(ValueError, match=word):
        x_density(**kwargs)


@settings(max_examples=30, deadline=None)
@given(seed=st.integers(0, 10_000), width=st.sampled_from([0.01, 0.02, 0.1]))
def test_counts_sum_to_the_kept_particles(seed, width):
    rng = np.random.default_rng(seed)
    frames = [rng.uniform(-1, 1, size=rng.integers(1, 50)) for _ in range(5)]
    kept = [rng.random(len(x)) < 0.5 for x in frames]
    kept[0][0] = True  # at least one particle, so the default range exists
    d = x_density(frames, np.arange(5.0), bin_width=width, kept=kept)
    np.testing.assert_array_equal(d.values.sum(axis=1), [k.sum() for k in kept])
