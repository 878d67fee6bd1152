"""The one rule by which the commands tell an analysis file from a run
(:func:`flowpost.analysis.pipeline.input_kind`)."""

from __future__ import annotations

import pytest
import xarray as xr

from flowpost.analysis.pipeline import input_kind, save_analysis
from flowpost.data import make_run_file
from flowpost.io import RunFileError, open_run


@pytest.fixture(scope="module")
def run_file(tmp_path_factory):
    return make_run_file(tmp_path_factory.mktemp("kind") / "run.h5", n_frames=2, n_particles=30,
                         seed=3)


def _analysis(path):
    """A file as ``flowpost analyse`` writes it: only its attrs matter to the rule."""
    ds = xr.Dataset({"volume": ("time", [1.0, 0.9])}, coords={"time": [0.0, 0.1]},
                    attrs={"run_hash": "0123abcd", "run_path": "run.h5"})
    return save_analysis(ds, path)


def test_a_run_file_is_a_run(run_file):
    assert input_kind(run_file) == "run"            # a flowpost run file: flowpost_schema
    assert input_kind(str(run_file)) == "run"


def test_a_series_folder_a_pattern_and_a_dump_are_runs(tmp_path):
    (tmp_path / "post").mkdir()
    dump = tmp_path / "post" / "dump0.liggghts"
    dump.write_text("ITEM: TIMESTEP\n0\n")
    assert input_kind(dump) == "run"
    assert input_kind(tmp_path / "post") == "run"
    assert input_kind(str(tmp_path / "post" / "dump*.liggghts")) == "run"


@pytest.mark.parametrize("name", ["a_analysis.nc", "a_analysis.h5"])
def test_an_analysis_file_is_an_analysis(tmp_path, name):
    assert input_kind(_analysis(tmp_path / name)) == "analysis"


def test_a_missing_path_is_refused_naming_it(tmp_path):
    missing = tmp_path / "no_such_run.h5"
    with pytest.raises(FileNotFoundError, match="no_such_run.h5: no such run or analysis file"):
        input_kind(missing)
    with pytest.raises(FileNotFoundError, match="no_such.nc: no such analysis file"):
        input_kind(tmp_path / "no_such.nc", missing="no such analysis file")
    with pytest.raises(FileNotFoundError, match=r"dump\*.txt: no such run or analysis file"):
        input_kind(str(tmp_path / "dump*.txt"))      # a pattern that matches nothing


def test_a_damaged_analysis_is_refused_naming_it(tmp_path):
    path = _analysis(tmp_path / "cut.nc")
    data = path.read_bytes()
    path.write_bytes(data[: len(data) // 2])
    with pytest.raises(RunFileError) as err:
        input_kind(path)
    assert "cut.nc" in str(err.value) and "HDF error" not in str(err.value)


def test_a_file_that_is_neither_is_a_run_refused_naming_it(tmp_path):
    """Neither an analysis nor a run: the rule leaves it to the run's reader, whose one line
    names the file and what was expected."""
    notes = tmp_path / "notes.txt"
    notes.write_text("not a run\n")
    assert input_kind(notes) == "run"
    with pytest.raises(RunFileError) as err:
        open_run(notes)
    assert "notes.txt" in str(err.value) and "expected" in str(err.value)
