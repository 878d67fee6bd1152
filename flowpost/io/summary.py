"""A run's summary in words: what ``flowpost info`` prints and ``flowpost report`` shows.

It reads only a :class:`flowpost.io.Run`'s public attributes, so it stands below the run and its
readers; :meth:`flowpost.io.Run.summary` returns it. What it tells a user to pass (a time step, a
density) names the readers' parameters in Python's words, or in the words of a ``spelling`` (the
command line's flags, :mod:`flowpost.io.wording`).
"""

from __future__ import annotations

from flowpost.io.wording import Spelling, Worded, worded

__all__ = ["summary_text"]

# what to pass for the times of a run whose reader says nothing of its own (``time_hint``)
_TIME_HINT = Worded("the time step, `dt=`", ["dt"])
_MASS_HINT = Worded("mass not recorded: pass `density=` for masses and energies", ["density"])


def _format_size(n: int) -> str:
    for unit in ("B", "KiB", "MiB", "GiB"):
        if n < 1024 or unit == "GiB":
            return f"{n:.0f} {unit}" if unit == "B" else f"{n:.1f} {unit}"
        n /= 1024
    return f"{n} B"  # pragma: no cover


def _g(x: float) -> str:
    return f"{x:.4g}"


def _time_hint(run, spelling: Spelling | None) -> str:
    return worded(getattr(run, "time_hint", "") or _TIME_HINT, spelling)


def _frames_text(run, spelling: Spelling | None = None) -> list[tuple[str, str]]:
    """The ``frames`` row (and a ``time`` note, and the empty frames) of the summary."""
    import numpy as np

    rows = []
    if not run.n_frames:
        return [("frames", "0")]
    steps = f"steps {run.step[0]} .. {run.step[-1]}"
    if not np.all(np.isfinite(run.time)):
        ds = np.diff(run.step)
        every = (f" every {ds[0]}" if len(ds) and np.all(ds == ds[0]) else
                 f" every {ds.min()} .. {ds.max()}" if len(ds) else "")
        rows.append(("frames", f"{run.n_frames} ({steps}{every}; time not recorded: pass "
                               f"{_time_hint(run, spelling)})"))
    else:
        dt = np.diff(run.time)
        every = ""
        if len(dt):
            lo, hi = float(dt.min()), float(dt.max())
            every = (f", every {_g(float(np.median(dt)))} s" if hi - lo <= 1e-6 * hi else
                     f", every {_g(lo)} .. {_g(hi)} s (intervals vary)")
        rows.append(("frames", f"{run.n_frames} (t = {_g(run.time[0])} .. {_g(run.time[-1])} s"
                               f"{every}; {steps})"))
    if run.time_source and run.time_source != "recorded":
        rows.append(("time", f"from {run.time_source}"))
    empty = run.empty_frames
    if len(empty):
        listed = ", ".join(str(i) for i in empty[:8]) + (" ..." if len(empty) > 8 else "")
        many = len(empty) > 1
        rows.append(("empty", f"{len(empty)} frame{'s' if many else ''} with no particles "
                              f"({listed}); analyses skip {'them' if many else 'it'}"))
    return rows


def _schema_text(run) -> str:
    h5md = ".".join(map(str, run.h5md_version)) or "?"
    creator = " ".join(x for x in run.creator if x) or "unknown"
    if run.format == "flowpost":
        return f"flowpost {run.schema_version}, H5MD {h5md}, written by {creator}"
    if run.format == "h5md":
        return f"H5MD {h5md} from another code (not a flowpost run file), written by {creator}"
    if run.format == "series":
        columns = getattr(run, "columns", ())
        return (f"{run.label}, one file a frame (not a flowpost run file)" if
                len(run.files) == run.n_frames else f"{run.label} (not a flowpost run file)") + (
            f", columns {' '.join(columns)}" if columns else "")
    return f"LAMMPS/LIGGGHTS text dump, columns {' '.join(getattr(run, 'columns', ()))}"


def _series_text(run, spelling: Spelling | None = None) -> str:
    """The first row of a series' summary: its files, and where its times come from."""
    files = run.files
    names = files[0].name if len(files) == 1 else f"{files[0].name} .. {files[-1].name}"
    time = (f"time from {run.time_source}" if run.time_source else
            f"time not recorded: pass {_time_hint(run, spelling)}")
    return (f"{run.path}: {len(files)} file{'s' * (len(files) > 1)}, {names} "
            f"({_format_size(run.file_size)}); {time}")


def summary_text(run, spelling: Spelling | None = None) -> str:
    """The summary of an open :class:`flowpost.io.Run` (what ``flowpost info`` prints and the
    report shows): file, schema, frames, particles, shapes, contact parameters, energies, scene.

    Parameters
    ----------
    run : Run
        The run.
    spelling : Spelling, optional
        The words for the readers' parameters it tells to pass (:mod:`flowpost.io.wording`);
        default the run's own :attr:`~flowpost.io.Run.spelling`, else Python's.

    Returns
    -------
    str
        One ``key  text`` row per line.
    """
    import numpy as np

    if spelling is None:
        spelling = getattr(run, "spelling", None)
    lines = []

    def row(key, text):
        lines.append(f"{key:<12}{text}")

    if run.format == "series":
        row("series", _series_text(run, spelling))
    else:
        row("file", f"{run.path} ({_format_size(run.file_size)})")
    if getattr(run, "series_note", ""):
        row("note", run.series_note)
    row("schema", _schema_text(run))
    if run.units_note:
        row("units", worded(run.units_note, spelling))
    for key, text in _frames_text(run, spelling):
        row(key, text)
    counts = np.bincount(run.species, minlength=len(run.shapes))
    mass = np.asarray(run.mass, dtype=np.float64)
    if np.all(np.isfinite(mass)):
        total = f"total mass {_g(float(mass.sum()))} kg"
    elif np.any(np.isfinite(mass)):
        total = (f"mass of {int(np.isfinite(mass).sum())} recorded, total "
                 f"{_g(float(np.nansum(mass)))} kg")
    else:
        total = _MASS_HINT.worded(spelling)
    row("particles", f"{run.n_particles} ({total})")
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
    if names:
        # the potential, kinetic and elastic energies are each frame's; only the dissipated
        # ones are sums since t = 0
        now = [n for n in names if not n.startswith("dissipated")]
        summed = [n for n in names if n.startswith("dissipated")]
        parts = ([", ".join(now) + " (J, at each frame)"] if now else []) + \
                ([", ".join(summed) + " (J, cumulative since t = 0)"] if summed else [])
        row("energy", "; ".join(parts))
    else:
        code = getattr(run, "code_energy", None)
        row("energy", "none recorded (the analyses recompute the kinetic and potential "
                      "energies from the frames)" if code is None else
            f"{', '.join(code.data_vars)} (J) in the code's own file, {code.sizes['time']} "
            "rows; the analyses recompute the kinetic and potential energies from the frames")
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
