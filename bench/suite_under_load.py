"""The test suite on a busy machine (issue 46): the README's test command beside K busy processes.

Starts K pure-Python spin loops (each a ``python -c`` process that keeps one core busy), runs the
README's test command, ``pytest``, from the repository root in this environment, and reports
what pytest counted (passed, failed, skipped, ...), the tests that failed, the wall time, and
the load average while it ran. The spin loops are stopped by their PIDs at the end, also on
Ctrl-C or SIGTERM (and each ends by itself if this script dies without stopping it).

    python bench/suite_under_load.py --load 2                  # this checkout, this environment
    python bench/suite_under_load.py --load 2 --fresh          # a fresh clone in a new venv
    python bench/suite_under_load.py --dry-run                 # one small test file, K = 1

``--fresh`` does what ``.ci/run`` does in a temporary folder: ``git clone`` of this repository
(its committed HEAD: uncommitted changes are not in the clone), a new virtual environment,
``pip install -e ".[test]"`` (its time reported apart; the spin loops already run), then
``pytest`` in the clone. ``--pytest-args`` are added to the command (the pyproject's ``addopts``
still apply: ``-n auto``, one worker per CPU). ``--json OUT`` writes the report as JSON.

The whole suite takes 20-40 minutes of every core; the exit status is pytest's.
"""

from __future__ import annotations

import argparse
import json
import os
import pathlib
import re
import shlex
import shutil
import signal
import subprocess
import sys
import tempfile
import threading
import time

ROOT = pathlib.Path(__file__).resolve().parents[1]

#: a spin loop that keeps one core busy, and ends when its parent (this script) is gone
SPIN = ("import os\n"
        "parent = os.getppid()\n"
        "while os.getppid() == parent:\n"
        "    for _ in range(1_000_000):\n"
        "        pass\n")

#: what ``--dry-run`` runs: one small file in one process
DRY_RUN_ARGS = "-n 0 -q tests/test_lazy_names.py"

#: seconds between two samples of the load average
SAMPLE_S = 10.0

_OUTCOMES = ("failed", "passed", "skipped", "xfailed", "xpassed", "error", "errors",
             "deselected", "warning", "warnings", "rerun")


def parse_summary(lines):
    """pytest's counts from its last summary line (``1 failed, 911 passed, 4 skipped in
    1885.92s``), its own time in seconds, and the names on its ``FAILED``/``ERROR`` lines.

    Examples
    --------
    >>> counts, seconds, failed = parse_summary(["FAILED tests/a.py::t - boom",
    ...     "==== 1 failed, 9 passed, 2 skipped in 12.50s ===="])
    >>> counts, seconds, failed
    ({'failed': 1, 'passed': 9, 'skipped': 2}, 12.5, ['tests/a.py::t'])
    """
    counts, seconds = {}, None
    for line in reversed(lines):
        m = re.search(r" in ([0-9.]+)s\b", line)
        pairs = re.findall(r"(\d+) (" + "|".join(_OUTCOMES) + r")\b", line)
        if m and pairs:
            seconds = float(m.group(1))
            for n, what in pairs:
                what = {"errors": "error", "warnings": "warning"}.get(what, what)
                counts[what] = counts.get(what, 0) + int(n)
            break
    failed = [line.split()[1] for line in lines
              if line.startswith(("FAILED ", "ERROR ")) and len(line.split()) > 1]
    return counts, seconds, failed


class Busy:
    """K spin loops, started at once; :meth:`stop` ends them by their PIDs."""

    def __init__(self, k: int):
        self.procs = [subprocess.Popen([sys.executable, "-c", SPIN], stdin=subprocess.DEVNULL,
                                       stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
                      for _ in range(k)]

    @property
    def pids(self):
        return [p.pid for p in self.procs]

    def stop(self) -> None:
        for p in self.procs:
            if p.poll() is None:
                p.terminate()
        for p in self.procs:
            try:
                p.wait(timeout=10)
            except subprocess.TimeoutExpired:
                p.kill()
                p.wait()


class LoadSampler(threading.Thread):
    """The 1-minute load average every :data:`SAMPLE_S` seconds until :meth:`stop`."""

    def __init__(self):
        super().__init__(daemon=True)
        self.samples = []
        self._done = threading.Event()

    def run(self):
        while True:
            self.samples.append(os.getloadavg()[0])
            if self._done.wait(SAMPLE_S):
                self.samples.append(os.getloadavg()[0])
                return

    def stop(self):
        self._done.set()
        self.join()

    def summary(self):
        s = self.samples
        if not s:
            return {}
        return {"min": min(s), "mean": sum(s) / len(s), "max": max(s), "samples": len(s),
                "every_s": SAMPLE_S}


class _Child:
    """The command now running, so that a signal handler can stop it by its PID."""
    proc: subprocess.Popen | None = None


def _run_streamed(cmd, cwd, env, log, lines=None):
    """Run ``cmd``, its stdout and stderr copied line by line to ours (and to ``log``) and
    appended to ``lines``; returns its exit status and the lines."""
    lines = [] if lines is None else lines
    proc = subprocess.Popen(cmd, cwd=cwd, env=env, stdin=subprocess.DEVNULL,
                            stdout=subprocess.PIPE, stderr=subprocess.STDOUT, text=True,
                            errors="replace", bufsize=1)
    _Child.proc = proc
    try:
        for line in proc.stdout:
            sys.stdout.write(line)
            sys.stdout.flush()
            if log is not None:
                log.write(line)
            lines.append(line.rstrip("\n"))
        return proc.wait(), lines
    finally:
        _Child.proc = None
        if proc.poll() is None:
            proc.terminate()
            try:
                proc.wait(timeout=30)
            except subprocess.TimeoutExpired:
                proc.kill()
                proc.wait()
        proc.stdout.close()


def _fresh_checkout(tmp: pathlib.Path, env, log):
    """Clone the repository into ``tmp``, make a venv and install it as .ci/run does; returns
    the clone, its venv's bin folder and the install's wall time."""
    clone, venv = tmp / "flowpost", tmp / "venv"
    subprocess.run(["git", "clone", "--quiet", "--no-hardlinks", str(ROOT), str(clone)],
                   check=True)
    t0 = time.perf_counter()
    for cmd in ([sys.executable, "-m", "venv", str(venv)],
                [str(venv / "bin" / "pip"), "install", "-e", ".[test]"]):
        rc, _ = _run_streamed(cmd, clone, env, log)
        if rc != 0:
            raise SystemExit(f"suite_under_load: {shlex.join(cmd)} failed with status {rc}")
    return clone, venv / "bin", time.perf_counter() - t0


def _pytest(bindir: pathlib.Path):
    exe = bindir / "pytest"
    return [str(exe)] if exe.exists() else [str(bindir / "python"), "-m", "pytest"]


def _on_sigterm(signum, frame):
    raise SystemExit(128 + signum)


def main(argv=None) -> int:
    p = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    p.add_argument("--load", type=int, default=None, metavar="K",
                   help="busy processes beside the suite (default 2; 1 with --dry-run)")
    p.add_argument("--fresh", action="store_true",
                   help="a fresh clone in a new virtual environment (as .ci/run)")
    p.add_argument("--pytest-args", default="", metavar="ARGS",
                   help="added to the pytest command (one string, split as a shell would)")
    p.add_argument("--dry-run", action="store_true",
                   help=f"check this script: K = 1 and --pytest-args '{DRY_RUN_ARGS}' "
                        "unless given")
    p.add_argument("--json", metavar="OUT.json", help="write the report here as well")
    p.add_argument("--log", metavar="OUT.log", help="copy pytest's output here as well")
    p.add_argument("--keep", action="store_true", help="keep --fresh's temporary folder")
    args = p.parse_args(argv)
    if args.load is None:
        args.load = 1 if args.dry_run else 2
    if args.dry_run:
        args.pytest_args = args.pytest_args or DRY_RUN_ARGS
    if args.load < 0:
        p.error(f"--load {args.load}: expected 0 or more busy processes")
    if shutil.which("git") is None and args.fresh:
        p.error("--fresh needs git")

    signal.signal(signal.SIGTERM, _on_sigterm)
    env = dict(os.environ, MPLBACKEND="Agg")
    log = open(args.log, "w") if args.log else None
    tmp = pathlib.Path(tempfile.mkdtemp(prefix="suite-under-load-")) if args.fresh else None
    report = {"load_processes": args.load, "cpus": len(os.sched_getaffinity(0))
              if hasattr(os, "sched_getaffinity") else os.cpu_count(),
              "fresh": args.fresh, "load_average_before": os.getloadavg()[0]}
    lines = []
    busy = Busy(args.load)
    print(f"suite_under_load: {args.load} busy process(es), PIDs {busy.pids}", flush=True)
    sampler = LoadSampler()
    sampler.start()
    try:
        if args.fresh:
            cwd, bindir, install_s = _fresh_checkout(tmp, env, log)
            report["install_s"] = round(install_s, 1)
        else:
            cwd, bindir = ROOT, pathlib.Path(sys.executable).parent
        cmd = _pytest(bindir) + shlex.split(args.pytest_args)
        report["command"] = shlex.join(cmd)
        print(f"suite_under_load: running `{shlex.join(cmd)}` in {cwd}", flush=True)
        t0 = time.perf_counter()
        rc, _ = _run_streamed(cmd, cwd, env, log, lines)
        report["wall_s"] = round(time.perf_counter() - t0, 1)
    except KeyboardInterrupt:
        print("suite_under_load: interrupted", file=sys.stderr)
        rc = 130
    finally:
        child = _Child.proc
        if child is not None and child.poll() is None:
            child.terminate()
        busy.stop()
        sampler.stop()
        if log is not None:
            log.close()
        if tmp is not None and not args.keep:
            shutil.rmtree(tmp, ignore_errors=True)
    counts, seconds, failed = parse_summary(lines)
    report.update(exit_status=rc, counts=counts, pytest_s=seconds, failed=failed,
                  load_average=sampler.summary())
    la = report["load_average"]
    print("\nsuite_under_load: report")
    print(f"  {args.load} busy process(es) beside `{report.get('command', 'pytest')}` on "
          f"{report['cpus']} CPU(s){' (fresh clone, new venv)' if args.fresh else ''}")
    if "install_s" in report:
        print(f"  install: {report['install_s']:.0f} s")
    print("  result: " + (", ".join(f"{n} {k}" for k, n in counts.items()) or "no summary line")
          + f" (pytest exit status {rc})")
    for name in failed:
        print(f"    failed: {name}")
    if "wall_s" in report:
        own = f" (pytest's own {seconds:.1f} s)" if seconds is not None else ""
        print(f"  wall time: {report['wall_s']:.1f} s{own}")
    if la:
        print(f"  load average (1 min) while it ran: min {la['min']:.2f}, mean {la['mean']:.2f}, "
              f"max {la['max']:.2f} ({la['samples']} samples, every {SAMPLE_S:.0f} s); "
              f"before the start {report['load_average_before']:.2f}")
    if args.json:
        pathlib.Path(args.json).write_text(json.dumps(report, indent=2) + "\n")
    return rc


if __name__ == "__main__":
    sys.exit(main())
