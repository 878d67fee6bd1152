# The public names of flowpost, imported lazily by lazy_loader (flowpost/__init__.py); type
# checkers and IDEs read them here. tests/test_lazy_names.py imports each one.
from .alpha import AlphaShape, alpha_shape, alpha_volume_curve
from .analysis import analyse
from .density import x_density
from .deposit import DepositMetrics, deposit_metrics
from .eviction import evict_isolated
from .fraction import solid_fraction
from .front import track_front
from .interpolation import interpolate, plane_field
from .io import Frame, Run, RunFileError, RunWriter, open_run
from .lowess import lowess_2d

__all__ = [
    "AlphaShape",
    "DepositMetrics",
    "Frame",
    "Run",
    "RunFileError",
    "RunWriter",
    "alpha_shape",
    "alpha_volume_curve",
    "analyse",
    "deposit_metrics",
    "evict_isolated",
    "interpolate",
    "lowess_2d",
    "open_run",
    "plane_field",
    "solid_fraction",
    "track_front",
    "x_density",
]
