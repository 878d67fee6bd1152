"""The analysis pipeline end to end on small synthetic runs."""

from __future__ import annotations

import numpy as np
import pytest

from flowpost.analysis.pipeline import (
    analyse,
    check_matches,
    default_field_frames,
    load_analysis,
    save_analysis,
)
from flowpost.data import make_run_file
from flowpost.deposit import run_deposit_metrics
from flowpost.fronts.eviction import evict_isolated
from flowpost.geometry.alpha import alpha_shape
from flowpost.geometry.fraction import solid_fraction
from flowpost.geometry.interpolation import interpolate
from flowpost.io import open_run


@pytest.fixture(scope="module")
def small_run(tmp_path_factory):
    return make_run_file(tmp_path_factory.mktemp("a") / "run.h5", n_frames=5, n_particles=150,
                         seed=7)


@pytest.fixture(scope="module")
def serial(small_run):
    return analyse(small_run, workers=1, field_times=[], progress=False)


def test_per_frame_quantities(small_run, serial):
    ds = serial
    with open_run(small_run) as run:
        for i in (0, run.n_frames - 1):
            fr = run.frame(i)
            kept = evict_isolated(fr.position, 0.03)
            assert int(ds.n_kept[i]) == kept.sum()
            assert int(ds.n_evicted[i]) == run.n_particles - kept.sum()
            env = alpha_shape(run.corners(i)[kept].reshape(-1, 3), 0.05)
            assert float(ds.volume[i]) == pytest.approx(env.volume)
            # solid fraction = volume of the kept bricks / envelope volume
            assert float(ds.solid_fraction[i]) == pytest.approx(
                run.particle_volume[kept].sum() / env.volume)
        metrics = run_deposit_metrics(run, radius=0.03)
        energy = run.energy
    assert float(ds.volume_ratio[0]) == 1.0
    np.testing.assert_allclose(ds.volume_ratio, ds.volume / ds.volume[0])
    # every kept particle falls in one x segment
    np.testing.assert_array_equal(ds.x_density.sum("x"), ds.n_kept)
    assert float(ds.runout) == pytest.approx(metrics.runout)
    assert float(ds.fahrboeschung_deg) == pytest.approx(metrics.fahrboeschung_deg)
    np.testing.assert_allclose(ds.kinetic_x, energy.kinetic_x)
    assert ds.attrs["energy_source"] == "file"
    # the synthetic run's shares (make_run_file docstring)
    assert float(ds.share_bs_tangential) == pytest.approx(0.6)
    assert ds.segment_dissipation.dims == ("segment", "mechanism")
    # the front lies ahead of the tail, inside the segments
    assert np.all(ds.x_max >= ds.x_min)
    assert ds.attrs["run_n_particles"] == 150


def test_front_never_leads_the_front_most_kept_particle(small_run, serial):
    # X_max(t) comes from the kept particles (a sliding segment) smoothed over +-3 frames: it
    # may not run ahead of the foremost kept centre by more than one segment (issue 14)
    with open_run(small_run) as run:
        last = np.array([run.frame(i).position[evict_isolated(run.frame(i).position, 0.03), 0]
                         .max() for i in range(run.n_frames)])
        first = np.array([run.frame(i).position[evict_isolated(run.frame(i).position, 0.03), 0]
                          .min() for i in range(run.n_frames)])
    assert np.all(serial.x_max.values <= last + 0.01)
    assert np.all(serial.x_min.values >= first - 0.01)
    # the default smoothing: 3 segments and 3 frame intervals, recorded for the report
    assert serial.attrs["smooth_dx"] == pytest.approx(0.03)
    assert serial.attrs["smooth_dt"] == pytest.approx(0.03)
    assert list(serial.x_density_smooth.attrs["lowess_bandwidth"]) == pytest.approx([0.03, 0.03])


def test_smooth_sets_both_bandwidths(small_run, serial):
    ds = analyse(small_run, workers=1, field_times=[], progress=False, smooth=(0.05, 0.02))
    assert (ds.attrs["smooth_dx"], ds.attrs["smooth_dt"]) == (0.05, 0.02)
    # the raw crossings do not depend on the smoothing
    np.testing.assert_array_equal(ds.x_max_raw, serial.x_max_raw)
    with pytest.raises(ValueError, match="smooth"):
        analyse(small_run, workers=1, field_times=[], progress=False, smooth=(0.05, 0.0))


def test_pool_gives_the_serial_result(small_run, serial):
    pooled = analyse(small_run, workers=2, field_times=[], progress=False)
    for name in ("n_kept", "volume", "solid_fraction", "x_density", "x_max"):
        np.testing.assert_allclose(pooled[name], serial[name], err_msg=name)


def test_dask_local_cluster_gives_the_serial_result(small_run, serial):
    from distributed import Client, LocalCluster

    with LocalCluster(n_workers=2, threads_per_worker=1, processes=True,
                      dashboard_address=":0") as cluster, Client(cluster) as client:
        on_dask = analyse(small_run, scheduler=client, field_times=[], progress=False)
        # an address, as `flowpost analyse --scheduler ADDRESS` passes it
        by_address = analyse(small_run, scheduler=cluster.scheduler_address, field_times=[],
                             progress=False)
    np.testing.assert_allclose(on_dask.volume, serial.volume)
    np.testing.assert_array_equal(on_dask.n_kept, serial.n_kept)
    np.testing.assert_allclose(by_address.volume, serial.volume)


def _numba_threads(_):
    import numba

    return numba.get_num_threads()


def test_a_dask_worker_s_kernels_run_on_its_own_threads():
    # workers started with two Numba threads each (as a node's CPUs would give them) but one
    # Dask thread: a frame's kernels must use one, not two per worker
    from distributed import Client, LocalCluster

    from flowpost.analysis._frames import _on_worker_share

    with LocalCluster(n_workers=1, threads_per_worker=1, processes=True, dashboard_address=":0",
                      env={"NUMBA_NUM_THREADS": "2"}) as cluster, Client(cluster) as client:
        assert client.submit(_numba_threads, 0, pure=False).result() == 2   # the premise
        assert client.submit(_on_worker_share, _numba_threads, 0, pure=False).result() == 1


def test_a_default_worker_count_that_does_not_fit_is_reduced_not_refused(small_run,
                                                                           monkeypatch):
    # the memory check sees whether the count was the user's (refused) or the default (reduced)
    from flowpost.analysis import pipeline

    seen = []
    real = pipeline.workers_that_fit
    monkeypatch.setattr(pipeline, "workers_that_fit",
                        lambda run, frames, workers, explicit=True: seen.append(explicit)
                        or real(run, frames, 1, explicit))
    analyse(small_run, field_times=[], progress=False)
    analyse(small_run, workers=1, field_times=[], progress=False)
    assert seen == [False, True]


def test_one_frame_run(tmp_path):
    path = make_run_file(tmp_path / "one.h5", n_frames=1, n_particles=60)
    ds = analyse(path, workers=1, field_times=[], progress=False)
    assert ds.sizes["time"] == 1
    assert np.isnan(ds.v_front).all()
    assert float(ds.volume_ratio[0]) == 1.0


def test_run_without_energies_recomputes_kinetic(tmp_path, small_run, serial):
    path = make_run_file(tmp_path / "noe.h5", n_frames=5, n_particles=150, seed=7, energy=False)
    ds = analyse(path, workers=1, field_times=[], progress=False)
    assert ds.attrs["energy_source"] == "recomputed"
    assert "dissipated" not in ds and "segment_dissipation" not in ds
    np.testing.assert_allclose(ds.kinetic_x, serial.kinetic_x, rtol=1e-10)
    np.testing.assert_allclose(ds.kinetic_rotation, serial.kinetic_rotation, rtol=1e-10)


def test_fingerprint_refuses_another_run(tmp_path, small_run, serial):
    other = make_run_file(tmp_path / "other.h5", n_frames=5, n_particles=150, seed=8)
    with open_run(small_run) as run:
        check_matches(serial, run)  # its own run: accepted
    with open_run(other) as run, pytest.raises(ValueError, match="another run"):
        check_matches(serial, run)


def test_save_load_round_trip(tmp_path, serial):
    for name in ("a.nc", "a.h5"):
        out = save_analysis(serial, tmp_path / name)
        back = load_analysis(out)
        np.testing.assert_allclose(back.volume, serial.volume)
        assert back.attrs["run_hash"] == serial.attrs["run_hash"]
        with pytest.raises(FileExistsError, match="exists"):
            save_analysis(serial, out)
        save_analysis(serial, out, force=True)
    with pytest.raises(ValueError, match=".nc or .h5"):
        save_analysis(serial, tmp_path / "a.txt")


def test_default_field_frames():
    assert default_field_frames(1).tolist() == [0]
    assert default_field_frames(101).tolist() == [0, 20, 40, 60, 80, 100]


@pytest.mark.parametrize("kwargs, match", [
    ({"alpha": 0.0}, "alpha"),
    ({"workers": 0}, "workers"),
    ({"evict_radius": -1.0}, "evict_radius"),
    ({"field_times": [99.0]}, "field_times"),
    ({"threshold": float("nan")}, "threshold"),
])
def test_bad_input(small_run, kwargs, match):
    with pytest.raises(ValueError, match=match):
        analyse(small_run, progress=False, **kwargs)


def test_symmetry_plane_maps(small_run):
    with open_run(small_run) as run:
        times = run.time[[1, -1]] - 1e-4  # snapped to the nearest frames, 1 and 4
    ds = analyse(small_run, workers=1, progress=False, field_times=times)
    assert ds.sizes["field_time"] == 2
    np.testing.assert_allclose(ds.field_time, times + 1e-4)
    assert ds.speed.dims == ("field_time", "map_y", "map_x")
    with open_run(small_run) as run:
        for k, i in enumerate((1, 4)):
            fr = run.frame(i)
            kept = evict_isolated(fr.position, 0.03)
            speed = np.linalg.norm(fr.velocity[kept], axis=1)
            m = ds.speed.values[k]
            assert np.isfinite(m).any()
            # linear interpolation is a convex combination of the particles' values
            assert np.nanmin(m) >= speed.min() - 1e-12
            assert np.nanmax(m) <= speed.max() + 1e-12
    # the synthetic run stops at its last frame
    assert np.nanmax(np.abs(ds.speed.values[-1])) == pytest.approx(0.0, abs=1e-12)
    phi = ds.particle_solid_fraction.values
    assert np.nanmin(phi) >= 0 and np.nanmax(phi) <= 1
    # the solid fraction is computed only at the particles the map reads: the map is the one
    # interpolated from every particle's value
    with open_run(small_run) as run:
        fr = run.frame(4)
        kept = evict_isolated(fr.position, 0.03)
        centres = fr.position[kept]
        every = solid_fraction(run.corners(4)[kept], centres, run.particle_volume[kept],
                               n_neighbors=min(50, len(centres) - 1), alpha=0.05)
    xx, yy = np.meshgrid(ds.map_x.values, ds.map_y.values)
    query = np.column_stack([xx.ravel(), yy.ravel(), np.zeros(xx.size)])
    # three components, as the analysis interpolates them (einsum sums them in its own order)
    want = interpolate(centres, np.column_stack([every] * 3), query, 0.05)[:, 2]
    want = want.reshape(xx.shape)
    np.testing.assert_array_equal(phi[-1], want)
    # the grid is a regular 0.01 m grid
    np.testing.assert_allclose(np.diff(ds.map_x), 0.01)
