"""The ``flowpost`` command line: argparse subcommands over the library (DESIGN.md §7).

Each subcommand parses its arguments and calls library functions; heavy modules (numba kernels,
pyvista, the engine) are imported inside the handler that needs them, so ``flowpost --help`` and
``flowpost info`` start in about a second.

Errors: bad input (a missing or malformed file, a wrong value) prints one line on stderr and exits
with status 2; any other failure prints one line and exits with 1. ``--debug`` shows the traceback.
"""

from __future__ import annotations

import argparse
import sys

EXIT_BAD_INPUT = 2
EXIT_FAILURE = 1


class UsageError(ValueError):
    """Bad command-line input detected by a handler (exit status 2)."""


def _format_size(n: int) -> str:
    for unit in ("B", "KiB", "MiB", "GiB"):
        if n < 1024 or unit == "GiB":
            return f"{n:.0f} {unit}" if unit == "B" else f"{n:.1f} {unit}"
        n /= 1024
    return f"{n} B"  # pragma: no cover


def _g(x: float) -> str:
    return f"{x:.4g}"


# -- info ----------------------------------------------------------------------------------------


def info_text(run) -> str:
    """The summary ``flowpost info`` prints for an open :class:`flowpost.io.Run`."""
    import numpy as np

    lines = []

    def row(key, text):
        lines.append(f"{key:<12}{text}")

    row("file", f"{run.path} ({_format_size(run.file_size)})")
    h5md = ".".join(map(str, run.h5md_version)) or "?"
    creator = " ".join(x for x in run.creator if x) or "unknown"
    row("schema", f"flowpost {run.schema_version}, H5MD {h5md}, written by {creator}")
    if run.n_frames:
        dt = np.diff(run.time)
        every = f", every {_g(float(np.median(dt)))} s" if len(dt) else ""
        row("frames", f"{run.n_frames} (t = {_g(run.time[0])} .. {_g(run.time[-1])} s{every}; "
                      f"steps {run.step[0]} .. {run.step[-1]})")
    else:
        row("frames", "0")
    counts = np.bincount(run.species, minlength=len(run.shapes))
    row("particles", f"{run.n_particles} (total mass {_g(float(run.mass.sum()))} kg)")
    for k, s in enumerate(run.shapes):
        n_faces = int(np.count_nonzero((s.faces >= 0).any(axis=1))) if s.faces.size else 0
        row("shape" if k == 0 else "", f"{k} {s.name!r} x{counts[k]}: {len(s.vertices)} vertices, "
            f"{len(s.edges)} edges, {n_faces} faces, sweep radius {_g(s.sweep_radius)} m, "
            f"volume {_g(s.volume)} m^3")
    contact = run.parameters.get("contact", {})
    if not contact:
        row("contact", "none recorded")
    for k, (cls, p) in enumerate(sorted(contact.items())):
        text = ", ".join(f"{key} {_g(p[key])}{unit}" for key, unit in
                         (("kn", " N/m"), ("en2", ""), ("kt", " N/m"), ("mu", "")) if key in p)
        row("contact" if k == 0 else "", f"{cls}: {text}")
    names = run.energy_names
    row("energy", (", ".join(names) + " (J, cumulative)") if names else "none recorded")
    edges = run.segment_edges
    if edges is not None:
        row("segments", f"{len(edges) - 1} segments of dissipation from X = {_g(edges[0])} to "
                        f"{_g(edges[-1])} m")
    scene = {k: v for k, v in run.scene.items() if np.ndim(v) == 0}
    if scene:
        row("scene", ", ".join(f"{k} = {v if isinstance(v, str) else _g(v)}"
                               for k, v in sorted(scene.items())))
    if run.scenario.strip():
        row("scenario", f"{len(run.scenario.splitlines())} lines of TOML (see the file's "
                        "/parameters/scenario)")
    return "\n".join(lines)


def _cmd_info(args) -> int:
    from flowpost.io import open_run

    with open_run(args.run) as run:
        print(info_text(run))
    return 0


# -- parser --------------------------------------------------------------------------------------


def build_parser() -> argparse.ArgumentParser:
    from flowpost import __version__

    parser = argparse.ArgumentParser(
        prog="flowpost",
        description="Post-process DEM simulations of granular flows (Mollon et al. 2012, "
                    "Appendix A) and run the bundled brick DEM.",
    )
    parser.add_argument("--version", action="version", version=f"flowpost {__version__}")
    parser.add_argument("--debug", action="store_true",
                        help="show the full traceback on errors")
    sub = parser.add_subparsers(dest="command", metavar="COMMAND")

    p = sub.add_parser("info", help="summarise a run file",
                       description="Print a run file's schema version, frames, particles, time "
                                   "span, shapes, contact parameters, energies and size.")
    p.add_argument("run", metavar="RUN.h5", help="run file (flowpost H5MD profile)")
    p.set_defaults(handler=_cmd_info)
    return parser


def main(argv=None) -> int:
    """Entry point of the ``flowpost`` command; returns the exit status."""
    parser = build_parser()
    args = parser.parse_args(argv)
    if args.command is None:
        parser.print_help()
        return EXIT_BAD_INPUT
    try:
        return int(args.handler(args) or 0)
    except KeyboardInterrupt:
        print("flowpost: interrupted", file=sys.stderr)
        return 130
    except Exception as exc:
        if args.debug:
            raise
        bad_input = isinstance(exc, ValueError | FileNotFoundError | FileExistsError |
                               IsADirectoryError | PermissionError | KeyError)
        message = str(exc).strip().splitlines()[0] if str(exc).strip() else type(exc).__name__
        print(f"flowpost {args.command}: error: {message}", file=sys.stderr)
        if not bad_input:
            print("(run with --debug for the traceback)", file=sys.stderr)
        return EXIT_BAD_INPUT if bad_input else EXIT_FAILURE


if __name__ == "__main__":  # pragma: no cover
    sys.exit(main())
