"""Sect. 6's comparison figures (Figs. 11-16) from synthetic runs: bricks (a reference, a case A
and a case B on a sinusoidal relief), another code's spheres that leave mid-run, and a LIGGGHTS
dump with an empty first frame and no velocities (no energies, no maps); and
``flowpost compare --figures``."""

from __future__ import annotations

import io
import math
import shutil
import sys

import matplotlib as mpl
import matplotlib.image  # noqa: F401  (mpl.image below: a submodule that is not imported with mpl)
import numpy as np
import pytest
import xarray as xr
from matplotlib.collections import EllipseCollection, PolyCollection, QuadMesh
from scipy.stats import spearmanr

from flowpost import plots
from flowpost.analysis.pipeline import analyse, save_analysis
from flowpost.data import make_run_file, make_sphere_run
from flowpost.io import open_run
from flowpost.layering import height_layers, initial_height
from flowpost.plots.flows import FLOW_WINDOW, nearest_field_times
from flowpost.plots.runs import layer_greys, run_labels
from flowpost.report import MissingFiguresError, write_comparison
from tests._progress import run_watched
from tests.flowpost.test_readers import write_dump

AMPLITUDE, WAVELENGTH = 0.016, 0.062     # m, case B's relief (examples/case-B.toml)
RADIUS = 0.005                           # m, the sphere run's spheres
FLOWPOST = shutil.which("flowpost")


def title(ax) -> str:
    """The title of a panel, wherever it is placed."""
    return " ".join(t for t in (ax.get_title(loc=w) for w in ("left", "center", "right")) if t)


def texts(fig) -> str:
    return " ".join([t.get_text() for ax in fig.axes for t in ax.texts]
                    + [title(ax) for ax in fig.axes] + [fig.get_suptitle()])


@pytest.fixture(scope="module")
def bricks(tmp_path_factory):
    """Three brick runs analysed: reference and case A with maps at 0, 0.02 and 0.05 s, case B
    (on the relief) at 0.01 and 0.04 s."""
    base = tmp_path_factory.mktemp("bricks")
    out = []
    for k, (name, relief, fields) in enumerate((
            ("reference", None, [0.0, 0.02, 0.05]), ("case-A", None, [0.0, 0.02, 0.05]),
            ("case-B", (AMPLITUDE, WAVELENGTH), [0.01, 0.04]))):
        path = make_run_file(base / f"{name}.h5", n_frames=6, n_particles=80, seed=k, name=name,
                             relief=relief)
        ds = analyse(path, workers=1, progress=False, field_times=fields)
        save_analysis(ds, base / f"{name}.nc")
        out.append((path, ds))
    return out


@pytest.fixture(scope="module")
def others(tmp_path_factory):
    """Another code's sphere run (H5MD, no scene, particles leaving mid-run) and a LIGGGHTS dump
    whose first frame is empty (NaN rows), without velocities: no energies, maps of NaN."""
    base = tmp_path_factory.mktemp("others")
    spheres = make_sphere_run(base / "spheres.h5", n_frames=6, n_particles=120, radius=RADIUS,
                              n_removed=12, seed=2)
    rng = np.random.default_rng(1)
    cloud = rng.random((60, 3)) * [0.2, 0.1, 0.1] + [0.1, 0.01, -0.05]
    frames = [(0, [])] + [(1000 * k, [[i + 1, *(cloud[i] + [0.03 * k, 0, 0]), RADIUS, 0.001]
                                      for i in range(60)]) for k in (1, 2, 3)]
    dump = write_dump(base / "flow.dump", frames, ["id", "x", "y", "z", "radius", "mass"],
                      time=[0.0, 0.01, 0.02, 0.03])
    runs = [open_run(spheres, radius=RADIUS), open_run(dump)]
    analyses = [analyse(runs[0], workers=1, progress=False, field_times=[0.0, 0.25]),
                analyse(runs[1], workers=1, progress=False)]
    yield runs, analyses
    for run in runs:
        run.close()


# -- labels ---------------------------------------------------------------------------------------


def test_labels_are_the_scenario_names(bricks):
    analyses = [ds for _, ds in bricks]
    assert run_labels(analyses) == ["reference", "case-A", "case-B"]
    assert run_labels(analyses, ["ref", "A", "B"]) == ["ref", "A", "B"]
    with pytest.raises(ValueError, match="labels has 2 names for 3 analyses"):
        run_labels(analyses, ["ref", "A"])
    # no scenario (another code's run): the run file's stem
    bare = xr.Dataset(attrs={"run_path": "/data/flow.dump"})
    assert run_labels([bare]) == ["flow"]


# -- Fig. 11 --------------------------------------------------------------------------------------


def test_fig11_measures_the_relief_it_was_built_with(bricks):
    path, ds = bricks[2]
    with open_run(path) as run:
        fig = plots.fig_11([ds], run=run, times=[0.0, 0.03, 0.05])
    words = texts(fig)
    # make_rough_slope's 16 mm peak to trough and 62 mm wavelength, measured on the section
    assert f"amplitude {1e3 * AMPLITUDE:.3g} mm" in words
    assert f"wavelength {1e3 * WAVELENGTH:.3g} mm" in words
    # (a), three side views, one colour bar
    assert len(fig.axes) == 5
    assert [title(ax).split(" (")[0] for ax in fig.axes[1:4]] == [
        "t = 0.00 s", "t = 0.03 s", "t = 0.05 s"]
    # the side views draw every brick's faces turned to +Z, coloured by speed
    polys = [c for c in fig.axes[1].collections if isinstance(c, PolyCollection)]
    assert len(polys) == 1 and len(polys[0].get_paths()) >= 80
    # dimension arrows: two double-headed annotations on (a)
    arrows = [t for t in fig.axes[0].texts if getattr(t, "arrow_patch", None) is not None]
    assert len(arrows) == 2


def test_fig11_of_a_planar_slope_says_so(bricks):
    path, ds = bricks[0]
    fig = plots.fig_11([ds])                  # the run from the analysis' run_path
    assert "planar slope (theta = 45 deg)" in title(fig.axes[0])
    assert "amplitude" not in texts(fig)
    assert len(fig.axes) == 6 + 2              # (a), six side views, a colour bar


# -- Fig. 12 --------------------------------------------------------------------------------------


def test_fig12_colours_each_run_on_its_own_scale(bricks):
    analyses = [ds for _, ds in bricks]
    fig = plots.fig_12(analyses)
    assert len(fig.axes) == 2 * 3 + 3                 # two views and a colour bar per run
    colls = [c for ax in fig.axes[:6] for c in ax.collections if isinstance(c, PolyCollection)]
    assert len(colls) == 6
    # a deposit high on the slope (case B) does not turn the others uniformly dark
    for k, ds in enumerate(analyses):
        ys = ds.deposit_surface_points.values[:, 1]
        for c in colls[2 * k:2 * k + 2]:
            assert (c.norm.vmin, c.norm.vmax) == (ys.min(), ys.max())
    # to scale, with the same limits for every run
    tops, sides = fig.axes[0:6:2], fig.axes[1:6:2]
    for group in (tops, sides):
        assert len({ax.get_xlim() for ax in group}) == 1
        assert len({ax.get_ylim() for ax in group}) == 1
        assert all(ax.get_aspect() == 1.0 for ax in group)
    assert "case-B: side view" in texts(fig)


# -- Fig. 13 --------------------------------------------------------------------------------------


def test_fig13_greys_follow_the_initial_height(bricks, others):
    runs, analyses = others
    # spheres: each disc's grey is its layer's, from its height (y: the run records no slope)
    fig = plots.fig_13([analyses[0]], runs=[runs[0]], n_layers=5)
    release = fig.axes[0]
    discs = next(c for c in release.collections if isinstance(c, EllipseCollection))
    grey = discs.get_facecolors()[:, 0]
    heights = discs.get_offsets()[:, 1]
    # every sphere is there at release, so the discs' heights are the initial heights
    np.testing.assert_allclose(np.sort(heights), np.sort(initial_height(runs[0])))
    np.testing.assert_allclose(grey, layer_greys(5)[height_layers(heights, 5)][:, 0])
    assert grey[np.argmin(heights)] == 0.0 and grey[np.argmax(heights)] == 1.0   # black .. white
    assert "heights: Y" in title(release)
    # bricks: the faces' greys rise with their heights above the slope
    path, ds = bricks[1]
    with open_run(path) as run:
        fig = plots.fig_13([ds], runs=[run])
    faces = next(c for c in fig.axes[0].collections if isinstance(c, PolyCollection))
    centre = np.array([p.vertices[:-1].mean(axis=0) for p in faces.get_paths()])
    t = math.radians(45.0)
    h = centre[:, 0] * math.sin(t) + centre[:, 1] * math.cos(t)
    assert spearmanr(faces.get_facecolors()[:, 0], h).statistic > 0.9
    assert len(np.unique(faces.get_facecolors()[:, 0])) == 8
    assert "Spearman rho = " in title(fig.axes[1])
    assert len(fig.axes) == 3                         # release, deposit, the layers' bar


def test_fig13_of_several_runs_opens_their_files(bricks):
    fig = plots.fig_13([ds for _, ds in bricks])
    assert len(fig.axes) == 3 * 2 + 1
    assert "case-B: deposit" in texts(fig)


# -- Fig. 14 --------------------------------------------------------------------------------------


def test_fig14_one_line_per_run_and_the_window(bricks, others):
    analyses = [ds for _, ds in bricks] + [others[1][1]]
    fig = plots.fig_14(analyses, labels=["ref", "A", "B", "dump"])
    ax = fig.axes[0]
    assert [line.get_label() for line in ax.lines] == ["ref", "A", "B", "dump"]
    # the dump's empty first frame is a gap, the rest is drawn
    dump = ax.lines[3].get_ydata()
    assert np.isnan(dump[0]) and np.all(np.isfinite(dump[1:]))
    window = [p for p in ax.patches if "flow on the slope" in p.get_label()]
    assert len(window) == 1
    span = window[0]    # a Rectangle (or a Polygon with older matplotlib) in data X
    x = span.get_patch_transform().transform(span.get_path().vertices)[:, 0]
    np.testing.assert_allclose((x.min(), x.max()), FLOW_WINDOW)


# -- Fig. 15 --------------------------------------------------------------------------------------


def test_fig15_nearest_field_times_and_shared_scales(bricks, others):
    ref, case_b = bricks[0][1], bricks[2][1]
    times, index = nearest_field_times([ref, case_b], [0.0, 0.05])
    # case B's maps are at 0.01 and 0.04 s: the nearest to 0 and 0.05
    assert index.tolist() == [[0, 0], [2, 1]]
    fig = plots.fig_15([ref, case_b, others[1][0]], labels=["ref", "B", "spheres"],
                       times=[0.0, 0.05])
    grid = fig.axes[:2 * 9]
    assert len(fig.axes) == 2 * 9 + 3                 # 2 times x (3 fields x 3 runs), 3 bars
    titles = [title(ax) for ax in grid]
    # row 0, speed: ref at 0.00 s, B at its 0.01 s; row 1: ref at 0.05 s, B at 0.04 s
    assert titles[0].endswith("ref, t = 0.00 s") and titles[1].endswith("B, t = 0.01 s")
    assert titles[9] == "ref, t = 0.05 s" and titles[10] == "B, t = 0.04 s"
    # the spheres' maps are at 0 and 0.25 s: 0 for both times
    assert titles[2].endswith("spheres, t = 0.00 s") and titles[11] == "spheres, t = 0.00 s"
    for f in range(3):
        cols = [f * 3 + r for r in range(3)] + [9 + f * 3 + r for r in range(3)]
        meshes = [c for k in cols for c in grid[k].collections if isinstance(c, QuadMesh)]
        assert len(meshes) >= 4
        assert len({id(m.norm) for m in meshes}) == 1
    # a run without maps (analysed with field_times=[]) gets no-data panels
    bare = analyse(bricks[1][0], workers=1, progress=False, field_times=[])
    fig = plots.fig_15([ref, bare], labels=["ref", "A"])
    assert "no maps in this analysis" in texts(fig)
    assert len(fig.axes) == 3 * 6 + 3                 # ref's three field times


def test_fig15_without_any_maps_is_one_panel(others):
    fig = plots.fig_15([others[1][1].drop_dims("field_time")])
    assert len(fig.axes) == 1 and "no symmetry-plane maps" in texts(fig)


# -- Fig. 16 --------------------------------------------------------------------------------------


def test_fig16_energies_and_segments_side_by_side(bricks, others):
    analyses = [bricks[1][1], bricks[2][1], others[1][1]]
    fig = plots.fig_16(analyses)
    assert len(fig.axes) == 2 * 3
    top = fig.axes[:3]
    # the two brick runs' energies on one vertical scale; the dump has none
    assert top[0].get_ylim() == top[1].get_ylim()
    assert len(top[0].lines) == 1 + 4 + 4            # potential, 4 kinetic, 4 dissipations
    assert "this run file has no energies" in texts(fig)
    assert "no dissipation per segment" in texts(fig)
    seg = fig.axes[3:5]
    assert seg[0].get_ylim() == seg[1].get_ylim() and seg[0].get_xlim() == seg[1].get_xlim()
    assert top[1].get_legend() is not None and top[0].get_legend() is None


# -- every figure from other codes' runs ------------------------------------------------------------


@pytest.mark.parametrize("name", list(plots.COMPARE_FIGURES))
def test_every_figure_of_other_codes_runs(others, name):
    runs, analyses = others
    kwargs = {"run": runs[1]} if name == "fig11" else {"runs": runs} if name == "fig13" else {}
    items = analyses[::-1] if name == "fig11" else analyses
    fig = plots.COMPARE_FIGURES[name](items, **kwargs)
    assert len(fig.axes) >= 1
    fig.savefig(io.BytesIO(), format="png", dpi=40)     # it renders
    if name == "fig11":                                # the dump: no substrate, no first frame
        assert "records no substrate" in texts(fig)
        assert "t = 0.00 s" not in texts(fig)


# -- the comparison page --------------------------------------------------------------------------


def test_a_figure_that_fails_is_named_and_the_others_are_written(bricks, tmp_path, monkeypatch):
    def broken(results, **kwargs):
        raise RuntimeError("broken on purpose")

    monkeypatch.setitem(plots.COMPARE_FIGURES, "fig14", broken)
    analyses = [ds for _, ds in bricks]
    with pytest.raises(MissingFiguresError, match="fig14: RuntimeError: broken on purpose"):
        write_comparison(analyses, tmp_path / "cmp", names=["fig12", "fig14"])
    page = (tmp_path / "cmp" / "index.html").read_text()
    assert "<b>fig14</b> could not be drawn: RuntimeError: broken on purpose" in page
    assert (tmp_path / "cmp" / "fig12.png").stat().st_size > 10_000
    assert not (tmp_path / "cmp" / "fig14.png").exists()
    with pytest.raises(FileExistsError, match="exists and is not empty"):
        write_comparison(analyses, tmp_path / "cmp", names=["fig12"])
    with pytest.raises(ValueError, match="'fig10'; expected some of fig11, fig12"):
        write_comparison(analyses, tmp_path / "cmp2", names=["fig10"])


# -- flowpost compare --figures ---------------------------------------------------------------------


def _flowpost(*args):
    cmd = [FLOWPOST] if FLOWPOST else [sys.executable, "-m", "flowpost.cli"]
    return run_watched([*cmd, *map(str, args)])


def test_cli_compare_figures(bricks, tmp_path):
    ncs = [path.with_suffix(".nc") for path, _ in bricks]
    out = tmp_path / "sect6"
    r = _flowpost("compare", *ncs, "--figures", "fig12,fig14,fig15,fig16", "-o", out,
                  "--labels", "ref,A,B")
    assert r.returncode == 0, r.stderr
    for name in ("fig12", "fig14", "fig15", "fig16"):
        png = out / f"{name}.png"
        assert png.stat().st_size > 10_000, name
        img = mpl.image.imread(png)
        assert img[..., :3].std() > 0.05, f"{name} is blank"
    page = (out / "index.html").read_text()
    for text in ("<td>ref</td>", "<td>B</td>", str(ncs[2]), str(bricks[2][0].resolve()),
                 "src='fig15.png'"):
        assert text in page
    assert "fig13" not in page
    # the folder is not empty now: refused without --force
    again = _flowpost("compare", *ncs, "--figures", "fig14", "-o", out)
    assert again.returncode == 2 and "is not empty; pass --force" in again.stderr
    # a bad name: the one line names it and the valid ones
    bad = _flowpost("compare", *ncs, "--figures", "fig12,fig17", "-o", tmp_path / "x")
    assert bad.returncode == 2
    assert ("--figures names an unknown figure 'fig17'; expected 'all' or a comma-separated "
            "list of fig11, fig12, fig13, fig14, fig15, fig16") in bad.stderr
    assert not (tmp_path / "x").exists()


def test_cli_compare_figures_finds_the_runs_of_analyses(bricks, tmp_path):
    # a run file and an analysis whose run was moved away: fig13 needs the particles
    ds = xr.load_dataset(bricks[1][0].with_suffix(".nc"))
    ds.attrs["run_path"] = str(tmp_path / "gone.h5")
    moved = tmp_path / "moved.nc"
    ds.to_netcdf(moved)
    r = _flowpost("compare", bricks[0][0], moved, "--figures", "fig13", "-o", tmp_path / "y",
                  "--workers", "1")
    assert r.returncode == 2
    assert f"{moved}: its run file {tmp_path / 'gone.h5'} is missing; fig13 draws" in r.stderr
    # without the figures that draw particles, the analysis alone is enough
    r = _flowpost("compare", bricks[0][0], moved, "--figures", "fig14", "-o", tmp_path / "z",
                  "--labels", "ref,A", "--workers", "1")
    assert r.returncode == 0, r.stderr
    # an analysis whose run is where it says, and a run file
    r = _flowpost("compare", bricks[2][0].with_suffix(".nc"), bricks[0][0], "--figures",
                  "fig11,fig13", "-o", tmp_path / "w", "--workers", "1")
    assert r.returncode == 0, r.stderr
    assert {p.name for p in (tmp_path / "w").iterdir()} == {"fig11.png", "fig13.png",
                                                            "index.html"}
