"""The paper's experiment set-ups: the bricks dropped by gravity into a box and settled
(:mod:`.box_packing`), where the release box goes and which walls the release removes
(:mod:`.release_box`), the macro-rough slope (:mod:`.rough_slope`) and the release scenario they
make (:mod:`.preparation`, ``flowpost prepare``).

It stands on the DEM core and the run driver (the scenario text and its overrides). Its modules
are imported by their full names (``flowpost.engine.setup.preparation``).
"""
