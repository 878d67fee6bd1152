"""The analysis at scale: frames streamed, a subset of frames (``--frames``), the memory a worker
needs estimated before it starts, and bounded memory where a dense cloud once needed its every
pair of neighbours."""

from __future__ import annotations

import json
import math
import subprocess
import sys

import numpy as np
import pytest
import xarray as xr

from flowpost.analysis import memory
from flowpost.analysis.pipeline import (
    analyse,
    frame_memory,
    parse_frames,
    select_frames,
    workers_that_fit,
)
from flowpost.data import make_run_file, make_sphere_run
from flowpost.fronts.density import x_density
from flowpost.fronts.eviction import evict_isolated
from flowpost.io import open_run


@pytest.fixture(scope="module")
def run_file(tmp_path_factory):
    return make_run_file(tmp_path_factory.mktemp("s") / "run.h5", n_frames=9, n_particles=160,
                         seed=9)


@pytest.fixture(scope="module")
def whole(run_file):
    return analyse(run_file, workers=1, field_times=[], progress=False)


def test_parse_frames_follows_the_slice_convention():
    assert parse_frames("10:100:5") == slice(10, 100, 5)
    assert parse_frames(":") == slice(None, None, None)
    assert parse_frames("3") == slice(3, 4)
    assert parse_frames("-1") == slice(-1, None)
    assert parse_frames("-3:") == slice(-3, None, None)
    n = 12
    for text in ("2:9:3", "::2", "-4:", ":-2", "5", "-1", "0:1"):
        want = np.arange(n)[parse_frames(text)]
        np.testing.assert_array_equal(select_frames(text, n), want, err_msg=text)
    for bad, match in (("a:b", "START:STOP:STEP"), ("1:2:3:4", "START:STOP:STEP"),
                       ("::0", "STEP >= 1"), ("::-1", "STEP >= 1"), ("", "START:STOP:STEP")):
        with pytest.raises(ValueError, match=match):
            parse_frames(bad)
    with pytest.raises(ValueError, match="selects none"):
        select_frames("20:30", n)
    with pytest.raises(ValueError, match="increasing"):
        select_frames([3, 1], n)
    with pytest.raises(ValueError, match="increasing"):
        select_frames([0, 12], n)


def test_a_subset_of_frames_is_those_frames_analysed(run_file, whole):
    sel = np.arange(9)[1::3]                                      # frames 1, 4, 7
    part = analyse(run_file, workers=1, field_times=[], progress=False, frames="1::3")
    np.testing.assert_array_equal(part.time.values, whole.time.values[sel])
    np.testing.assert_array_equal(part.attrs["frames"], sel)
    assert "frames" not in whole.attrs
    # what each frame gives alone is the whole analysis' row of that frame
    for name in ("n_kept", "n_evicted", "volume", "solid_fraction", "n_components", "x_min_raw",
                 "x_max_raw", "potential", "kinetic_x", "angular_speed_mean"):
        np.testing.assert_array_equal(part[name].values, whole[name].values[sel], err_msg=name)
    # V0 and the budget start at the selection's first frame
    np.testing.assert_allclose(part.volume_ratio.values,
                               whole.volume.values[sel] / whole.volume.values[sel[0]], rtol=1e-15)
    total = whole.total.values[sel]
    np.testing.assert_allclose(part.residual.values, total - total[0], rtol=0, atol=1e-12)
    with open_run(run_file) as run:
        xs, kept = [], []
        for i in sel:
            p = run.frame(int(i)).position
            k = evict_isolated(p, 0.03)
            xs.append(p[:, 0])
            kept.append(k)
        # the x-density of those frames alone, on segments from their own range
        want = x_density(np.array(xs), run.time[sel], bin_width=0.01, kept=np.array(kept))
        from flowpost.deposit import run_deposit_metrics
        from flowpost.layering import layering_correlation

        metrics = run_deposit_metrics(run, radius=0.03, frames=sel)
        rho = layering_correlation(run, frame=int(sel[-1]), frames=sel)
    np.testing.assert_array_equal(part.x_density.values, want.values)
    np.testing.assert_array_equal(part.x.values, want.x.values)
    for name, value in metrics.as_dict().items():
        assert float(part[name]) == value or (math.isnan(value) and math.isnan(part[name])), name
    assert float(part.layering_correlation) == rho
    assert float(part.runout) != float(whole.runout)             # another last frame


def test_the_conclusion_reads_one_frame_at_a_time(run_file, whole, monkeypatch):
    """Nothing holds every frame's positions: the conclusion reads one frame's x at a time, and
    what it computes from them is today's."""
    spans = []
    with open_run(run_file) as run:
        read = type(run).trajectory

        def spy(self, name="position", frames=None):
            out = read(self, name, frames)
            spans.append(len(out))
            return out

        monkeypatch.setattr(type(run), "trajectory", spy)
        again = analyse(run, workers=1, field_times=[], progress=False)
    assert spans and max(spans) == 1
    for name in ("x_density", "x_density_smooth", "x_min", "x_max", "v_front", "v_tail"):
        np.testing.assert_array_equal(again[name].values, whole[name].values, err_msg=name)
    # the surface, its smoothing and the fronts of every frame stacked, as they were computed
    from flowpost.fronts.front import particle_front
    from flowpost.fronts.lowess import default_bandwidth, lowess_2d

    monkeypatch.undo()
    with open_run(run_file) as run:
        x = run.trajectory("position")[:, :, 0]
        kept = np.array([evict_isolated(run.frame(i).position, 0.03)
                         for i in range(run.n_frames)])
        time = run.time
    density = x_density(np.where(kept, x, 0.0), time, bin_width=0.01, kept=kept)
    dx, dt = default_bandwidth(density)
    front = particle_front(np.where(kept, x, 0.0), time, threshold=5.0, width=0.01, kept=kept,
                           smooth_bandwidth=dt)
    np.testing.assert_array_equal(again.x_density.values, density.values)
    np.testing.assert_array_equal(again.x.values, density.x.values)
    np.testing.assert_array_equal(again.x_density_smooth.values,
                                  lowess_2d(density, bandwidth=(dx, dt)).values)
    for name in ("x_min", "x_max", "v_front", "v_tail", "x_min_raw", "x_max_raw"):
        np.testing.assert_array_equal(again[name].values, front[name].values, err_msg=name)


def test_frame_results_keep_the_eviction_in_bits(run_file):
    from flowpost.analysis.frame_analysis import analyse_frame

    with open_run(run_file) as run:
        r = analyse_frame(run, 3, alpha=0.05, evict_radius=0.03)
        kept = evict_isolated(run.frame(3).position, 0.03)
    assert r.kept_bits.nbytes == math.ceil(run.n_particles / 8)
    np.testing.assert_array_equal(r.kept, kept)
    assert r.n_kept == kept.sum()


def test_frame_memory_counts_the_largest_frames_points(tmp_path):
    bricks = make_run_file(tmp_path / "b.h5", n_frames=2, n_particles=50)
    spheres = make_sphere_run(tmp_path / "s.h5", n_frames=4, n_particles=40, n_removed=10)
    with open_run(bricks) as run:
        need, points = frame_memory(run)
        assert points == 50 * 8
        assert need == (memory.WORKER_BYTES + memory.POINT_BYTES * 400
                        + memory.PARTICLE_BYTES * 50)
    with open_run(spheres, radius=0.005) as run:
        assert frame_memory(run)[1] == 40 * 6                     # six points a sphere


def test_workers_that_do_not_fit_are_refused_in_one_line(run_file, monkeypatch, caplog):
    with open_run(run_file) as run:
        per, points = frame_memory(run)
        frames = np.arange(run.n_frames)
        monkeypatch.setattr(memory, "available_memory", lambda: int(2.5 * per))
        assert workers_that_fit(run, frames, 2) == 2
        with pytest.raises(ValueError) as err:
            workers_that_fit(run, frames, 4)
        text = str(err.value)
        assert "\n" not in text and "workers=4" in text and "workers=2 fits" in text
        assert err.value.params == ("workers",)
        assert f"{points:,} points" in text
        # the default (one per CPU) takes what fits, and says so
        with caplog.at_level("INFO", logger="flowpost.analysis.pipeline"):
            assert workers_that_fit(run, frames, 4, explicit=False) == 2
        assert "using 2" in caplog.text
        # one worker is this process, already loaded: it needs the frame, not a new process
        monkeypatch.setattr(memory, "available_memory",
                            lambda: per - memory.WORKER_BYTES + 1)
        assert workers_that_fit(run, frames, 1) == 1
        with pytest.raises(ValueError, match="workers=1 fits"):
            workers_that_fit(run, frames, 2)
        monkeypatch.setattr(memory, "available_memory", lambda: 1000)
        with pytest.raises(ValueError, match="not enough even for workers=1"):
            workers_that_fit(run, frames, 1, explicit=False)
        with pytest.raises(ValueError, match="not enough even"):
            analyse(run, workers=1, field_times=[], progress=False)


def test_available_memory_is_positive_and_at_most_the_systems():
    import psutil

    free = memory.available_memory()
    assert 0 < free <= psutil.virtual_memory().total


def test_the_command_line_takes_frames(run_file, tmp_path, capsys):
    from flowpost.cli import main

    out = tmp_path / "a.nc"
    assert main(["analyse", str(run_file), "-o", str(out), "--workers", "1", "--fields", "0",
                 "--frames", "2:8:2"]) == 0
    ds = xr.load_dataset(out)
    np.testing.assert_array_equal(ds.attrs["frames"], [2, 4, 6])
    assert main(["analyse", str(run_file), "-o", str(tmp_path / "b.nc"), "--frames",
                 "2:x"]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and "--frames" in err[0] and "START:STOP:STEP" in err[0]


# -- memory, measured in a child process ---------------------------------------------------------

# The peak is the child's own VmHWM (its address space's high-water mark), not ru_maxrss: Linux
# carries the parent's peak into ru_maxrss across the spawn (vfork + exec), so a child of a
# 1.2 GB test worker reported 1.2 GB before it had done anything.
_CHILD = r"""
import json, sys
import numpy as np
{setup}
def peak():
    with open("/proc/self/status") as f:
        for line in f:
            if line.startswith("VmHWM:"):
                return int(line.split()[1]) * 1024
    raise RuntimeError("no VmHWM in /proc/self/status")
before = peak()
{work}
print(json.dumps({{"before": before, "after": peak(), **result}}))
"""


def _child(setup: str, work: str) -> dict:
    code = _CHILD.format(setup=setup, work=work)
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True,
                         timeout=600)
    assert out.returncode == 0, out.stderr[-2000:]
    return json.loads(out.stdout.strip().splitlines()[-1])


def test_the_main_mass_of_a_dense_cloud_takes_memory_in_its_centres():
    """400,000 centres in a 1 cm cube, every pair linked (8e10 links): the memory stays a few
    dozen bytes a centre (the listed links would need terabytes)."""
    r = _child(
        "from flowpost.deposit import main_mass\n"
        "main_mass(np.random.rand(50, 3), 0.1)\n"
        "c = np.random.default_rng(0).random((400_000, 3)) * 0.01",
        "mass = main_mass(c, 0.03)\nresult = {'all': bool(mass.all())}")
    assert r["all"]
    assert r["after"] - r["before"] < 200 * 2**20


@pytest.mark.parametrize("kind", ["bricks", "spheres"])
def test_a_worker_stays_within_its_estimate(tmp_path, kind):
    """The peak of an analysis on one worker (no maps, and with them) is below what
    :func:`frame_memory` estimates for it."""
    if kind == "bricks":
        path = make_run_file(tmp_path / "r.h5", n_frames=3, n_particles=6000, seed=1)
        opener, points = f"open_run({str(path)!r})", 6000 * 8
    else:
        path = make_sphere_run(tmp_path / "s.h5", n_frames=3, n_particles=8000, n_removed=80)
        opener, points = f"open_run({str(path)!r}, radius=0.005)", 8000 * 6
    def measured(fields):
        return _child(
            "from flowpost.analysis.pipeline import analyse, frame_memory\n"
            "from flowpost.io import open_run\n"
            f"run = {opener}\n"
            "need, points = frame_memory(run)",
            f"analyse(run, workers=1, field_times={fields}, progress=False)\n"
            "result = {'need': need, 'points': points}")

    # A first child compiles the kernels into Numba's cache (a fresh clone's first analysis
    # peaks at compiling, 1.2 GB and more, which is not the analysis' memory); the measured
    # children then load them, as every later analysis does.
    measured("None")
    for fields in ("[]", "None"):
        r = measured(fields)
        assert r["points"] == points
        assert r["after"] <= r["need"], (fields, r)
