"""What a reader sees first in the figures, where a test can see it: no text cut off at the
figure's edge (Figs 4-9 and 12 of a small synthetic run), perceptually uniform colour maps, the
symmetry-plane maps cropped to the flow and to scale, the two views of Fig. 5 over one X range,
Fig. 7's legend clear of its labels, Fig. 9's flag and its (b) axis."""

from __future__ import annotations

import io

import matplotlib as mpl
import numpy as np
import pytest
import xarray as xr
from matplotlib.text import Text

from flowpost import plots
from flowpost.analysis.pipeline import analyse
from flowpost.data import make_run_file
from flowpost.io import open_run
from flowpost.plots.energy import draw_segment_dissipation
from flowpost.plots.fields import fig_8
from flowpost.plots.views import render_frame

UNIFORM = {"viridis", "cividis"}


@pytest.fixture(scope="module")
def synthetic(tmp_path_factory):
    path = make_run_file(tmp_path_factory.mktemp("layout") / "run.h5", n_frames=8,
                         n_particles=150, seed=5)
    ds = analyse(path, workers=1, field_times=[0.0, 0.03, 0.07], progress=False)
    return path, ds


@pytest.fixture(scope="module")
def reaching(tmp_path_factory):
    """A run whose front crosses the break in slope (X = 0) at about 0.15 s of its 0.29 s."""
    path = make_run_file(tmp_path_factory.mktemp("reach") / "run.h5", n_frames=30,
                         n_particles=150, seed=5)
    return analyse(path, workers=1, field_times=[], progress=False)


def drawn_texts(fig, monkeypatch) -> list[tuple[str, object]]:
    """The texts a PNG of ``fig`` draws, with their window extents (pixels), recorded as they
    are drawn: tick labels of ticks outside the view are never drawn, so never counted."""
    seen = []
    draw = Text.draw

    def spy(self, renderer):
        draw(self, renderer)
        if self.get_visible() and self.get_text().strip():
            seen.append((self.get_text(), self.get_window_extent(renderer)))

    monkeypatch.setattr(Text, "draw", spy)
    fig.savefig(io.BytesIO(), format="png", dpi=80)
    monkeypatch.setattr(Text, "draw", draw)
    return seen


def assert_nothing_clipped(fig, monkeypatch, min_texts=5):
    texts = drawn_texts(fig, monkeypatch)
    assert len(texts) >= min_texts          # the spy saw the figure's labels
    width, height = fig.bbox.width, fig.bbox.height
    out = [(s, e) for s, e in texts
           if e.x0 < -1 or e.y0 < -1 or e.x1 > width + 1 or e.y1 > height + 1]
    assert not out, f"text outside the {width:.0f} x {height:.0f} px figure: {out}"


def _higher(ds, dy):
    """``ds`` with its deposit envelope raised by ``dy`` m (another run, higher up)."""
    pts = ds.deposit_surface_points.values.copy()
    pts[:, 1] += dy
    return ds.assign(deposit_surface_points=(("surface_point", "xyz"), pts))


@pytest.mark.parametrize("name", ["fig4", "fig5", "fig6", "fig7", "fig8", "fig9", "fig12"])
def test_no_text_is_clipped(synthetic, monkeypatch, name):
    path, ds = synthetic
    if name == "fig4":
        with open_run(path) as run:
            fig = plots.fig_4(ds, run=run)
    elif name == "fig12":
        fig = plots.fig_12([ds, _higher(ds, 0.5)], labels=["low", "high"])
    else:
        fig = plots.FIGURES[name](ds)
    assert_nothing_clipped(fig, monkeypatch)


def _colour_maps(fig) -> set[str]:
    return {a.get_cmap().name for a in fig.findobj(lambda a: hasattr(a, "get_cmap")
                                                   and hasattr(a, "get_array")
                                                   and a.get_array() is not None)}


def test_altitude_maps_are_perceptually_uniform(synthetic):
    _, ds = synthetic
    for fig in (plots.fig_6(ds), plots.fig_12([ds, _higher(ds, 0.5)])):
        maps = _colour_maps(fig)
        assert maps and maps <= UNIFORM, maps
    for name in ("fig5", "fig7", "fig8", "fig9", "figA1"):
        assert "jet" not in _colour_maps(plots.FIGURES[name](ds))


def test_fig12_colours_each_run_on_its_own_altitude_scale(synthetic):
    _, ds = synthetic
    high = _higher(ds, 0.5)
    fig = plots.fig_12([ds, high], labels=["low", "high"])
    norms = [(c.norm.vmin, c.norm.vmax) for c in fig.findobj(mpl.collections.PolyCollection)
             if c.get_array() is not None]
    y = ds.deposit_surface_points.values[:, 1]
    lows = [n for n in norms if n[0] == pytest.approx(y.min())]
    highs = [n for n in norms if n[0] == pytest.approx(y.min() + 0.5)]
    # each run's two views on its own range: its lowest point to its highest
    assert len(lows) == 2 and len(highs) == 2
    assert all(n[1] == pytest.approx(y.max()) for n in lows)
    assert all(n[1] == pytest.approx(y.max() + 0.5) for n in highs)
    bars = [ax.get_ylabel() for ax in fig.axes if ax.get_ylabel().endswith("altitude Y (m)")]
    assert bars == ["low: altitude Y (m)", "high: altitude Y (m)"]


def thin_flow(theta=45.0):
    """Symmetry-plane maps on a 1.4 m x 1.0 m grid of 0.01 m: at t = 0 a layer 0.03 m thick on
    the slope (y = -x tan(theta) + 0 .. 0.03 for -0.6 < x < -0.3), at t = 1 a deposit 0.03 m
    thick on the plane (0 < x < 0.5); NaN elsewhere."""
    gx = np.round(np.arange(-0.9, 0.5 + 1e-9, 0.01), 10)
    gy = np.round(np.arange(0.0, 1.0 + 1e-9, 0.01), 10)
    xx, yy = np.meshgrid(gx, gy)
    ground = np.maximum(-xx * np.tan(np.radians(theta)), 0.0)
    above = yy - ground
    on_slope = (xx > -0.6) & (xx < -0.3) & (above >= 0) & (above < 0.03)
    deposit = (xx > 0.0) & (xx < 0.5) & (yy >= 0) & (yy < 0.03)
    field = np.stack([np.where(m, 1.0, np.nan) for m in (on_slope, deposit)])
    dims = ("field_time", "map_y", "map_x")
    return xr.Dataset({"speed": (dims, field), "angular_speed": (dims, 2 * field),
                       "particle_solid_fraction": (dims, 0.5 * field)},
                      coords={"field_time": [0.0, 1.0], "map_x": gx, "map_y": gy},
                      attrs={"slope_angle_deg": theta, "transition_x": 0.0})


def test_fig8_crops_each_time_to_the_flow_to_scale(monkeypatch):
    ds = thin_flow()
    fig = fig_8(ds)
    fig.savefig(io.BytesIO(), format="png", dpi=80)           # lays the figure out
    panels = [ax for ax in fig.axes if ax.get_xlabel() in ("", "X (m)") and ax.collections]
    assert len(panels) == 6
    gx, gy = ds.map_x.values, ds.map_y.values
    for k, row in enumerate((panels[:3], panels[3:])):
        filled = np.isfinite(ds.speed.values[k])
        xs, ys = np.meshgrid(gx, gy)
        for ax in row:
            (x0, x1), (y0, y1) = ax.get_xlim(), ax.get_ylim()
            # every cell of the flow inside, the substrate line below it in view
            assert x0 < xs[filled].min() and xs[filled].max() < x1
            assert y0 < ys[filled].min() and ys[filled].max() < y1
            floor = max(-x1, 0.0)                 # the substrate under the front, 45 degrees
            assert y0 < floor
            # cropped: a fraction of the 1.4 m x 1.0 m grid
            assert (x1 - x0) < 0.7 * np.ptp(gx) and (y1 - y0) < 0.7 * np.ptp(gy)
            # honest aspect: as many pixels per metre along X as along Y
            box = ax.get_window_extent()
            along_x, along_y = box.width / (x1 - x0), box.height / (y1 - y0)
            assert along_x == pytest.approx(along_y, rel=0.02)
    assert_nothing_clipped(fig, monkeypatch)
    labels = {ax.get_xlabel() for ax in fig.axes} | {ax.get_title() for ax in fig.axes}
    assert "angular velocity (rad/s)" in labels         # one unit everywhere: the analysis' rad/s


def test_fig5_views_share_one_x_range(reaching):
    fig = plots.fig_5(reaching)
    top, side, vel = fig.axes
    assert top.get_ylabel() == "Z (m)" and side.get_ylabel() == "Y (m)"
    assert top.get_xlim() == side.get_xlim()
    fig.savefig(io.BytesIO(), format="png", dpi=80)
    a, b = top.get_window_extent(), side.get_window_extent()
    assert a.x0 == pytest.approx(b.x0, abs=2) and a.x1 == pytest.approx(b.x1, abs=2)
    assert "concave piecewise-linear" in " ".join(
        t.get_text() for t in vel.get_legend().get_texts())


def test_fig7_legend_hides_no_label_and_names_the_papers_run(reaching):
    ds = reaching
    fig = plots.fig_7(ds)
    fig.savefig(io.BytesIO(), format="png", dpi=80)
    ax = fig.axes[0]
    legend = ax.get_legend()
    title = legend.get_title().get_text()
    assert "6,300" in title and f"this run: {ds.attrs['run_n_particles']}" in title
    box = legend.get_window_extent()
    assert [t.get_text().strip() for t in ax.texts] == ["front at the slope change"]
    for text in ax.texts:
        assert not box.overlaps(text.get_window_extent())
    assert not box.overlaps(ax.get_window_extent().shrunk(0.98, 0.98))


@pytest.mark.parametrize("bs_normal, bb_normal, flagged", [(0.05, 0.075, True),
                                                           (0.03, 0.03, False)])
def test_fig9_flags_collisions_above_the_papers_bound(synthetic, bs_normal, bb_normal, flagged):
    # the paper's bound is 9.6 % of the dissipation (Sect. 4.2): 0.125 above, 0.06 below
    _, ds = synthetic
    ds = ds.assign(share_bs_normal=bs_normal, share_bb_normal=bb_normal)
    fig = plots.fig_9(ds)
    text = " ".join(t.get_text() for t in fig.axes[0].texts)
    assert ("ABOVE the paper's bound" in text) is flagged
    assert f"{bs_normal + bb_normal:.3f}" in text
    labels = [line.get_label() for line in fig.axes[0].lines]
    assert any("zero at Y = 0" in s for s in labels)         # the potential's reference


def test_fig9b_axis_spans_where_something_happens():
    import matplotlib.figure

    # 0.1 m segments from -1 to 1.5 m: 10 J in each of -0.3 .. 0.3, 0.001 J beyond (each under
    # 1 % of the largest: 19 segments, 0.019 J of 60.019 J in all)
    edges = np.round(np.arange(-1.0, 1.5 + 1e-9, 0.1), 10)
    centres = (edges[:-1] + edges[1:]) / 2
    per = np.where(np.abs(centres) < 0.3, 10.0, 0.001)
    mech = ["bs_tangential", "bs_normal", "bb_tangential", "bb_normal"]
    seg = xr.DataArray(np.column_stack([per, 0 * per, 0 * per, 0 * per]),
                       dims=("segment", "mechanism"),
                       coords={"segment": centres, "mechanism": mech})
    ds = xr.Dataset({"segment_dissipation": seg}, coords={"segment_edge": edges})
    ax = matplotlib.figure.Figure().add_subplot()
    draw_segment_dissipation(ax, ds)
    # from the first busy segment (-0.3 .. -0.2) to the last (0.2 .. 0.3), one width either side
    assert ax.get_xlim() == pytest.approx((-0.4, 0.4))
    note = " ".join(t.get_text() for t in ax.texts)
    assert f"{100 * 0.019 / 60.019:.2g} % of the dissipation" in note


def test_fig4_views_carry_an_axis(synthetic):
    path, _ = synthetic
    with open_run(path) as run:
        lo = run.frame(0).position.min(axis=0)
        hi = run.frame(0).position.max(axis=0)
        axis = (float(lo[0]) - 0.05, float(hi[0]) + 0.05, float(hi[2]) + 0.05)
        bare = render_frame(run, 0, (0.0, 2.0), window_size=(450, 300))
        ruled = render_frame(run, 0, (0.0, 2.0), window_size=(450, 300), ground_axis=axis)
    dark = [np.mean(np.asarray(img, float)[..., :3].max(axis=-1) < 40) for img in (bare, ruled)]
    # the black axis line, its ticks and labels: dark pixels the bare view has not
    assert dark[1] > dark[0] + 0.002
