"""The kernel warm-up of ``flowpost demo`` (flowpost.commands._warmup): a cache filler that can fail or be
stopped without consequence, and that leaves nothing behind.

Whether it covers the kernels a report needs is measured, not asserted here: a cold cache costs
about a minute of compiling (``python bench/compile_bench.py --warmup`` lists what the analysis and
the report still compile after it; bench/README.md has the table).
"""

from __future__ import annotations

import logging
import subprocess
import sys
import tempfile

import pytest

from flowpost.commands._warmup import Warmup, kernels_cached, start_warmup, warm_kernels
from tests._progress import wait_until


def _child(code: str) -> Warmup:
    log = tempfile.TemporaryFile(mode="w+")
    proc = subprocess.Popen([sys.executable, "-c", code], stdout=subprocess.DEVNULL, stderr=log)
    return Warmup(proc, log)


def _ended(w: Warmup) -> Warmup:
    """``w`` once its child has ended, however long the machine takes to start Python; then
    :meth:`Warmup.wait` (no time limit) reports on an ended child."""
    wait_until(lambda: w.process.poll() is not None, waiting_for="the warm-up child to end")
    return w


def test_a_failed_warmup_reports_false_and_logs_why(caplog):
    w = _ended(_child("import sys; sys.stderr.write('no kernels today'); sys.exit(3)"))
    with caplog.at_level(logging.INFO, logger="flowpost.commands._warmup"):
        assert w.wait() is False
    assert "exit status 3" in caplog.text and "no kernels today" in caplog.text


def test_a_successful_warmup_reports_true():
    assert _ended(_child("pass")).wait() is True


def test_a_warmup_past_its_time_is_stopped():
    # Not a verdict on speed: the child sleeps 60 s, so it cannot have ended 0.5 s after its
    # start on any machine (a slower one only makes that surer); what is tested is what the
    # warm-up does at its time limit.
    w = _child("import time; time.sleep(60)")
    assert w.wait(timeout=0.5) is False
    assert w.process.poll() is not None        # stopped, not left running


def test_stop_after_the_end_is_harmless():
    w = _ended(_child("pass"))
    assert w.wait()
    w.stop()
    assert w.process.returncode == 0


@pytest.mark.parametrize("env", [{"FLOWPOST_NO_WARMUP": "1"}, {"NUMBA_DISABLE_JIT": "1"}])
def test_no_warmup_when_switched_off_or_without_jit(monkeypatch, env):
    for k, v in env.items():
        monkeypatch.setenv(k, v)
    assert start_warmup() is None


def test_no_warmup_when_the_cache_folder_is_not_writable(monkeypatch, tmp_path):
    folder = tmp_path / "ro"
    folder.mkdir()
    folder.chmod(0o500)
    monkeypatch.setenv("NUMBA_CACHE_DIR", str(folder))
    monkeypatch.delenv("FLOWPOST_NO_WARMUP", raising=False)
    import os
    if os.access(folder, os.W_OK):                     # root writes anywhere
        pytest.skip("this user can write to a read-only folder")
    assert start_warmup() is None


@pytest.mark.slow  # a small analysis and report in this process (kernels cached: about 25 s)
def test_warm_kernels_leaves_nothing_behind(tmp_path):
    assert warm_kernels(folder=tmp_path, force=True) is True
    assert list(tmp_path.iterdir()) == []
    # after that analysis the kernels are in the cache, so a second warm-up does nothing
    assert kernels_cached()
    assert warm_kernels(folder=tmp_path) is False


def test_kernels_not_in_the_cache_are_not_cached(monkeypatch):
    import flowpost.fronts._lowess_kernels as lk

    class NoIndex:
        def _load_index(self):
            return {}

    class Cache:
        _cache_file = NoIndex()

    monkeypatch.setattr(lk.local_linear_fit, "_cache", Cache())
    assert kernels_cached() is False


def test_a_surprise_in_numbas_internals_means_not_cached(monkeypatch):
    import flowpost.fronts._lowess_kernels as lk

    monkeypatch.setattr(lk.local_linear_fit, "_cache", object())
    assert kernels_cached() is False
