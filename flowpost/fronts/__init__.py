"""Appendix A's fronts: the eviction of isolated particles (:mod:`~flowpost.fronts.eviction`),
the x-density (:mod:`~flowpost.fronts.density`), its LOWESS smoothing in the (x, t) plane
(:mod:`~flowpost.fronts.lowess`) and the tracked front (:mod:`~flowpost.fronts.front`; on the
horizontal plane, :mod:`~flowpost.fronts.plane`)."""
