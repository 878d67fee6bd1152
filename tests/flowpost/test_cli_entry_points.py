"""``flowpost synth`` and ``flowpost prepare``, and the module entry point ``synth`` replaced
(``python -m flowpost.data``), which now refuses with a pointer to the command. The other,
``python -m engine.preparation``, went with the top-level ``engine`` package (now
``flowpost.engine``)."""

from __future__ import annotations

import os
import pathlib
import shutil
import sys

import pytest

import flowpost
from flowpost.cli import main
from tests._progress import run_watched

ROOT = pathlib.Path(__file__).resolve().parents[2]


def test_synth_writes_a_run_file(tmp_path, capsys):
    out = tmp_path / "s.h5"
    assert main(["synth", str(out), "--frames", "3", "--particles", "12", "--seed", "4"]) == 0
    assert "wrote" in capsys.readouterr().out
    with flowpost.open_run(out) as run:
        assert (run.n_frames, run.n_particles) == (3, 12)
    assert main(["synth", str(out)]) == 2                    # exists: bad input


def test_prepare_from_the_shipped_state_writes_the_demo_scenario(tmp_path, capsys):
    # the arguments of examples/make_scenarios.sh for reference-small.toml
    (tmp_path / "packings").mkdir()
    shutil.copy(ROOT / "examples" / "packings" / "state-600-shallow-seed0.npz",
                tmp_path / "packings")
    out = tmp_path / "reference-small.toml"
    args = ["--count", "600", "--seed", "0", "--box", "0.4", "0.6", "0.2", "--state",
            str(tmp_path / "packings" / "state-600-shallow-seed0.npz"), "--dt", "2e-5",
            "--t-max", "1.5", "--stop-after", "1.0", "--slope", "45"]
    assert main(["prepare", str(out), *args]) == 0

    def body(p):
        return [line for line in p.read_text().splitlines() if not line.startswith("#")]

    assert body(out) == body(ROOT / "examples" / "reference-small.toml")
    # the header says where the box is and how it is opened
    said = " ".join(line.lstrip("# ") for line in out.read_text().splitlines()
                    if line.startswith("#"))
    assert "Placement lying" in said and "all five walls are removed at t = 0" in said
    assert main(["prepare", str(tmp_path / "x.toml")]) == 2   # neither --state nor --lattice
    assert "exactly one" in capsys.readouterr().err


def test_prepare_offers_the_engine_s_placements():
    from flowpost.cli import build_parser
    from flowpost.engine.setup.preparation import PLACEMENTS, RELEASES

    sub = next(a for a in build_parser()._actions if a.dest == "command")
    prepare = sub.choices["prepare"]
    option = {a.dest: a for a in prepare._actions}
    assert tuple(option["placement"].choices) == PLACEMENTS
    assert option["placement"].default == PLACEMENTS[0]
    assert option["clearance"].default is None      # each placement's own default
    assert tuple(option["release"].choices) == tuple(RELEASES)
    assert option["release"].default is None        # each placement's own default


@pytest.mark.parametrize("module, args, made, command", [
    ("flowpost.data", ["old.h5", "--frames", "2", "--particles", "5"], "old.h5", "flowpost synth"),
])
def test_removed_module_entry_points_name_their_command(tmp_path, module, args, made, command):
    env = dict(os.environ, PYTHONPATH=os.pathsep.join(
        [str(ROOT), *filter(None, [os.environ.get("PYTHONPATH")])]))
    r = run_watched([sys.executable, "-m", module, *args], cwd=tmp_path, env=env)
    assert r.returncode == 1, (r.returncode, r.stderr)
    assert f"python -m {module} was removed" in r.stderr and command in r.stderr
    assert not (tmp_path / made).exists()
