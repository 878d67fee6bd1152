"""Every figure draws something (pixel statistics) with the expected number of axes."""

from __future__ import annotations

import io

import numpy as np
import pytest
import xarray as xr

from flowpost import plots
from flowpost.analysis.pipeline import analyse
from flowpost.data import make_run_file


def pixels(fig) -> np.ndarray:
    import matplotlib.image as mpimg

    buf = io.BytesIO()
    fig.savefig(buf, format="png", dpi=60)
    buf.seek(0)
    return mpimg.imread(buf)[..., :3]


def assert_not_blank(fig, min_ink=0.02):
    img = pixels(fig)
    # share of pixels that are not (near) white, and their spread
    ink = np.mean(img.min(axis=-1) < 0.9)
    assert ink > min_ink, f"only {ink:.3%} of the image is drawn"
    assert img.std() > 0.05


def texts(fig) -> str:
    return " ".join(t.get_text() for ax in fig.axes for t in ax.texts)


@pytest.fixture(scope="module")
def run_and_results(tmp_path_factory):
    path = make_run_file(tmp_path_factory.mktemp("p") / "run.h5", n_frames=6, n_particles=150,
                         seed=5)
    return path, analyse(path, workers=1, field_times=[], progress=False)


@pytest.mark.parametrize("name, n_axes", [
    ("fig5", 3),    # top, side, velocity
    ("fig6", 3),    # top, side, colour bar
    ("fig7", 1),
    ("fig9", 2),
    ("figA1", 5),   # three panels, two colour bars
    ("figA2", 4),
])
def test_figure_of_an_analysis(run_and_results, name, n_axes):
    _, results = run_and_results
    fig = plots.FIGURES[name](results)
    assert len(fig.axes) == n_axes
    assert_not_blank(fig)


def test_fig4_renders_bricks_with_pyvista(run_and_results):
    path, results = run_and_results
    from flowpost.io import open_run

    with open_run(path) as run:
        fig = plots.fig_4(results, run=run, frames=[0, 5])
    # two views and a colour bar
    assert len(fig.axes) == 3
    images = [ax.images[0].get_array() for ax in fig.axes[:2]]
    for img in images:
        # bricks coloured by speed are not grey/white: some saturated pixels
        rgb = np.asarray(img, dtype=float)[..., :3] / 255.0
        saturation = rgb.max(axis=-1) - rgb.min(axis=-1)
        assert np.mean(saturation > 0.2) > 0.005
    assert_not_blank(fig)


def field_results(n_times=2):
    # speed = x + 1, angular speed = 2 rad/s, solid fraction 0.5 in a disc; NaN outside
    gx, gy = np.linspace(0, 1, 21), np.linspace(0, 0.5, 11)
    xx, yy = np.meshgrid(gx, gy)
    inside = (xx - 0.5) ** 2 + (yy - 0.25) ** 2 < 0.2**2
    def field(v):
        return np.where(inside, v, np.nan)[None].repeat(n_times, axis=0)
    return xr.Dataset(
        {"speed": (("field_time", "map_y", "map_x"), field(xx + 1)),
         "angular_speed": (("field_time", "map_y", "map_x"), field(2.0 + 0 * xx)),
         "particle_solid_fraction": (("field_time", "map_y", "map_x"), field(0.5 + 0 * xx))},
        coords={"field_time": np.arange(n_times) * 0.1, "map_x": gx, "map_y": gy},
        attrs={"slope_angle_deg": 45.0, "transition_x": 0.5})


def test_fig8_maps():
    fig = plots.fig_8(field_results(2))
    # 2 times x 3 fields, one colour bar per field
    assert len(fig.axes) == 2 * 3 + 3
    assert_not_blank(fig)
    # the speed colour bar spans the speeds inside the disc (1.3 .. 1.7), from 0
    cbar = [ax for ax in fig.axes if ax.get_xlabel() == "velocity magnitude (m/s)"][0]
    lo, hi = sorted(cbar.get_xlim())
    assert lo == pytest.approx(0.0)
    assert 1.6 < hi <= 1.7 + 1e-9


def test_fig8_without_fields_says_so(run_and_results):
    _, results = run_and_results
    fig = plots.fig_8(results)
    assert "no symmetry-plane maps" in texts(fig)


def test_fig9_without_energies_says_so(tmp_path):
    path = make_run_file(tmp_path / "noe.h5", n_frames=4, n_particles=100, energy=False)
    results = analyse(path, workers=1, field_times=[], progress=False)
    fig = plots.fig_9(results)
    assert "no dissipation per segment" in texts(fig)
    assert "recomputed" in fig.axes[0].get_title(loc="left")
    # the potential and the kinetic energies are still drawn
    assert len(fig.axes[0].lines) >= 2
    bare = results.drop_vars([v for v in results.data_vars if v.startswith(("kinetic",
                                                                             "potential"))])
    fig = plots.fig_9(bare)
    assert "no energies" in texts(fig)


def test_fig5_one_frame_has_no_front_velocity(tmp_path):
    path = make_run_file(tmp_path / "one.h5", n_frames=1, n_particles=100)
    results = analyse(path, workers=1, field_times=[], progress=False)
    fig = plots.fig_5(results)
    assert "no front velocity" in texts(fig)
    assert_not_blank(fig)
    assert len(plots.fig_A1(results).axes) == 5


def test_fig5_measured_contour(tmp_path, run_and_results):
    _, results = run_and_results
    csv = tmp_path / "contour.csv"
    csv.write_text("x,y,z\n-0.4,0.35,-0.1\n-0.1,0.45,0.1\n")
    fig = plots.fig_5(results, measured=csv)
    labels = [line.get_label() for ax in fig.axes for line in ax.lines]
    assert labels.count("measured") == 2
    bad = tmp_path / "bad.csv"
    bad.write_text("a,b\n1,2\n")
    with pytest.raises(ValueError, match="columns"):
        plots.fig_5(results, measured=bad)


def test_fig10_groups_by_case_and_slope():
    rows = [{"case": str(c), "slope_angle_deg": s, "runout": 1 + 0.1 * c, "width": 0.5,
             "travel_angle_deg": 30 + c, "fahrboeschung_deg": 40 + c}
            for c in range(3) for s in (37.5, 45.0)]
    fig = plots.fig_10(rows)
    assert len(fig.axes) == 4
    # one series per slope angle in each panel, one point per case
    assert all(len(ax.lines) == 2 for ax in fig.axes)
    assert all(len(line.get_xdata()) == 3 for line in fig.axes[0].lines)
    np.testing.assert_allclose(fig.axes[0].lines[0].get_ydata(), [1.0, 1.1, 1.2])
    assert_not_blank(fig)
