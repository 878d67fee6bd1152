"""The run driver of the engine: scenario files read and checked (:mod:`.scenario`), a scenario
simulated into a run file with checkpoints and resume (:mod:`.simulate`), the demo's run
(:mod:`.demo`) and the TOML text the engine writes (:mod:`.toml_text`).

It stands on the DEM core only. Its modules are imported by their full names
(``flowpost.engine.run.simulate``); the package's public names are ``flowpost.engine``'s.
"""
