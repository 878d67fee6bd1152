"""flowpost.engine.dem: the DEM core at the bottom of the engine (paper Sect. 2).

The bricks' shapes, the walls, contact detection and the contact law, the time-stepping loop and
its Numba kernels (``_*_kernels``, their options and argument groups in ``_config``), the
simulated :class:`~flowpost.engine.dem.system.System`, the saved packing states
(``saved_state``) and the engine's thread count. It imports nothing of the rooms above it
(``run``, ``setup``, ``studies``; tests/test_imports.py). Its public modules load on first
access, so that ``from flowpost.engine import dem`` compiles nothing.
"""

import lazy_loader as _lazy

__getattr__, __dir__, __all__ = _lazy.attach(
    __name__, submodules=["contacts", "saved_state", "shapes", "system", "threads", "walls"])
