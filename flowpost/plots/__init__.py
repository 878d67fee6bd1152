"""The paper's figures (Mollon et al. 2012, Figs. 4-16, A1, A2) from analyses.

Each is ``fig_<name>(results, ...) -> matplotlib.figure.Figure``; ``results`` is the Dataset of
:func:`flowpost.analyse` (a list of comparison rows for :func:`fig_10`; a list of analyses, one
per run, for the comparisons of Sect. 6, Figs. 11-16). Figures that draw particles (4, 11, 13
and A2) read them from the run files the analyses record, or from ``run=`` (``runs=`` for 13).
Figures are made without pyplot, so they work without a display; save them with
``fig.savefig(path, dpi=DPI)``.
"""

from __future__ import annotations

from flowpost.plots._style import DPI
from flowpost.plots.compare import fig_10, fig_10_band
from flowpost.plots.energy import fig_9
from flowpost.plots.envelope import fig_6, fig_A2
from flowpost.plots.fields import fig_8
from flowpost.plots.flows import fig_14, fig_15, fig_16
from flowpost.plots.kinematics import fig_5, fig_7, fig_A1
from flowpost.plots.runs import fig_11, fig_12, fig_13
from flowpost.plots.views import fig_4

FIGURES = {"fig4": fig_4, "fig5": fig_5, "fig6": fig_6, "fig7": fig_7, "fig8": fig_8,
           "fig9": fig_9, "figA1": fig_A1, "figA2": fig_A2}
"""Figure name (as on the command line) -> function of an analysis; fig10 compares runs."""
NEEDS_RUN = frozenset({"fig4", "figA2"})
"""Figures that also read the run file (they take ``run=``)."""
COMPARE_FIGURES = {"fig11": fig_11, "fig12": fig_12, "fig13": fig_13, "fig14": fig_14,
                   "fig15": fig_15, "fig16": fig_16}
"""Figure name -> function of a list of analyses (Sect. 6: comparisons of runs)."""
COMPARE_NEEDS_RUN = frozenset({"fig11", "fig13"})
"""Comparison figures that also read the run files: fig11 takes ``run=`` (the first analysis's
run), fig13 ``runs=`` (one per analysis)."""

__all__ = ["DPI", "FIGURES", "NEEDS_RUN", "COMPARE_FIGURES", "COMPARE_NEEDS_RUN", "fig_4",
           "fig_5", "fig_6", "fig_7", "fig_8", "fig_9", "fig_10", "fig_10_band", "fig_11",
           "fig_12", "fig_13", "fig_14", "fig_15", "fig_16", "fig_A1", "fig_A2"]
