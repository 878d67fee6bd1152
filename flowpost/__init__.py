"""flowpost: post-processing of DEM granular-flow simulations.

Reproduces and generalises the post-processing of Mollon, Richefeu, Villard & Daudon (2012, JGR 117
F02036, Appendix A). Public names are imported lazily (lazy_loader, with the names listed in
``__init__.pyi``) so that ``import flowpost`` and the command line start fast; ``dir(flowpost)``
lists them all.
"""

import lazy_loader as _lazy

from flowpost.core.version import __version__ as __version__

__getattr__, __dir__, __all__ = _lazy.attach_stub(__name__, __file__)
