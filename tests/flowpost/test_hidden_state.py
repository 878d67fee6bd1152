"""No hidden process-wide state: cached file handles are closed and never stale, rendering leaves
PyVista and VTK as it found them, the command line's exit codes and log configuration are its own."""

from __future__ import annotations

import logging
import os

import pytest

from flowpost.analysis.pipeline import OpenRuns
from flowpost.data import make_run_file


def test_open_runs_are_closed_and_reopened_after_a_rewrite(tmp_path):
    path = str(make_run_file(tmp_path / "r.h5", n_frames=3, n_particles=10, seed=1))
    with OpenRuns() as cache:
        first = cache.get(path, {})
        assert cache.get(path, {}) is first and len(cache) == 1
        # rewritten (as a new file moved into place: HDF5 refuses to truncate a file it has open)
        os.replace(make_run_file(tmp_path / "new.h5", n_frames=5, n_particles=12, seed=2), path)
        second = cache.get(path, {})
        assert second is not first and second.n_frames == 5 and second.n_particles == 12
        assert first._file is None                                      # the stale one closed
    assert len(cache) == 0 and second._file is None                     # all closed on exit


def test_open_runs_keep_at_most_size(tmp_path):
    paths = [str(make_run_file(tmp_path / f"r{k}.h5", n_frames=2, n_particles=5, seed=k))
             for k in range(3)]
    with OpenRuns(size=2) as cache:
        runs = [cache.get(p, {}) for p in paths]
        assert len(cache) == 2 and runs[0]._file is None and runs[2]._file is not None


def test_rendering_leaves_pyvista_and_vtk_as_they_were():
    pv = pytest.importorskip("pyvista")
    from vtkmodules.vtkCommonCore import vtkLogger

    import flowpost.plots.views as views

    before = (pv.OFF_SCREEN, vtkLogger.GetCurrentVerbosityCutoff())
    with views._offscreen():
        assert pv.OFF_SCREEN is True
    assert (pv.OFF_SCREEN, vtkLogger.GetCurrentVerbosityCutoff()) == before


def _fail_with(monkeypatch, exc):
    import flowpost.commands.info as info

    def handler(args):
        raise exc

    monkeypatch.setattr(info, "_cmd_info", handler)


def test_a_key_error_is_a_failure_not_bad_input(monkeypatch, capsys):
    from flowpost.cli import EXIT_BAD_INPUT, EXIT_FAILURE, main

    _fail_with(monkeypatch, KeyError("velocity"))
    assert main(["info", "x.h5"]) == EXIT_FAILURE
    assert "--debug" in capsys.readouterr().err
    _fail_with(monkeypatch, ValueError("alpha is -1; expected > 0"))
    assert main(["info", "x.h5"]) == EXIT_BAD_INPUT


LOGGERS = ("flowpost", "flowpost.engine", "flowpost.engine.studies.sweep_runner")


def test_the_command_line_says_library_warnings_and_restores_the_loggers(monkeypatch, capsys):
    from flowpost.cli import main

    log = logging.getLogger("flowpost.somewhere")
    state = [(lg.level, lg.propagate, list(lg.handlers))
             for lg in map(logging.getLogger, LOGGERS)]

    def handler(args):
        log.warning("something to say")
        log.info("not said")
        return 0

    monkeypatch.setattr("flowpost.commands.info._cmd_info", handler)
    assert main(["info", "x.h5"]) == 0
    assert capsys.readouterr().err == "flowpost info: something to say\n"
    assert state == [(lg.level, lg.propagate, list(lg.handlers))
                     for lg in map(logging.getLogger, LOGGERS)]
