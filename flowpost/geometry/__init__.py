"""Appendix A's geometry: the 3-D Delaunay triangulation with exact predicates, the alpha-shape
envelope (:mod:`~flowpost.geometry.alpha`), the per-particle solid fraction
(:mod:`~flowpost.geometry.fraction`) and the tetrahedral interpolation of particle scalars
(:mod:`~flowpost.geometry.interpolation`); each public module beside its Numba kernels
(``_*_kernels.py``)."""
