"""The library's messages name their parameters (``dt``, ``force``) when called from Python, and
the command line's flags (``--dt``, ``--force``) when the same mistake is made on the command
line; the one table between the two is ``flowpost.commands._flags.FLAGS``."""

import ast
import pathlib
import pickle
import re

import pytest
import xarray as xr

import flowpost
import flowpost.io
from flowpost.analysis import memory
from flowpost.analysis.pipeline import analyse, load_or_analyse, save_analysis
from flowpost.analysis.selection import parse_frames, select_frames
from flowpost.cli import build_parser, main
from flowpost.commands._flags import FLAGS, READER_PARAMETERS, in_flags, in_flags_of
from flowpost.data import make_run_file
from flowpost.export import export_csv
from flowpost.io import RunFileError, box_shape, open_run
from flowpost.io.wording import PASS_AS, ParameterError, Worded
from flowpost.report import MissingFiguresError, write_report
from tests.flowpost.test_readers import write_dump

ROCKABLE = pathlib.Path(__file__).resolve().parents[1] / "data" / "other-codes" / "rockable-50-prisms"
ROWS = [[1, 0.1, 0.2, 0.3, 0.01]]
COLUMNS = ["id", "x", "y", "z", "radius"]


def _timed(tmp_path):
    return write_dump(tmp_path / "timed.dump", [(0, ROWS), (10, ROWS)], COLUMNS, time=[0.0, 0.5])


def _timeless(tmp_path):
    return write_dump(tmp_path / "bare.dump", [(0, ROWS), (10, ROWS)], COLUMNS)


def _massless(tmp_path):
    rows = [[i, 0.01 * i, 0.02, 0.0, 0.0, 0.0, 0.0, 0.005] for i in range(1, 30)]
    return write_dump(tmp_path / "m.dump", [(0, rows), (10, rows)],
                      ["id", "x", "y", "z", "vx", "vy", "vz", "radius"], time=[0.0, 0.1])


def _stale(path):
    """An analysis of another run where ``flowpost plot`` looks for the run's (<run>_analysis.nc)."""
    ds = xr.Dataset({"volume": ("time", [1.0])}, attrs={
        "run_hash": "0" * 64, "run_path": "another.h5", "run_n_frames": 1, "run_n_particles": 1})
    return save_analysis(ds, path.with_name(f"{path.stem}_analysis.nc"))


def _csv_analysis(tmp_path):
    ds = xr.Dataset({"volume": ("time", [1.0, 2.0], {"units": "m^3"})},
                    coords={"time": ("time", [0.0, 0.1], {"units": "s"})})
    ds.to_netcdf(tmp_path / "a.nc")
    return tmp_path / "a.nc"


def _no_flags(text):
    assert not re.search(r"--[a-z]", text), text


def _cli_error(capsys, *argv):
    """The one line ``flowpost`` says on stderr for ``argv`` (called as the entry point is)."""
    assert main([*map(str, argv)]) == 2
    lines = capsys.readouterr().err.strip().splitlines()
    assert len(lines) == 1, lines
    return lines[0]


# -- from Python: the parameters ------------------------------------------------------------------


def test_a_python_call_names_the_parameter_not_the_flag(tmp_path):
    timed, timeless = _timed(tmp_path), _timeless(tmp_path)
    with pytest.raises(RunFileError) as err:
        open_run(timed, dt=1e-3)
    assert str(err.value) == (f"{timed}: records its times (ITEM: TIME); dt would replace them: "
                              "leave dt out")
    assert err.value.params == ("dt",)
    with pytest.raises(ParameterError) as err:
        open_run(timeless, dt=-1.0)
    assert str(err.value) == "dt is -1.0; expected a value > 0 in s"
    assert err.value.params == ("dt",)
    with pytest.raises(RunFileError) as err:
        open_run(timeless)
    assert str(err.value).endswith("; pass the time step: dt (s)")
    _no_flags(str(err.value))
    with pytest.raises(ParameterError) as err:
        open_run(timeless, axes="x,x,y")
    assert str(err.value).startswith("axes is 'x,x,y'; expected three distinct signed")
    path = make_run_file(tmp_path / "run.h5", n_frames=2, n_particles=3)
    with pytest.raises(RunFileError) as err:
        open_run(path, radius=0.1, shape=box_shape(0.03, 0.01, 0.015))
    assert str(err.value) == (f"{path}: radius, shape apply only to other codes' runs; a "
                              "flowpost run file records them: leave them out")
    assert err.value.params == ("radius", "shape")


def test_a_python_summary_says_what_to_pass_in_parameters(tmp_path):
    with open_run(_timeless(tmp_path), require_time=False) as run:
        text = run.summary()
    assert "time not recorded: pass the time step, dt (s))" in text
    bare = write_dump(tmp_path / "bare2.dump", [(0, ROWS), (10, ROWS)], COLUMNS, time=[0.0, 0.5])
    with open_run(bare) as run:
        assert "mass not recorded: pass density (kg/m^3) for masses and energies" in run.summary()
    _no_flags(text)


def test_the_names_survive_a_process_boundary(tmp_path):
    """An error raised in a worker reaches the command line with its parameters."""
    with pytest.raises(RunFileError) as err:
        open_run(_timed(tmp_path), dt=1e-3)
    back = pickle.loads(pickle.dumps(err.value))
    assert (str(back), back.params, back.file, back.where) == (
        str(err.value), ("dt",), err.value.file, err.value.where)
    assert in_flags(back).endswith("; --dt would replace them: leave --dt out")
    for value in (ParameterError("`dt` is -1", ["dt"]), Worded("pass `dt=`", ["dt"])):
        back = pickle.loads(pickle.dumps(value))
        assert (str(back), back.params, in_flags(back)) == (str(value), ("dt",), in_flags(value))


def test_the_analysis_report_and_export_name_their_parameters(tmp_path, monkeypatch):
    # frames
    with pytest.raises(ParameterError) as err:
        parse_frames("a:b")
    assert str(err.value) == ("frames is 'a:b'; expected START:STOP:STEP (integers, each "
                              "optional, e.g. 0:100:5)")
    assert err.value.params == ("frames",)
    with pytest.raises(ParameterError, match="^frames 20:30 selects none of the run's 12 frames$"):
        select_frames("20:30", 12)
    # force
    path = make_run_file(tmp_path / "run.h5", n_frames=2, n_particles=3)
    (tmp_path / "rep").mkdir()
    (tmp_path / "rep" / "index.html").write_text("")
    with pytest.raises(FileExistsError) as err:
        write_report(path, tmp_path / "rep")
    assert str(err.value) == f"{tmp_path / 'rep'} already holds a report; pass force=True to overwrite it"
    assert err.value.args[0].params == ("force",)
    nc = _csv_analysis(tmp_path)
    export_csv(nc, tmp_path / "csv")
    with pytest.raises(FileExistsError, match=r"\.csv exists; pass force=True to replace it$"):
        export_csv(nc, tmp_path / "csv")
    with pytest.raises(FileExistsError, match=r"a\.nc exists; pass force=True to overwrite it$"):
        save_analysis(xr.load_dataset(nc), nc)
    # a stale analysis in the cache is refused unless force (which a given analysis is not)
    stale = _stale(path)
    with open_run(path) as run:
        with pytest.raises(ParameterError) as err:
            load_or_analyse(run, cache=stale)
        assert str(err.value).startswith(f"{stale}: the analysis was computed from another run")
        assert str(err.value).endswith("; rerun flowpost analyse; force=True analyses the run "
                                       "anew over it")
        with pytest.raises(ValueError) as err:
            load_or_analyse(run, analysis=stale)
        assert str(err.value).endswith("; rerun flowpost analyse")
        assert not getattr(err.value, "params", ())
    # workers
    monkeypatch.setattr(memory, "available_memory", lambda: 1000)
    with pytest.raises(ParameterError) as err:
        analyse(path, workers=2, field_times=[], progress=False)
    assert str(err.value).endswith(" GiB is available: not enough even for workers=1")
    assert err.value.params == ("workers",)
    # density: the reader's parameter
    with pytest.raises(ParameterError) as err:
        analyse(_massless(tmp_path), workers=1, field_times=[], progress=False)
    assert str(err.value).endswith("; pass the particles' density, density (kg/m^3)")
    # allow_missing
    e = MissingFiguresError(tmp_path / "index.html", {"fig7": "RuntimeError: broken"})
    assert str(e) == (f"1 figure(s) could not be drawn (fig7: RuntimeError: broken); the page "
                      f"{tmp_path / 'index.html'} was written without them (pass "
                      "allow_missing=True to accept that)")
    assert in_flags(e).endswith("(pass --allow-missing to accept that)")


def test_only_the_listed_names_are_reworded():
    e = RunFileError("runs/dt/a.dump", "line 3", "`radius` and `dt` as marked; dt as a word", ["dt"])
    assert str(e) == "runs/dt/a.dump at line 3: `radius` and dt as marked; dt as a word"
    assert in_flags(e) == "runs/dt/a.dump at line 3: `radius` and --dt as marked; dt as a word"
    assert in_flags(ValueError("dt is -1")) == "dt is -1"


# -- on the command line: the flags ---------------------------------------------------------------


def test_the_same_mistakes_on_the_command_line_name_the_flags(tmp_path, capsys):
    timed, timeless = _timed(tmp_path), _timeless(tmp_path)
    assert _cli_error(capsys, "info", timed, "--dt", "1e-3") == (
        f"flowpost info: error: {timed}: records its times (ITEM: TIME); --dt would replace "
        "them: leave --dt out")
    assert _cli_error(capsys, "info", timeless, "--dt", "-1") == (
        "flowpost info: error: --dt is -1.0; expected a value > 0 in s")
    assert _cli_error(capsys, "analyse", timeless, "-o", tmp_path / "a.nc").endswith(
        "; pass the time step: --dt S")
    assert _cli_error(capsys, "info", timeless, "--axes", "x,x,y").startswith(
        "flowpost info: error: --axes is 'x,x,y'; expected three distinct signed")
    path = make_run_file(tmp_path / "run.h5", n_frames=2, n_particles=3)
    assert _cli_error(capsys, "info", path, "--radius", "0.1", "--box", "0.03,0.01,0.015") == (
        f"flowpost info: error: {path}: --radius, --box apply only to other codes' runs; a "
        "flowpost run file records them: leave them out")
    sizeless = write_dump(tmp_path / "sizeless.dump", [(0, [[1, 0.1, 0.2, 0.3]])],
                          ["id", "x", "y", "z"], time=[0.0])
    assert _cli_error(capsys, "info", sizeless).endswith(
        "; pass the particle radius, --radius M, or a shape, --box L,H,W")


def test_the_same_mistakes_of_the_analysis_report_and_export_name_the_flags(
        tmp_path, capsys, monkeypatch):
    path = make_run_file(tmp_path / "run.h5", n_frames=2, n_particles=3)
    out = tmp_path / "new.nc"
    # frames
    assert _cli_error(capsys, "analyse", path, "-o", out, "--frames", "a:b") == (
        "flowpost analyse: error: --frames is 'a:b'; expected START:STOP:STEP (integers, each "
        "optional, e.g. 0:100:5)")
    assert _cli_error(capsys, "analyse", path, "-o", out, "--frames", "20:30") == (
        "flowpost analyse: error: --frames 20:30 selects none of the run's 2 frames")
    # force
    (tmp_path / "rep").mkdir()
    (tmp_path / "rep" / "index.html").write_text("")
    assert _cli_error(capsys, "report", path, "-o", tmp_path / "rep") == (
        f"flowpost report: error: {tmp_path / 'rep'} already holds a report; pass --force to "
        "overwrite it")
    nc = _csv_analysis(tmp_path)
    assert main(["export", str(nc), "--csv", str(tmp_path / "csv")]) == 0
    assert _cli_error(capsys, "export", nc, "--csv", tmp_path / "csv").endswith(
        ".csv exists; pass --force to replace it")
    stale = _stale(path)
    assert _cli_error(capsys, "plot", path, "fig7").startswith(
        f"flowpost plot: error: {stale}: the analysis was computed from another run")
    assert _cli_error(capsys, "plot", path, "fig7").endswith(
        "; rerun flowpost analyse; --force analyses the run anew over it")
    # workers
    with open_run(path) as run:
        per, _ = memory.frame_memory(run)
    monkeypatch.setattr(memory, "available_memory", lambda: int(2.5 * per))
    error = _cli_error(capsys, "analyse", path, "-o", out, "--workers", "4", "--fields", "0")
    assert error.startswith("flowpost analyse: error: analyse with --workers 4 needs about ")
    assert error.endswith(" GiB is available: --workers 2 fits")
    monkeypatch.setattr(memory, "available_memory", lambda: 1000)
    assert _cli_error(capsys, "analyse", path, "-o", out, "--workers", "2", "--fields", "0"
                      ).endswith(" GiB is available: not enough even for --workers 1")
    # density
    assert _cli_error(capsys, "analyse", _massless(tmp_path), "-o", out, "--workers", "1"
                      ).endswith("; pass the particles' density, --density KG/M3")
    assert not out.exists()


def test_the_command_line_summary_says_what_to_pass_in_flags(tmp_path, capsys):
    assert main(["info", str(_timeless(tmp_path))]) == 0
    out = capsys.readouterr().out
    assert "time not recorded: pass the time step, --dt S)" in out
    assert "mass not recorded: pass --density KG/M3 for masses and energies" in out
    # the axes a Rockable conf's gravity asks for (a note, not an error), in both words
    with open_run(ROCKABLE) as run:
        assert "(along -z): axes='x,z,-y' puts Y up" in run.summary()
    assert main(["info", str(ROCKABLE)]) == 0
    assert "(along -z): --axes x,z,-y puts Y up" in capsys.readouterr().out


# -- the one table --------------------------------------------------------------------------------


#: commands with a flag of FLAGS for a parameter of their own (the engine's time step, a count
#: of frames to synthesise, ...), not the library's of that name: their errors keep its words
OWN_FLAGS = {"prepare": {"--dt", "--box"}, "simulate": {"--force"}, "sweep": {"--workers"},
             "calibrate": {"--dt", "--workers"}, "synth": {"--frames"}}


def _subcommands():
    return next(a for a in build_parser()._actions if a.dest == "command").choices


def test_every_parameter_the_readers_name_has_its_flag_in_the_parser():
    assert set(FLAGS) == set(PASS_AS)
    sub = _subcommands()
    for command in ("info", "analyse", "report", "plot", "export", "validate", "compare"):
        options = {s: a for a in sub[command]._actions for s in a.option_strings}
        for name in READER_PARAMETERS:
            flag, metavar = FLAGS[name]
            assert options[flag].metavar == metavar, (command, flag)
        assert sub[command].get_default("word_error") is in_flags
    # prepare's own --dt is the engine's time step: its errors keep the library's words
    assert "--dt" in sub["prepare"]._option_string_actions
    assert sub["prepare"].get_default("word_error") is None


def test_a_command_names_the_flags_it_has_and_only_those():
    """Each command that has the flag of a library parameter (``--force``, ``--workers``, ...)
    words its errors with it; a command's own parameter of that name keeps the library's words."""
    sub = _subcommands()
    for command, parser in sub.items():
        options = {s: a for a in parser._actions for s in a.option_strings}
        word_error = parser.get_default("word_error") or str
        for name, (flag, metavar) in FLAGS.items():
            e = ParameterError(f"`{name}` is wrong; pass `{name}=`", [name])
            if flag in OWN_FLAGS.get(command, ()) or flag not in options:
                # in_flags names every parameter of FLAGS: the library functions a command with
                # the readers' options calls name only those whose flags it has (_flags' docstring)
                if word_error is not in_flags:
                    assert word_error(e) == str(e), (command, name)
                continue
            # a switch is a flag alone (--force), an option its flag and metavar (--workers N)
            assert (options[flag].nargs == 0) == (metavar is None), (command, flag)
            assert options[flag].metavar in (metavar, None), (command, flag)
            said = flag if metavar is None else f"{flag} {metavar}"
            assert word_error(e) == f"{flag} is wrong; pass {said}", (command, name)
    # the demo passes its --force and --workers to the library, and has no --allow-missing
    e = ParameterError("`workers=2` fits; or pass `allow_missing=`", ["workers", "allow_missing"])
    assert sub["demo"].get_default("word_error")(e) == "--workers 2 fits; or pass allow_missing=True"
    assert in_flags_of("workers")(e) == "--workers 2 fits; or pass allow_missing=True"
    with pytest.raises(ValueError, match="expected parameters of FLAGS"):
        in_flags_of("threads")


def _literal_strings(path):
    """The string literals of a module that are not docstrings."""
    tree = ast.parse(path.read_text())
    docs = set()
    for node in ast.walk(tree):
        if isinstance(node, ast.Module | ast.ClassDef | ast.FunctionDef | ast.AsyncFunctionDef):
            body = node.body
            if body and isinstance(body[0], ast.Expr) and isinstance(body[0].value, ast.Constant):
                docs.add(id(body[0].value))
    return [n.value for n in ast.walk(tree) if isinstance(n, ast.Constant)
            and isinstance(n.value, str) and id(n) not in docs]


def _library_modules():
    """The modules whose messages name the parameters of FLAGS: the readers (flowpost.io), the
    analysis, the report and the export (and the synthetic data)."""
    root = pathlib.Path(flowpost.__file__).parent
    yield from sorted(pathlib.Path(flowpost.io.__file__).parent.rglob("*.py"))
    yield from sorted((root / "analysis").rglob("*.py"))
    for name in ("report.py", "export.py", "data.py"):
        yield root / name


def test_no_message_of_the_library_names_a_flag():
    # a flag written out, or made up in an f-string (f"--{name}"); a command the report's page
    # tells of (flowpost export --csv) names none of these
    flags = "|".join(re.escape(flag) for flag, _ in FLAGS.values())
    made = re.compile(rf"(^|[^\w-])({flags})\b|(^|[^\w-])--$")
    paths = list(_library_modules())
    assert {"memory.py", "selection.py", "report.py", "export.py"} <= {p.name for p in paths}
    for path in paths:
        for text in _literal_strings(path):
            assert not made.search(text), (path.name, text)
