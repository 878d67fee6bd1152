"""Studies made with the engine: drop tests (:mod:`.drop_test`), the calibration of the contact
parameters from filmed impacts (:mod:`.calibrate`, on the replays of :mod:`.impact_replay`) and
parameter sweeps on Dask (:mod:`.sweep_spec`, the sweep file; :mod:`.sweep_runner`, its runs).

It stands on the DEM core, the run driver and the set-ups; nothing else of the engine imports
it. Its modules are imported by their full names (``flowpost.engine.studies.sweep_runner``).
"""
