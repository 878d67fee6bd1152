"""flowpost.engine: a compact Numba DEM of spheropolyhedron bricks (Mollon et al. 2012, Sect. 2).

The analysis never imports it (``import flowpost`` does not load it). Public names, after
``from flowpost import engine``::

    engine.load_scenario(path, overrides=None) -> Scenario
    engine.apply_overrides(scenario_dict, ["contact.brick_substrate.mu=0.6", ...]) -> dict
    engine.simulate(scenario, output, progress=True, resume=False) -> pathlib.Path
    engine.drop_test(...) -> xarray.Dataset
    engine.calibrate(bs_trajectories, bb_trajectories, ...) -> Calibration
    engine.shapes.brick(...) -> Shape
"""

import lazy_loader as _lazy

__getattr__, __dir__, __all__ = _lazy.attach_stub(__name__, __file__)

# ``simulate`` and ``calibrate`` are both submodules and functions: import the functions now, so
# that the package attribute is the function even after ``import flowpost.engine.simulate``
# elsewhere.
from .calibrate import calibrate as calibrate  # noqa: E402
from .simulate import SimulationError as SimulationError  # noqa: E402
from .simulate import SimulationInterrupted as SimulationInterrupted  # noqa: E402
from .simulate import simulate as simulate  # noqa: E402
