"""A run's headline numbers beside the paper's (Mollon et al. 2012), as the summary of ``flowpost
report`` shows them: whether the run is one of the paper's reference runs, whose numbers are set
beside the paper's (:func:`paper_scenario`), and the summary's rows as text (:func:`summary_rows`),
a value above a bound the paper states said to be so. :mod:`flowpost.report` renders them;
``flowpost validate`` (:mod:`flowpost.validation.validate`) gives the verdicts.
"""

from __future__ import annotations

from flowpost.run_metrics import AWAY_FROM_BREAK

__all__ = ["paper_scenario", "summary_rows"]

#: the summary's rows: (metric, what it is, shown unit, factor from the metric's unit)
_HEADLINE = (
    ("n_particles", "particles", "", 1.0),
    ("volume_ratio_max", "largest V/V0 (Fig. 7)", "", 1.0),
    ("volume_ratio_max_time", "time of the largest V/V0", "s", 1.0),
    ("volume_ratio_final", "V/V0 at the end", "", 1.0),
    ("front_arrival_time", "front X_max at the break in slope", "s", 1.0),
    ("stop_time", "motion stops", "s", 1.0),
    ("volume_final", "deposit envelope volume", "L", 1e3),
    ("runout", "run-out R: break to the deposit's farthest corner", "m", 1.0),
    ("front_final_x", "front X_max at the end, from the break", "m", 1.0),
    ("share_bs_tangential", "share of the dissipation: brick-substrate friction", "", 1.0),
    ("share_bb_tangential", "share of the dissipation: brick-brick friction", "", 1.0),
    ("share_collisions", "share of the dissipation: collisions (normal damping)", "", 1.0),
    ("share_bs_tangential_away", f"brick-substrate friction's share farther than "
                                 f"{AWAY_FROM_BREAK:g} m from the break", "", 1.0),
)


def paper_scenario(ds) -> bool:
    """Whether the analysed run is one of the paper's reference runs, whose numbers the summary
    sets beside the paper's: its scenario's ``name`` starts with ``reference`` (the examples'
    ``reference*.toml``) and its slope is the paper's 45 degrees.

    Examples
    --------
    >>> import xarray as xr
    >>> paper_scenario(xr.Dataset(attrs={"scenario": 'name = "reference-small"',
    ...                                  "slope_angle_deg": 45.0}))
    True
    >>> paper_scenario(xr.Dataset(attrs={"scenario": 'name = "synthetic"',
    ...                                  "slope_angle_deg": 45.0}))
    False
    """
    import tomllib

    try:
        name = str(tomllib.loads(str(ds.attrs.get("scenario", ""))).get("name", ""))
    except tomllib.TOMLDecodeError:
        return False
    slope = ds.attrs.get("slope_angle_deg")
    return (name.startswith("reference") and slope is not None
            and abs(float(slope) - 45.0) < 1e-6)


def summary_rows(ds, rows) -> list[tuple[str, str, str, str, str]]:
    """The summary's rows: ``(metric, what, this run, paper, unit)`` as text, the paper's value
    (Mollon et al. 2012) only where :func:`paper_scenario` holds and the paper states one; a
    value that depends on the release's size (a volume, a distance) gets the paper's with its
    6,300 bricks named when this run has another number of them, and a share above the
    paper's bound says so."""
    from flowpost.validation.reference import PAPER_N_PARTICLES, paper_value

    values = {name: value for name, value, *_ in rows}
    compare = paper_scenario(ds)
    n = values.get("n_particles") or 0
    out = []
    for name, what, unit, factor in _HEADLINE:
        if name not in values:
            continue
        value = values[name]
        ours = "n/a" if value is None else (f"{value:,}" if isinstance(value, int)
                                            else f"{value * factor:.3g}")
        paper = ""
        if compare:
            try:
                ref = paper_value(name)
            except KeyError:
                ref = None
            if ref is not None:
                paper = (f"{ref.value:,.0f}" if name == "n_particles"
                         else f"{ref.value * factor:.3g}")
                if ref.compare == "at_most":
                    paper = "<= " + paper
                    if value is not None and value > ref.value:
                        ours += " (above the paper's bound)"
                if ref.extensive and n != PAPER_N_PARTICLES:
                    paper += f" (at {PAPER_N_PARTICLES:,} particles)"
        out.append((name, what, ours, paper, unit))
    return out
