# The public names of flowpost, imported lazily by lazy_loader (flowpost/__init__.py); type
# checkers and IDEs read them here. tests/test_lazy_names.py imports each one.
from .analysis.pipeline import analyse
from .deposit import DepositMetrics, deposit_metrics
from .fronts.density import x_density
from .fronts.eviction import evict_isolated
from .fronts.front import track_front
from .fronts.lowess import lowess_2d
from .geometry.alpha import AlphaShape, alpha_shape, alpha_volume_curve
from .geometry.fraction import solid_fraction
from .geometry.interpolation import interpolate, plane_field
from .io import Frame, Run, RunFileError, RunWriter, open_run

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
