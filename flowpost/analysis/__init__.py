"""The analysis pipeline: a run file in, an analysed dataset out (:mod:`~flowpost.analysis.pipeline`,
``flowpost analyse``), mapping :mod:`~flowpost.analysis.frame_analysis` over the frames
(:mod:`~flowpost.analysis._frames`: serial, a process pool, or Dask)."""
