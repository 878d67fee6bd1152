"""The captions of the figures on the pages that show them: :data:`CAPTIONS`, those of a run's
report (:data:`flowpost.plots.FIGURES`, in the page's order), and :data:`COMPARE_CAPTIONS`, those
of the comparison of runs (:data:`flowpost.plots.COMPARE_FIGURES`, Sect. 6, Figs. 11-16), each
saying what its figure shows and which of the paper's it is.
"""

from __future__ import annotations

__all__ = ["CAPTIONS", "COMPARE_CAPTIONS"]

CAPTIONS = {
    "fig4": "Perspective views of the flow, particles coloured by speed, one camera for every "
            "view; the X axis drawn on the substrate beside the flow is the scale (Fig. 4).",
    "fig5": "(a) Top and side views of the deposit, to scale and with the same X range; (b) front "
            "velocity against front position on the horizontal plane (Fig. 5). Red: the "
            "decelerating fit, the concave piecewise-linear fit of the front's x(t) (the front "
            "never moves back nor speeds up), whose velocity is therefore a staircase that only "
            "steps down, as the paper's stages; grey: the local slope of x(t), which shows the "
            "surges the fit smooths over.",
    "fig6": "Top and side views of the deposit's alpha envelope, to scale with the same X range, "
            "coloured by altitude (Fig. 6).",
    "fig7": "Relative volume V/V0 of the alpha envelope over time (Fig. 7); the paper's marks are "
            "those of its run of 6,300 bricks.",
    "fig8": "Velocity magnitude (m/s), angular velocity magnitude (rad/s) and solid fraction (a "
            "fraction of 1) in the plane of symmetry (Fig. 8, whose units are degree/s and %: "
            "1 rad/s = 57.3 degree/s). Each time is cropped to the flow, with the substrate line "
            "below it, and drawn to scale.",
    "fig9": "(a) Energies over time, the potential m g Y from Y = 0 (the horizontal plane), with "
            "the paper's dissipation shares beside this run's (in red when the share of "
            "collisions is above the paper's bound); (b) cumulative dissipation per X segment "
            "over the segments holding at least 1 % of the largest one's (Fig. 9).",
    "figA1": "x-density: one frame, the raw (X, t) surface, the smoothed one with X_min(t) and "
             "X_max(t) (Fig. A1).",
    "figA2": "Steps of the envelope: particles, their corners, convex hull, alpha envelope "
             "(Fig. A2).",
}
"""Figure name -> caption on the report's page, in the page's order (Figs. 4-9, A1, A2)."""

COMPARE_CAPTIONS = {
    "fig11": "(a) The substrate's relief in the plane of symmetry, with the amplitude (peak to "
             "trough) and wavelength of its undulations, or the planar slope; (b) side views of "
             "the flow at several times, particles coloured by speed (Fig. 11; the first run).",
    "fig12": "Top and side views of the final deposit envelopes, to scale with common limits, "
             "each coloured by altitude on its own scale (its colour bar beside it) (Fig. 12).",
    "fig13": "The particles of the release and of the deposit, coloured by their initial layer "
             "from black (bottom) to white (top), with Spearman's rank correlation of the "
             "initial and final heights (Fig. 13).",
    "fig14": "Overall solid fraction of the granular mass against time; the paper's flow on the "
             "slope, 0.4-1.8 s, shaded (Fig. 14).",
    "fig15": "Velocity magnitude, angular velocity magnitude and solid fraction in the plane of "
             "symmetry, the runs side by side at the same times (Fig. 15).",
    "fig16": "(a) Energies and dissipations against time; (b) cumulative dissipation per X "
             "segment by mechanism (Fig. 16).",
}
"""Figure name -> caption on the comparison's page (Figs. 11-16)."""
