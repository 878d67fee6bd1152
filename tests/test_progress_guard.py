"""The suite's hang guard (tests/_progress.py): a command is stopped when it shows no progress
for ``idle`` seconds, never because it ran long.

The commands are ``sh`` loops (they start in milliseconds); ``idle`` is 1-2 s, ten to twenty
times the longest pause of a healthy command here. Where a command must be quiet for the
guard to act, it first says "started", the test waits for that line under the default guard,
and only then shortens ``idle``: what follows is a ``sleep 60``, quiet by construction.
"""

from __future__ import annotations

import os
import pathlib
import subprocess
import sys
import time

import pytest

from tests._progress import IDLE, Watched, run_watched, wait_until


def _sh(script):
    return ["sh", "-c", script]


def test_a_command_printing_steadily_runs_past_its_idle_limit():
    # 40 lines 0.1 s apart: about 4 s, twice the idle limit
    res = run_watched(_sh("i=0; while [ $i -lt 40 ]; do echo line $i; i=$((i+1)); sleep 0.1; "
                          "done; echo to stderr >&2"), idle=2)
    assert res.returncode == 0
    assert res.stdout.splitlines() == [f"line {i}" for i in range(40)]
    assert res.stderr == "to stderr\n"


def _quiet_after_start(tmp_path, **kw):
    """A command that prints "started" and sleeps a minute; returns it once "started" is read."""
    marker = tmp_path / "finished"
    w = Watched(_sh(f"echo started; echo on stderr too >&2; sleep 60; touch {marker}"), **kw)
    assert w.wait_until(lambda: "started" in w.stdout and w.stderr, "its first lines")
    return w, marker


def test_a_quiet_command_is_stopped_with_a_message_naming_what_was_awaited(tmp_path):
    w, marker = _quiet_after_start(tmp_path)
    w.idle = 1.5
    t0 = time.monotonic()
    with w, pytest.raises(AssertionError) as err:
        w.wait(waiting_for="the answer to everything")
    assert time.monotonic() - t0 >= 1.5          # not before its idle limit
    assert w.returncode == -9                     # killed, not ended by itself
    assert not marker.exists()                    # its sleep 60 never finished
    text = str(err.value)
    assert "sleep 60" in text                     # the command
    assert "the answer to everything" in text     # what the test waited for
    assert "a new line on its stdout or stderr" in text
    assert "stdout: started" in text and "stderr: on stderr too" in text  # its last lines
    assert text.startswith("`sh -c ") and "made no progress for " in text


def test_the_default_message_names_the_command(tmp_path):
    w, _ = _quiet_after_start(tmp_path)
    w.idle = 1
    with w, pytest.raises(AssertionError, match=r"waited for `sh -c .*` to finish"):
        w.wait()


def test_a_growing_file_is_progress_and_its_absence_is_named(tmp_path):
    """The demo's case: nothing printed, a run file written frame by frame."""
    grown = tmp_path / "run.h5"
    script = (f"i=0; while [ $i -lt 30 ]; do echo frame >> {grown}; i=$((i+1)); sleep 0.1; done")
    res = run_watched(_sh(script), idle=1.5, watch=[grown])
    assert res.returncode == 0 and res.stdout == ""
    assert grown.read_text().count("frame") == 30
    # the same command, its file not watched: stopped (its first file write comes at once,
    # so the command is quiet from its start)
    other = tmp_path / "other.h5"
    with pytest.raises(AssertionError) as err:
        run_watched(_sh(script.replace(str(grown), str(other)) + "; sleep 60"), idle=1.5,
                    watch=[tmp_path / "elsewhere.h5"], waiting_for="the simulation")
    assert f"a change in {tmp_path / 'elsewhere.h5'}" in str(err.value)
    assert "the simulation" in str(err.value) and "(nothing)" in str(err.value)


def test_files_added_to_a_watched_folder_are_progress(tmp_path):
    out = tmp_path / "report"
    out.mkdir()
    script = f"i=0; while [ $i -lt 30 ]; do : > {out}/fig$i.png; i=$((i+1)); sleep 0.1; done"
    res = run_watched(_sh(script), idle=1.5, watch=[out])
    assert res.returncode == 0
    assert len(list(out.glob("fig*.png"))) == 30


def test_much_output_on_both_pipes_does_not_block_the_command():
    # 4 MiB on each pipe, far beyond a pipe's 64 KiB buffer
    code = ("import sys\nfor i in range(65536):\n    sys.stdout.write('o' * 63 + '\\n')\n"
            "    sys.stderr.write('e' * 63 + '\\n')\n")
    res = run_watched([sys.executable, "-c", code], idle=IDLE)
    assert res.returncode == 0
    assert len(res.stdout) == len(res.stderr) == 65536 * 64


def test_check_and_input_and_keywords_work_as_in_subprocess_run(tmp_path):
    with pytest.raises(subprocess.CalledProcessError) as err:
        run_watched(_sh("echo why >&2; exit 3"), check=True)
    assert err.value.returncode == 3 and err.value.stderr == "why\n"
    res = run_watched(_sh("read a; echo got $a; pwd; echo $FLOWPOST_X"), input="this\n",
                      cwd=tmp_path, env=dict(os.environ, FLOWPOST_X="set"))
    assert res.stdout.splitlines() == ["got this", str(tmp_path.resolve()), "set"]
    # stdin defaults to nothing (a command that reads it gets end-of-file, not a hang)
    assert run_watched(_sh("cat; echo eof")).stdout == "eof\n"
    # a stdout given by the caller goes there and is not read
    with open(tmp_path / "out.txt", "w") as f:
        res = run_watched(_sh("echo to the file; echo err >&2"), stdout=f)
    assert (tmp_path / "out.txt").read_text() == "to the file\n"
    assert res.stdout == "" and res.stderr == "err\n"


def test_wait_until_reports_a_command_that_ended_first():
    w = Watched(_sh("echo bye"))
    with w:
        assert w.wait_until(lambda: False, "a condition that never holds") is False
        assert w.returncode == 0 and w.stdout == "bye\n"


def _alive(pid) -> bool:
    """The process exists and is not a zombie (Linux /proc)."""
    try:
        state = pathlib.Path(f"/proc/{pid}/stat").read_text().rsplit(")", 1)[1].split()[0]
    except (OSError, IndexError):
        return False
    return state != "Z"


@pytest.mark.skipif(not pathlib.Path("/proc/self/stat").exists(), reason="needs Linux /proc")
def test_a_stopped_command_takes_its_children_with_it(tmp_path):
    w = Watched(_sh("sleep 60 & echo child $!; wait"))
    with w:
        assert w.wait_until(lambda: w.stdout.startswith("child "), "the child's PID")
        child = int(w.stdout.split()[1])
        assert _alive(child)
        w.idle = 1
        with pytest.raises(AssertionError):
            w.wait()
    wait_until(lambda: not _alive(child), waiting_for="the killed command's child to end")


def test_wait_until_fails_after_idle_seconds_without_a_change(tmp_path):
    with pytest.raises(AssertionError, match="waited for the flag file .*none to watch"):
        wait_until(lambda: (tmp_path / "flag").exists(), waiting_for="the flag file", idle=1)
    # a folder that keeps changing keeps it waiting past its idle limit
    with Watched(_sh(f"i=0; while [ $i -lt 30 ]; do : > {tmp_path}/f$i; i=$((i+1)); sleep 0.1; "
                     f"done; : > {tmp_path}/flag")) as w:
        wait_until(lambda: (tmp_path / "flag").exists(), waiting_for="the flag file", idle=1.5,
                   watch=[tmp_path])
        assert w.wait() == 0
