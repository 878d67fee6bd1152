"""The README's "Using it" example, run exactly as a new user runs it: saved as ``snippet.py`` in
a folder of its own, beside the run file ``flowpost synth run.h5`` writes, and run with
``python snippet.py`` in a real process (a script without ``if __name__ == "__main__":``, whose
analysis must not start workers that run the script again)."""

from __future__ import annotations

import pathlib
import re
import shutil
import sys
import types

import pytest

from tests._progress import run_watched

README = pathlib.Path(__file__).resolve().parents[2] / "README.md"
FLOWPOST = shutil.which("flowpost")


def _section() -> str:
    text = README.read_text(encoding="utf-8")
    m = re.search(r"^## Using it\n(.*?)(?=^## )", text, re.S | re.M)
    assert m, "README.md has no '## Using it' section"
    return m.group(1)


def _blocks(section: str) -> list[tuple[str, str]]:
    return re.findall(r"^```(\w*)\n(.*?)^```", section, re.S | re.M)


def _example() -> tuple[str, list[str]]:
    """The example's code and the lines the README says it prints (the plain block after it)."""
    blocks = _blocks(_section())
    k = next(k for k, (lang, _) in enumerate(blocks) if lang == "python")
    lang, printed = blocks[k + 1]
    assert lang == "", "the block after the example should be its output"
    return blocks[k][1], printed.strip().splitlines()


def test_the_readme_example_runs_as_a_plain_script(tmp_path):
    code, printed = _example()
    assert "__main__" not in code            # the case that broke: no guard in the script
    assert "flowpost synth run.h5" in _section()
    cmd = [FLOWPOST] if FLOWPOST else [sys.executable, "-m", "flowpost.cli"]
    run_watched([*cmd, "synth", "run.h5"], cwd=tmp_path, check=True)
    (tmp_path / "snippet.py").write_text(code, encoding="utf-8")

    r = run_watched([sys.executable, "snippet.py"], cwd=tmp_path)

    assert r.returncode == 0, r.stderr
    assert "Traceback" not in r.stderr and "bootstrapping" not in r.stderr
    assert "BrokenProcessPool" not in r.stderr
    assert r.stdout.strip().splitlines() == printed
    # what the printed lines must say on their own: synth's defaults (20 frames 0.01 s apart, 200
    # bricks), and the analysis agreeing with the example's own eviction and envelope
    assert printed[0] == "20 frames, 200 bricks, last at 0.19 s"
    by_hand = re.fullmatch(r"(\d+) kept, envelope ([0-9.]+) L", printed[1])
    analysed = re.fullmatch(r"analyse: (\d+) kept, envelope ([0-9.]+) L", printed[2])
    assert by_hand and analysed and by_hand.groups() == analysed.groups()
    n_kept, litres = int(by_hand[1]), float(by_hand[2])
    assert 0 < n_kept <= 200
    # the envelope holds at least the kept bricks' own volume (31 x 8 x 15 mm each) and at most
    # the box around them: synth's 0.2 x 0.1 x 0.2 m block, stretched along X by the speeds'
    # spread (1 to 2 m/s decaying to 0 at T = 0.19 s: 1 m/s * T / 2), plus a brick's diagonal
    diagonal = (0.031 ** 2 + 0.008 ** 2 + 0.015 ** 2) ** 0.5
    box = (0.2 + 0.19 / 2 + diagonal) * (0.1 + diagonal) * (0.2 + diagonal)
    assert n_kept * 0.031 * 0.008 * 0.015 * 1e3 < litres < box * 1e3


def _fake_main(monkeypatch, tmp_path, source):
    from flowpost.analysis import _frames

    script = tmp_path / "script.py"
    script.write_text(source)
    main = types.ModuleType("__main__")
    main.__file__ = str(script)
    monkeypatch.setitem(sys.modules, "__main__", main)
    return _frames._unguarded_script


@pytest.mark.parametrize("source, unguarded", [
    ("import flowpost as fp\nfp.analyse(fp.open_run('r.h5'))\n", True),
    ("import flowpost as fp\nif __name__ == '__main__':\n    fp.analyse(fp.open_run('r.h5'))\n",
     False),
    ("def main():\n    pass\n\nif '__main__' == __name__:\n    main()\n", False),
    ("this is not python (\n", False),       # not a script Python could have run: no guessing
])
def test_a_script_is_unguarded_only_without_the_main_test(monkeypatch, tmp_path, source,
                                                         unguarded):
    assert _fake_main(monkeypatch, tmp_path, source)() is unguarded


def test_an_unguarded_script_maps_its_frames_in_its_own_process(monkeypatch, tmp_path):
    from flowpost.analysis import _frames

    _fake_main(monkeypatch, tmp_path, "x = 1\n")
    pool = []
    monkeypatch.setattr(_frames, "_map_pool", lambda *a: pool.append(a))
    assert _frames.map_frames(abs, [-1, 2, -3], workers=2) == [1, 2, 3]
    assert pool == []


def test_without_a_script_file_the_pool_is_used(monkeypatch):
    from flowpost.analysis import _frames

    monkeypatch.setitem(sys.modules, "__main__", types.ModuleType("__main__"))   # python -c, REPL
    pool = []
    monkeypatch.setattr(_frames, "_map_pool", lambda task, frames, *a: pool.append(frames) or
                        [task(i) for i in frames])
    assert _frames.map_frames(abs, [-1, 2], workers=2) == [1, 2]
    assert pool == [[-1, 2]]


def test_synth_refuses_an_existing_file_naming_the_flag(tmp_path):
    cmd = [FLOWPOST] if FLOWPOST else [sys.executable, "-m", "flowpost.cli"]
    run_watched([*cmd, "synth", "run.h5", "--frames", "2"], cwd=tmp_path, check=True)
    before = (tmp_path / "run.h5").read_bytes()
    r = run_watched([*cmd, "synth", "run.h5", "--frames", "3"], cwd=tmp_path)
    assert r.returncode == 2
    lines = r.stderr.strip().splitlines()
    assert len(lines) == 1 and "run.h5 exists" in lines[0]
    assert "--overwrite" in lines[0] and "overwrite=True" not in lines[0]
    assert (tmp_path / "run.h5").read_bytes() == before          # left as it was
    r = run_watched([*cmd, "synth", "run.h5", "--frames", "3", "--overwrite"], cwd=tmp_path)
    assert r.returncode == 0 and (tmp_path / "run.h5").read_bytes() != before
