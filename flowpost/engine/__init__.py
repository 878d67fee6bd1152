"""flowpost.engine: a compact Numba DEM of spheropolyhedron bricks (Mollon et al. 2012, Sect. 2).

The analysis never imports it (``import flowpost`` does not load it), and ``from flowpost import
engine`` loads none of its kernels: every public name is imported on first use. Public names::

    engine.load_scenario(path, overrides=None) -> Scenario
    engine.apply_overrides(scenario_dict, ["contact.brick_substrate.mu=0.6", ...]) -> dict
    engine.simulate(scenario, output, progress=True, resume=False) -> pathlib.Path
    engine.drop_test(...) -> xarray.Dataset
    engine.calibrate(bs_trajectories, bb_trajectories, ...) -> Calibration
    engine.shapes.brick(...) -> Shape

Its rooms (docs/architecture.md): the DEM core (bodies, contacts, walls, the integrator and
their kernels), ``run`` (scenario files, the run driver, the demo), ``setup`` (the paper's
experiment set-ups: the packing in its box, the release, the rough slope) and ``studies``
(drop tests, the calibration, parameter sweeps), each importing only the rooms below it.
"""

import lazy_loader as _lazy

__getattr__, __dir__, __all__ = _lazy.attach_stub(__name__, __file__)
