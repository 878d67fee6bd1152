"""bench/engine_bench.py --baseline: its argument handling (nothing timed here)."""

import importlib.util
import pathlib
import subprocess

import pytest

ROOT = pathlib.Path(__file__).resolve().parents[1]


@pytest.fixture(scope="module")
def bench():
    spec = importlib.util.spec_from_file_location("engine_bench", ROOT / "bench" / "engine_bench.py")
    mod = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(mod)
    return mod


def test_the_comparison_options_are_left_out_of_the_command(bench):
    argv = ["--bricks", "500", "--baseline", "6686ee1", "--steps=100", "--rounds", "3",
            "--baseline=abc", "--rounds=1", "--warmup", "10"]
    assert bench.without_options(argv) == ["--bricks", "500", "--steps=100", "--warmup", "10"]


def test_a_run_is_read_from_its_output(bench):
    text = ("warm-up: 10 steps in 3.0 s (compile included)\n"
            "bricks 500, threads 1, steps 100, 4.250 ms/step wall, 4.100 ms/step CPU\n"
            "brick_steps_per_s: 1.176e+05\n")
    assert bench.parse_run(text) == (4.25, 1.176e5)
    assert bench.parse_run("ref 0-0.01 s: 6300 bricks, 2000 steps\nbrick_steps_per_s: 9e4\n") \
        == (None, 9e4)
    with pytest.raises(ValueError, match="brick_steps_per_s"):
        bench.parse_run("bricks 500\n")


@pytest.mark.parametrize("argv, message", [
    (["--baseline", "HEAD", "--rest", "run.h5"], "--rest"),
    (["--baseline", "HEAD", "--rounds", "0"], "--rounds 0"),
])
def test_bad_combinations_are_refused(bench, argv, message, capsys):
    with pytest.raises(SystemExit) as e:
        bench.main(argv)
    assert e.value.code == 2
    assert message in capsys.readouterr().err


def test_a_revision_that_is_not_a_commit_is_named(bench):
    if subprocess.run(["git", "rev-parse"], cwd=ROOT, capture_output=True).returncode != 0:
        pytest.skip("not a git checkout")
    with pytest.raises(SystemExit, match="no-such-revision-here: not a commit"):
        bench.baseline_worktree("no-such-revision-here", ROOT)
