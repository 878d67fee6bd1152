"""The ``flowpost`` command line: argparse subcommands over the library (docs/cli.md).

Each subcommand lives in its own module of :mod:`flowpost.commands` (found automatically), parses its
arguments and calls library functions; heavy modules (numba kernels, pyvista, the engine) are
imported inside the handler that needs them, so ``flowpost --help`` and ``flowpost info`` start in
about a second.

Errors: bad input (a missing or malformed file, a wrong value) prints one line on stderr and exits
with status 2; any other failure prints one line and exits with 1. ``--debug`` shows the traceback.
Where the library's message names its parameters (``dt``), the line of a command that has their
flags names the flags (``--dt``; :mod:`flowpost.commands._flags`).
Output to a pipe that closes early (``flowpost info RUN | head -1``) ends quietly with status 0.
"""

from __future__ import annotations

import argparse
import contextlib
import importlib
import os
import pkgutil
import sys

EXIT_BAD_INPUT = 2
EXIT_FAILURE = 1


_ORDER = ["info", "analyse", "plot", "report", "validate", "compare", "export", "simulate",
          "sweep", "calibrate", "prepare", "demo", "synth"]


class UsageError(ValueError):
    """Bad command-line input detected by a handler (exit status 2)."""


# the library loggers whose INFO records are a command's progress lines, said on stdout as they are
PROGRESS_LOGGERS = ("flowpost.engine.studies.sweep_runner",)
# the library loggers whose INFO records are a command's status lines, said on stderr as they are
STATUS_LOGGERS = ("flowpost.engine.run.demo",)


@contextlib.contextmanager
def speak_logs(command: str, debug: bool = False):
    """The command line's voice for the library's log, while a command runs.

    Warnings of ``flowpost.*`` loggers (the engine's included) (e.g. a figure the report could not
    draw) become one line each on stderr, ``flowpost COMMAND: message``; with ``debug``, every
    record, with tracebacks where the library attaches them. INFO records of
    :data:`PROGRESS_LOGGERS` (a sweep's runs as they finish) are printed on stdout as they are,
    those of :data:`STATUS_LOGGERS` (what the demo is about to simulate) on stderr.
    The loggers are as they were afterwards (``main`` may be called more than once in a
    process)."""
    import logging

    speak = logging.StreamHandler(sys.stderr)
    speak.setFormatter(logging.Formatter(f"flowpost {command}: %(message)s"))
    progress = logging.StreamHandler(sys.stdout)
    progress.setFormatter(logging.Formatter("%(message)s"))
    status = logging.StreamHandler(sys.stderr)
    status.setFormatter(logging.Formatter("%(message)s"))
    level = logging.DEBUG if debug else logging.WARNING
    plan = [(name, speak, level) for name in ("flowpost",)]
    plan += [(name, progress, min(level, logging.INFO)) for name in PROGRESS_LOGGERS]
    plan += [(name, status, min(level, logging.INFO)) for name in STATUS_LOGGERS]
    saved = []
    for name, handler, lvl in plan:
        log = logging.getLogger(name)
        saved.append((log, handler, log.level, log.propagate))
        log.addHandler(handler)
        log.setLevel(lvl)
        log.propagate = False
    try:
        yield
    finally:
        for log, handler, lvl, propagate in reversed(saved):
            log.removeHandler(handler)
            log.setLevel(lvl)
            log.propagate = propagate


# -- parser --------------------------------------------------------------------------------------


def build_parser() -> argparse.ArgumentParser:
    from flowpost.core.version import __version__

    parser = argparse.ArgumentParser(
        prog="flowpost",
        description="Post-process DEM simulations of granular flows (Mollon et al. 2012, "
                    "Appendix A) and run the bundled brick DEM.",
    )
    parser.add_argument("--version", action="version", version=f"flowpost {__version__}")
    parser.add_argument("--debug", action="store_true",
                        help="show the full traceback on errors")
    sub = parser.add_subparsers(dest="command", metavar="COMMAND")
    for name in _command_modules():
        importlib.import_module(f"flowpost.commands.{name}").add_parser(sub)
    for p in sub.choices.values():  # so that `flowpost info RUN --debug` works too
        p.add_argument("--debug", action="store_true", default=argparse.SUPPRESS,
                       help="show the full traceback on errors")
    return parser


def _command_modules() -> list[str]:
    """The modules of :mod:`flowpost.commands`, in the order of :data:`_ORDER`, then any others.

    Each defines ``add_parser(subparsers)``, which adds one subcommand whose ``handler(args)``
    imports what it needs when it runs (so building the parser stays cheap)."""
    import flowpost.commands

    found = {m.name for m in pkgutil.iter_modules(flowpost.commands.__path__)
             if not m.name.startswith("_")}
    return [n for n in _ORDER if n in found] + sorted(found - set(_ORDER))


def main(argv=None) -> int:
    """Entry point of the ``flowpost`` command; returns the exit status."""
    parser = build_parser()
    argv = list(sys.argv[1:] if argv is None else argv)
    args = parser.parse_args(argv)
    args.argv = argv                # the command line as given (kept in what some commands write)
    if args.command is None:
        parser.print_help()
        return EXIT_BAD_INPUT
    try:
        with speak_logs(args.command, args.debug):
            status = int(args.handler(args) or 0)
        sys.stdout.flush()          # inside the try: a closed pipe is reported here, not at exit
        return status
    except BrokenPipeError:
        # the reader of our output went away (`flowpost info RUN | head`): not an error
        with contextlib.suppress(OSError):
            devnull = os.open(os.devnull, os.O_WRONLY)
            os.dup2(devnull, sys.stdout.fileno())
        return 0
    except KeyboardInterrupt:
        print("flowpost: interrupted", file=sys.stderr)
        return 130
    except Exception as exc:
        if args.debug:
            raise
        # bad input: the library's own checks (ValueError and its subclasses: RunFileError,
        # ScenarioError, ...) and files that are not where or what they should be; anything
        # else (a KeyError included) is a failure
        bad_input = isinstance(exc, ValueError | FileNotFoundError | FileExistsError |
                               IsADirectoryError | PermissionError)
        # the library names its parameters (dt); a command that reads runs gives the words of
        # its flags (--dt, flowpost.commands._input.add_input_options)
        text = getattr(args, "word_error", str)(exc).strip()
        message = text.splitlines()[0] if text else type(exc).__name__
        print(f"flowpost {args.command}: error: {message}", file=sys.stderr)
        if not bad_input:
            print("(run with --debug for the traceback)", file=sys.stderr)
        return EXIT_BAD_INPUT if bad_input else EXIT_FAILURE


if __name__ == "__main__":  # pragma: no cover
    sys.exit(main())
